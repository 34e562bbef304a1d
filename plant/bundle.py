"""The calibrated parameter bundle: rig, valve, friction, provenance (docs/reference/bundle.md).

``Bundle.load`` validates and names the offending key; ``Bundle.save`` writes
atomically (temporary file in the same folder, then rename), so a failed run never
damages an existing bundle.
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import BundleError, MissingSectionError
from .files import atomic_write_text
from .friction import LuGre
from .parameters import check_keys, closest_key
from .rig import RigGeometry
from .valve import PerondiGuenther, ValveModel, valve_from_dict

FORMAT = "servopneu.bundle/1"
SECTIONS = ("format", "rig", "valve", "friction", "provenance")


def software_version() -> str:
    """The running software as provenance records it.

    Returns
    -------
    str : "servopneu X.Y.Z"
    """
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


#: the ``identify`` command that makes each optional section
SECTION_COMMANDS: Mapping[str, str] = MappingProxyType(
    {"valve": "identify valve LOGS... -o BUNDLE", "friction": "identify friction LOGS... -o BUNDLE"})
OPTIONAL_SECTIONS = tuple(SECTION_COMMANDS)
PROVENANCE_KEYS = ("created", "software", "source", "logs", "sections")
SECTION_PROVENANCE_KEYS = ("created", "software", "source", "logs")


def _check_provenance(provenance: Any) -> dict[str, Any]:
    """Validate the provenance layout (see :class:`Bundle`); older top-level-only provenance passes."""
    if not isinstance(provenance, Mapping):
        raise BundleError(f"provenance: expected an object, found {type(provenance).__name__}")
    sections = provenance.get("sections", {})
    if not isinstance(sections, Mapping):
        raise BundleError(f"provenance.sections: expected an object, found {type(sections).__name__}")
    check_keys(sections, OPTIONAL_SECTIONS, "provenance.sections", error=BundleError)
    for name, entry in sections.items():
        where = f"provenance.sections.{name}"
        if not isinstance(entry, Mapping):
            raise BundleError(f"{where}: expected an object, found {type(entry).__name__}")
        check_keys(entry, SECTION_PROVENANCE_KEYS, where, error=BundleError)
        logs = entry.get("logs", [])
        if not isinstance(logs, list):
            raise BundleError(f"{where}.logs: expected a list, found {type(logs).__name__}")
        for i, log in enumerate(logs):
            if not isinstance(log, Mapping) or "path" not in log or "sha256" not in log:
                raise BundleError(f"{where}.logs[{i}]: expected an object with 'path' and 'sha256', found {log!r}")
            check_keys(log, ("path", "sha256"), f"{where}.logs[{i}]", error=BundleError)
    return dict(provenance)


@dataclass(frozen=True)
class Bundle:
    """A rig's calibrated parameters: geometry, valve map, LuGre friction and where they came from.

    Parameters
    ----------
    rig : the rig (required): its identity — geometry, moving mass, gas constants, which every section
        of the bundle shares — and its operating point (supply pressure, temperature) as resolved
        when the bundle was made. A section measured at its own operating point keeps it itself
        (``valve.conditions``: the supply the map was characterised at).
    valve : the valve model, or None when not identified yet (``identify valve``)
    friction : the LuGre parameters, or None when not identified yet (``identify friction``)
    provenance : where the bundle came from. Layout: top-level ``created`` (ISO 8601 UTC),
        ``software``, ``source``, ``logs`` (``[{"path", "sha256"}]``) describe the bundle as first
        written (bundles written before per-section provenance have only these); ``sections``
        maps ``"valve"`` / ``"friction"`` to ``{"created", "software", "source", "logs"}`` of the
        run that wrote that section (:func:`servopneu.plant.write_bundle_section`).

    Raises
    ------
    BundleError : a section of the wrong type, or a valve map whose atmospheric pressure differs from
        the rig's.
    """

    rig: RigGeometry
    valve: ValveModel | None = None
    friction: LuGre | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rig, RigGeometry):
            raise BundleError(f"rig: expected a RigGeometry, found {type(self.rig).__name__}")
        if self.valve is not None and not isinstance(self.valve, ValveModel):
            raise BundleError(f"valve: expected a valve model or None, found {type(self.valve).__name__}")
        if self.friction is not None and not isinstance(self.friction, LuGre):
            raise BundleError(f"friction: expected a LuGre or None, found {type(self.friction).__name__}")
        if self.valve is not None:
            check_valve_conditions(self.rig, self.valve)

    def require(self, section: str, purpose: str) -> ValveModel | LuGre:
        """The section ``"valve"`` or ``"friction"``, or a :class:`MissingSectionError` saying which
        command makes it.

        Parameters
        ----------
        section : ``"valve"`` or ``"friction"``
        purpose : what needs it, completing "needed to ..." (``"simulate"``)

        Returns
        -------
        ValveModel or LuGre : the section

        Raises
        ------
        MissingSectionError : the bundle has no such section, e.g. "bundle has no 'friction' section
            (needed to simulate); make it with 'identify friction LOGS... -o BUNDLE'".
        ValueError : ``section`` is not one of the optional sections (a programming error).
        """
        if section not in SECTION_COMMANDS:
            raise ValueError(f"section: expected one of {list(SECTION_COMMANDS)}, found {section!r}")
        value = getattr(self, section)
        if value is None:
            raise MissingSectionError(f"bundle has no {section!r} section (needed to {purpose}); "
                                      f"make it with {SECTION_COMMANDS[section]!r}")
        return value

    @classmethod
    def paper(cls) -> Bundle:
        """The paper's rig: its geometry and LuGre values, 7 bar absolute supply (assumed), and a
        Perondi-Guenther valve map consistent with Q_N = 420 L/min and the 4 % dead zone.

        Returns
        -------
        Bundle : all three sections; provenance ``source = "Bundle.paper()"``, ``created`` None
        """
        return cls(
            RigGeometry.paper(),
            PerondiGuenther.paper(),
            LuGre.paper(),
            {"created": None, "software": software_version(), "source": "Bundle.paper()", "logs": []},
        )

    def replace(self, **changes: Any) -> Bundle:
        """A copy with some sections replaced.

        Parameters
        ----------
        **changes : ``rig=``, ``valve=``, ``friction=`` (None removes the section), ``provenance=``

        Returns
        -------
        Bundle : validated like a new one (valve conditions against the rig)
        """
        return replace(self, **changes)

    def rig_array(self) -> np.ndarray:
        """The rig as the compiled kernels take it (needs only the rig section).

        Returns
        -------
        numpy.ndarray : [A, L, V10, V20, M, T, r, R] (m^2, m, m^3, m^3, kg, K, -, J/(kg K))
        """
        r = self.rig
        return np.array([r.piston_area, r.stroke, r.dead_volume_1, r.dead_volume_2, r.moving_mass,
                         r.temperature, r.heat_capacity_ratio, r.gas_constant])

    def to_dict(self) -> dict[str, Any]:
        """The bundle as its JSON object; an absent section is an absent key (not null).

        Returns
        -------
        dict : keys ``format``, ``rig``, [``valve``], [``friction``], ``provenance`` in this order
        """
        data: dict[str, Any] = {"format": FORMAT, "rig": self.rig.to_dict()}
        if self.valve is not None:
            data["valve"] = self.valve.to_dict()
        if self.friction is not None:
            data["friction"] = self.friction.to_dict()
        data["provenance"] = copy.deepcopy(dict(self.provenance))
        return data

    @classmethod
    def from_dict(cls, data: Any, source: str = "bundle") -> Bundle:
        """Validate and build a bundle from its JSON object.

        Parameters
        ----------
        data : the parsed JSON document
        source : what it was read from (a path), the first word of every message

        Returns
        -------
        Bundle

        Raises
        ------
        BundleError : "SOURCE: KEY: expected ..., found ..." for the first defect (one line).
        """
        try:
            if not isinstance(data, Mapping):
                raise BundleError(f"expected a JSON object at the top level, found {type(data).__name__}")
            fmt = data.get("format")
            if fmt is None:
                raise BundleError(f"format: missing (expected {FORMAT!r})")
            if fmt != FORMAT:
                raise BundleError(f"format: expected {FORMAT!r}, found {fmt!r} (unknown format version)")
            if "rig" not in data:
                raise BundleError("rig: missing section (a bundle needs its rig)")
            unknown = sorted(set(data) - set(SECTIONS), key=str)
            if unknown:
                near = closest_key(unknown[0], SECTIONS)
                hint = f"; did you mean {near!r}?" if near is not None else ""
                raise BundleError(f"unknown section {unknown[0]!r}{hint} (expected {list(SECTIONS)})")
            _reject_non_finite(dict(data), "bundle")
            provenance = _check_provenance(data.get("provenance", {}))
            return cls(
                RigGeometry.from_dict(data["rig"], "rig"),
                valve_from_dict(data["valve"], "valve") if "valve" in data else None,
                LuGre.from_dict(data["friction"], "friction") if "friction" in data else None,
                provenance,
            )
        except BundleError as exc:
            raise BundleError(f"{source}: {_strip_bundle_prefix(str(exc))}") from None
        except (ValueError, TypeError, OverflowError) as exc:
            raise BundleError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Bundle:
        """Read and validate a bundle file.

        Parameters
        ----------
        path : the bundle file (JSON)

        Returns
        -------
        Bundle

        Raises
        ------
        BundleError : the file is missing, unreadable, not JSON (line and column named) or not a
            valid bundle (key named).
        """
        path = Path(path)
        return cls.from_dict(read_json(path), str(path))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the bundle as JSON (``json.dumps(indent=2)``) atomically.

        Stamps ``provenance.created`` (now, UTC) if unset and ``provenance.software`` if absent;
        the bundle object itself is not changed.

        Parameters
        ----------
        path : the file to write (folders are created)

        Returns
        -------
        Path : ``path``

        Raises
        ------
        ValueError, TypeError : a provenance value that JSON cannot hold (the existing file is kept).
        OSError : the disk failed (the existing file is kept).
        """
        path = Path(path)
        data = self.to_dict()
        if not data["provenance"].get("created"):
            data["provenance"]["created"] = utc_now()
        data["provenance"].setdefault("software", software_version())
        atomic_write_text(path, dump_json(data))
        return path


