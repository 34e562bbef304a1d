"""The calibrated parameter bundle: rig, valve, friction, provenance (DESIGN.md, "The bundle").

``Bundle.load`` validates and names the offending key; ``Bundle.save`` writes
atomically (temporary file in the same folder, then rename), so a failed run never
damages an existing bundle.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import BundleError
from .files import atomic_write_text
from .friction import LuGre
from .rig import RigGeometry
from .valve import PerondiGuenther, ValveModel, valve_from_dict

FORMAT = "servopneu.bundle/1"
SECTIONS = ("format", "rig", "valve", "friction", "provenance")


def software_version() -> str:
    """"servopneu X.Y.Z", for the bundle's provenance."""
    try:
        from servopneu import __version__
    except ImportError:  # pragma: no cover
        return "servopneu"
    return f"servopneu {__version__}"


def _reject_non_finite(obj: Any, where: str) -> None:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise BundleError(f"{where}: expected a finite number, found {obj!r}")
    if isinstance(obj, Mapping):
        for key, value in obj.items():
            _reject_non_finite(value, f"{where}.{key}")
    elif isinstance(obj, list):
        for i, value in enumerate(obj):
            _reject_non_finite(value, f"{where}[{i}]")


@dataclass(frozen=True)
class Bundle:
    """A rig's calibrated parameters: geometry, valve map, LuGre friction and where they came from."""

    rig: RigGeometry
    valve: ValveModel
    friction: LuGre
    provenance: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rig, RigGeometry):
            raise BundleError(f"rig: expected a RigGeometry, found {type(self.rig).__name__}")
        if not isinstance(self.valve, ValveModel):
            raise BundleError(f"valve: expected a valve model, found {type(self.valve).__name__}")
        if not isinstance(self.friction, LuGre):
            raise BundleError(f"friction: expected a LuGre, found {type(self.friction).__name__}")
        # the simulator takes supply, atmosphere and supply temperature from the valve section;
        # two different values in one bundle would silently disagree
        for rig_key, valve_key in (("supply_pressure", "supply_pressure"), ("atmospheric_pressure", "atmospheric_pressure"),
                                   ("temperature", "supply_temperature")):
            a, b = getattr(self.rig, rig_key), getattr(self.valve, valve_key)
            if abs(a - b) > 1e-9 * max(abs(a), abs(b)):
                raise BundleError(f"valve.conditions.{valve_key}: expected the rig's {rig_key} ({a:g}), found {b:g}; "
                                  "the valve map must describe the rig's supply")

    @classmethod
    def paper(cls) -> "Bundle":
        """The paper's rig: its geometry and LuGre values, 7 bar absolute supply (assumed), and a
        Perondi-Guenther valve map consistent with Q_N = 420 L/min and the 4 % dead zone."""
        return cls(
            RigGeometry.paper(),
            PerondiGuenther.paper(),
            LuGre.paper(),
            {"created": None, "software": software_version(), "source": "Bundle.paper()", "logs": []},
        )

    def replace(self, **changes: Any) -> "Bundle":
        """A copy with some sections replaced (``rig=``, ``valve=``, ``friction=``, ``provenance=``)."""
        return replace(self, **changes)

    def rig_array(self) -> np.ndarray:
        """[A, L, V10, V20, M, T, r, R], the kernels' layout."""
        r = self.rig
        return np.array([r.piston_area, r.stroke, r.dead_volume_1, r.dead_volume_2, r.moving_mass,
                         r.temperature, r.heat_capacity_ratio, r.gas_constant])

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "rig": self.rig.to_dict(),
            "valve": self.valve.to_dict(),
            "friction": self.friction.to_dict(),
            "provenance": dict(self.provenance),
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "bundle") -> "Bundle":
        """Validate and build; errors name ``source`` and the offending key."""
        try:
            if not isinstance(data, Mapping):
                raise BundleError(f"expected a JSON object at the top level, found {type(data).__name__}")
            fmt = data.get("format")
            if fmt is None:
                raise BundleError(f"format: missing (expected {FORMAT!r})")
            if fmt != FORMAT:
                raise BundleError(f"format: expected {FORMAT!r}, found {fmt!r} (unknown format version)")
            for section in ("rig", "valve", "friction"):
                if section not in data:
                    raise BundleError(f"{section}: missing section")
            unknown = sorted(set(data) - set(SECTIONS))
            if unknown:
                raise BundleError(f"unknown section {unknown[0]!r}; expected {list(SECTIONS)}")
            _reject_non_finite(dict(data), "bundle")
            provenance = data.get("provenance", {})
            if not isinstance(provenance, Mapping):
                raise BundleError(f"provenance: expected an object, found {type(provenance).__name__}")
            return cls(
                RigGeometry.from_dict(data["rig"], "rig"),
                valve_from_dict(data["valve"], "valve"),
                LuGre.from_dict(data["friction"], "friction"),
                dict(provenance),
            )
        except BundleError as exc:
            raise BundleError(f"{source}: {_strip_bundle_prefix(str(exc))}") from None
        except (ValueError, TypeError, OverflowError) as exc:
            raise BundleError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Bundle":
        """Read and validate a bundle file."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise BundleError(f"{path}: no such bundle file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise BundleError(f"{path}: cannot read the bundle ({exc})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise BundleError(f"{path}: not valid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
        return cls.from_dict(data, str(path))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the bundle as JSON atomically; stamps ``provenance.created`` if unset."""
        path = Path(path)
        data = self.to_dict()
        if not data["provenance"].get("created"):
            data["provenance"]["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        data["provenance"].setdefault("software", software_version())
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        atomic_write_text(path, text)
        return path


def _strip_bundle_prefix(message: str) -> str:
    return message[len("bundle."):] if message.startswith("bundle.") else message
