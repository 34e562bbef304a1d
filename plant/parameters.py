"""Parameters as small frozen objects: value, unit, bounds, stderr.

Bad values are rejected, never repaired (a lower bound above the upper bound
is an error, not a swap).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError, ParameterError


@dataclass(frozen=True)
class Bounds:
    """Closed interval ``[lower, upper]``; either end may be infinite."""

    lower: float = -math.inf
    upper: float = math.inf

    def __post_init__(self) -> None:
        for name in ("lower", "upper"):
            value = getattr(self, name)
            # an infinite end is an open end, so only NaN and non-numbers are refused here
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or math.isnan(value):
                raise ParameterError(f"bound {name}: expected a number, found {value!r}")
            object.__setattr__(self, name, float(value))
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
        value = check_number(self.name, self.value, self.unit, error=ParameterError)
        if self.strictly_positive:
            check_number(self.name, value, self.unit, lower=0.0, lower_open=True, error=ParameterError)
        check_number(self.name, value, self.unit, lower=self.bounds.lower, upper=self.bounds.upper, error=ParameterError)
        if self.stderr is not None:
            object.__setattr__(self, "stderr", check_number(f"{self.name}.stderr", self.stderr, self.unit, lower=0.0,
                                                            error=ParameterError))
        object.__setattr__(self, "value", value)

    def to_dict(self) -> dict[str, Any]:
        """The parameter as a bundle stores it.

        Returns
        -------
        dict : ``{"value", "stderr", "unit"}`` (stderr None when not fitted)
        """
        return {"value": self.value, "stderr": self.stderr, "unit": self.unit}

    @classmethod
    def from_dict(cls, name: str, data: Mapping[str, Any], unit: str, **kwargs: Any) -> Parameter:
        """Read ``{"value": …, "stderr": …, "unit": …}``; the unit, if given, must match.

        Parameters
        ----------
        name : the key path, for messages
        data : the parameter object
        unit : the expected unit
        **kwargs : further :class:`Parameter` fields (bounds, strictly_positive)

        Returns
        -------
        Parameter

        Raises
        ------
        ParameterError : not an object, no value, an unknown key, another unit, an inadmissible value.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"{name}: expected an object with 'value', found {data!r}")
        if "value" not in data:
            raise ParameterError(f"{name}: missing key 'value'")
        check_keys(data, ("value", "stderr", "unit"), name)
        found_unit = data.get("unit", unit)
        if found_unit != unit:
            raise ParameterError(f"{name}.unit: expected {unit!r}, found {found_unit!r}")
        return cls(name=name, value=data["value"], unit=unit, stderr=data.get("stderr"), **kwargs)


def closest_key(key: str, valid: Iterable[str]) -> str | None:
    """The valid key most like ``key`` (case-insensitive), or None when none is close.

    Parameters
    ----------
    key : the unknown key as found
    valid : the keys that are allowed

    Returns
    -------
    The closest valid key (``difflib`` ratio >= 0.6), or None.
    """
    valid = list(valid)
    by_lower = {v.lower(): v for v in valid}
    match = difflib.get_close_matches(str(key).lower(), list(by_lower), n=1, cutoff=0.6)
    return by_lower[match[0]] if match else None


def did_you_mean(key: str, valid: Iterable[str], shown: str = "{!r}") -> str:
    """" (did you mean X?)" naming the valid key closest to ``key`` (``difflib``; for names of a few
    letters such as the signals a looser match, and every one of the closest), or empty when none is close.

    Parameters
    ----------
    key : the unknown name as found; valid : the names allowed; shown : how a name is shown (``"[{}]"``)

    Returns
    -------
    str : " (did you mean 'field'?)", or ""
    """
    valid = list(valid)
    near = closest_key(key, valid)
    if near is not None:
        return f" (did you mean {shown.format(near)}?)"
    scored = sorted(((difflib.SequenceMatcher(None, str(key).lower(), v.lower()).ratio(), v) for v in valid), reverse=True)
    best = [v for score, v in scored if score >= 0.5 and score == scored[0][0]]
    return f" (did you mean {' or '.join(shown.format(v) for v in sorted(best))}?)" if best else ""


def unknown_key_message(key: str, valid: Iterable[str], where: str) -> str:
    """The one-line message for an unknown key.

    Parameters
    ----------
    key : the unknown key; valid : the allowed keys; where : the key path of the object

    Returns
    -------
    str : "WHERE: unknown key 'K'; did you mean 'X'? (expected one of [...])" (the hint only when
        a valid key is close)
    """
    valid = sorted(valid)
    near = closest_key(key, valid)
    hint = f"; did you mean {near!r}?" if near is not None else ""
    return f"{where}: unknown key {key!r}{hint} (expected one of {valid})"


def check_keys(data: Mapping[str, Any], allowed: Any, where: str, error: type[Exception] = ParameterError) -> None:
    """Reject keys of ``data`` outside ``allowed``, naming the first one and the closest valid key.

    Raises
    ------
    ParameterError (or ``error``) : on the first unknown key, in sorted order.
    """
    unknown = sorted(set(data) - set(allowed), key=str)
    if unknown:
        raise error(unknown_key_message(unknown[0], allowed, where))


def _interval_phrase(lower: float, upper: float, lower_open: bool, upper_open: bool) -> str:
    if lower == 0.0 and upper == math.inf:
        return "a positive finite number" if lower_open else "a non-negative finite number"
    if lower == -math.inf and upper == math.inf:
        return "a finite number"
    left = "(" if lower_open or lower == -math.inf else "["
    right = ")" if upper_open or upper == math.inf else "]"
    return f"a finite number in {left}{lower:g}, {upper:g}{right}"


def check_number(name: str, value: Any, unit: str = "", *, lower: float = -math.inf, upper: float = math.inf,
                 lower_open: bool = False, upper_open: bool = False,
                 error: type[Exception] = InputError) -> float:
    """Check that ``value`` is a finite real number [unit] within the stated interval; return it as float.

    The one place that says "a finite number [unit] in range": booleans, strings, NaN, infinities and
    values outside the interval are rejected with a message naming ``name``, what was expected and
    what was found; nothing is clipped or repaired.

    Parameters
    ----------
    name : what the value is, as the user knows it (a key, an argument)
    value : the value found
    unit : its unit, shown in brackets (``"Pa"``, ``"m/s"``)
    lower, upper : the admissible interval [unit]; infinite ends are open
    lower_open, upper_open : exclude the finite end itself (``lower=0, lower_open=True``: positive)
    error : the exception class to raise (an :class:`InputError` subclass)

    Returns
    -------
    float : the value

    Raises
    ------
    InputError (or ``error``) : when the value is not admissible.
    """
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))
    if ok:
        x = float(value)
        ok = math.isfinite(x) and (x > lower if lower_open else x >= lower) and (x < upper if upper_open else x <= upper)
    if not ok:
        bracket = f" [{unit}]" if unit else ""
        raise error(f"{name}: expected {_interval_phrase(lower, upper, lower_open, upper_open)}{bracket}, "
                    f"found {value!r}")
    return x