def utc_now() -> str:
    """The current time as provenance records it.

    Returns
    -------
    str : ISO 8601 UTC to the second ("2026-12-16T14:31:21+00:00")
    """
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def dump_json(data: Mapping[str, Any]) -> str:
    """The bundle file's text layout.

    Parameters
    ----------
    data : the bundle's JSON object

    Returns
    -------
    str : ``json.dumps(indent=2)`` and one final newline

    Raises
    ------
    ValueError : a NaN or infinity (JSON has none). TypeError : a value JSON cannot hold.
    """
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def read_json(path: Path) -> Any:
    """A bundle file's parsed JSON.

    Parameters
    ----------
    path : the bundle file

    Returns
    -------
    The parsed document (not yet validated)

    Raises
    ------
    BundleError : missing, unreadable or not UTF-8, or not JSON (line and column named).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BundleError(f"{path}: no such bundle file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BundleError(f"{path}: cannot read the bundle ({exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BundleError(f"{path}: not valid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None


def check_valve_conditions(rig: RigGeometry, valve: ValveModel) -> None:
    """The valve map and the rig must share their atmosphere (one constant of the rig's site).

    The supply pressure and temperature a valve map was characterised at are the valve section's
    own operating conditions (``valve.conditions``, measured from its logs where ps was logged); the
    simulator takes them from there. The rig's ``supply_pressure`` and ``temperature`` are the rig's
    operating point as resolved when the bundle was made, and may differ from them (a nominal supply
    against a logged one, another day's temperature): they are not compared here.

    Raises
    ------
    BundleError : naming the valve's atmospheric pressure and the rig's.
    """
    a, b = rig.atmospheric_pressure, valve.atmospheric_pressure
    if abs(a - b) > 1e-9 * max(abs(a), abs(b)):
        raise BundleError(f"valve.conditions.atmospheric_pressure: expected the rig's atmospheric_pressure ({a:g}), "
                          f"found {b:g}; the valve map must describe the rig's site")


def _strip_bundle_prefix(message: str) -> str:
    return message[len("bundle."):] if message.startswith("bundle.") else message
