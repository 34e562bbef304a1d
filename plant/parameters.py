"""Parameters as small frozen objects: value, unit, bounds, stderr.

Bad values are rejected, never repaired (a lower bound above the upper bound
is an error, not a swap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import ParameterError


@dataclass(frozen=True)
class Bounds:
    """Closed interval ``[lower, upper]``; either end may be infinite."""

    lower: float = -math.inf
    upper: float = math.inf

    def __post_init__(self) -> None:
        for name in ("lower", "upper"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or math.isnan(value):
                raise ParameterError(f"bound {name}: expected a number, found {value!r}")
        if self.lower > self.upper:
            raise ParameterError(
                f"bounds: expected lower <= upper, found lower={self.lower!r} > upper={self.upper!r}"
            )

    def __contains__(self, value: float) -> bool:
        return self.lower <= value <= self.upper


POSITIVE = Bounds(0.0, math.inf)


@dataclass(frozen=True)
class Parameter:
    """A named physical value with its unit, admissible bounds and (once fitted) standard error."""

    name: str
    value: float
    unit: str
    bounds: Bounds = Bounds()
    stderr: float | None = None
    strictly_positive: bool = False

    def __post_init__(self) -> None:
        value = self.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{self.name}: expected a number [{self.unit}], found {value!r}")
        if not math.isfinite(value):
            raise ParameterError(f"{self.name}: expected a finite number [{self.unit}], found {value!r}")
        if self.strictly_positive and value <= 0:
            raise ParameterError(f"{self.name}: expected a positive value [{self.unit}], found {value!r}")
        if value not in self.bounds:
            raise ParameterError(
                f"{self.name}: expected a value in [{self.bounds.lower}, {self.bounds.upper}] "
                f"[{self.unit}], found {value!r}"
            )
        if self.stderr is not None:
            if not isinstance(self.stderr, (int, float)) or not math.isfinite(self.stderr) or self.stderr < 0:
                raise ParameterError(
                    f"{self.name}.stderr: expected a finite non-negative number, found {self.stderr!r}"
                )
        object.__setattr__(self, "value", float(value))

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "stderr": self.stderr, "unit": self.unit}

    @classmethod
    def from_dict(cls, name: str, data: Mapping[str, Any], unit: str, **kwargs: Any) -> "Parameter":
        """Read ``{"value": …, "stderr": …, "unit": …}``; the unit, if given, must match."""
        if not isinstance(data, Mapping):
            raise ParameterError(f"{name}: expected an object with 'value', found {data!r}")
        if "value" not in data:
            raise ParameterError(f"{name}: missing key 'value'")
        check_keys(data, ("value", "stderr", "unit"), name)
        found_unit = data.get("unit", unit)
        if found_unit != unit:
            raise ParameterError(f"{name}.unit: expected {unit!r}, found {found_unit!r}")
        return cls(name=name, value=data["value"], unit=unit, stderr=data.get("stderr"), **kwargs)


def check_keys(data: Mapping[str, Any], allowed: Any, where: str) -> None:
    """Reject keys of ``data`` outside ``allowed``, naming the first one and what is allowed."""
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ParameterError(f"{where}: unknown key {unknown[0]!r}; expected only {sorted(allowed)}")


def fit_section(data: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The optional ``fit`` object of a bundle section (fit quality, settings), as a dict."""
    fit = data.get("fit", {})
    if not isinstance(fit, Mapping):
        raise ParameterError(f"{where}.fit: expected an object, found {type(fit).__name__}")
    return dict(fit)
