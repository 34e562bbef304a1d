"""One rig for every command: the rig file, the logged signals and the existing bundle, resolved the
same way by ``identify valve``, ``friction``, ``validate``, ``plan``, ``inspect``, ``batch`` and ``demo``.

Each rig key takes its value from the first of these that has it:

- **identity** (geometry, moving mass, gas constants: :data:`~servopneu.plant.rig.IDENTITY_KEYS`): the rig
  file's ``[rig]`` (or a :class:`~servopneu.plant.rig.RigGeometry` given instead), else a workbench log's
  own ``servopneu.rig`` record; the three gas constants then default to dry air at the standard atmosphere.
  Whatever else is missing is an error naming the file, the key and what it is: the bundle being written
  (``-o``) does not fill it in (a mass is weighed, not inherited), it is checked — a rig file or log that
  contradicts its rig is an error before any fitting. A bundle under validation is the plant: its rig is
  the one used.
- **operating point** (supply pressure, temperature): the logs' ``ps`` / ``T`` (the median over the logs that
  carry it; a stated value within 3 x the sensor's noise of it is the same and stands), else the stated value
  (rig file, log record), else the existing bundle's. The temperature
  alone may be assumed: :data:`DEFAULT_TEMPERATURE` (293.15 K, ISO 8778) with a note, where none is
  logged or stated — the chamber air of a lab rig is within ~10 K of it, and a 10 K error is 3.4 % in
  q = V dp/dt / (r R T), which the fits' notes say. The supply has no default.

A stated operating value more than :data:`NOMINAL_TOLERANCE` from the logged one is a note naming both
(the logged one is used); an existing bundle's operating point that far from this run's is a note as well,
never an error: two log sets of one regulator differ in the fourth digit, and the valve map keeps the
supply it was characterised at in its own section (``valve.conditions``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from servopneu.plant.bundle import Bundle
from servopneu.plant.errors import InputError, ParameterError
from servopneu.plant.rig import (
    CONDITION_KEYS,
    DESCRIPTIONS,
    PHYSICAL_DEFAULTS,
    PLAUSIBLE,
    RIG_KEYS,
    T0,
    UNITS,
    RigGeometry,
)

from .errors import RigFileError
from .rigfile import RigFile, load_rig_file

#: a stated (nominal) supply or temperature this far from the logged one is a note naming both [-]
NOMINAL_TOLERANCE = 0.01
#: the air temperature assumed where none is logged or stated [K] (ISO 8778 reference)
DEFAULT_TEMPERATURE = T0
#: a stated operating value this close to the logged one is the same [SI]: ps 200 Pa, T 0.1 K (or 3 x the
#: sensor's noise where that is larger)
NOISE_FLOOR: Mapping[str, float] = MappingProxyType({"supply_pressure": 200.0, "temperature": 0.1})
#: the logged signal of each operating value
LOGGED_SIGNAL: Mapping[str, str] = MappingProxyType({"supply_pressure": "ps", "temperature": "T"})
#: ``bundle_role`` values: the bundle being written (``-o``) or the bundle under validation (the plant)
BUNDLE_ROLES = ("target", "plant")


@dataclass(frozen=True)
class ResolvedRig:
    """The rig a command uses, where each value came from, and what to tell the user.

    geometry : the rig (every key); sources : key -> where its value came from ("rig file rig.toml",
    "logged ps (median of 3 logs)", "bundle b.json", "assumed"); notes : disagreements and assumptions,
    one line each; logged : the operating values measured from the logs (supply_pressure [Pa],
    temperature [K]) — what a section records as its own conditions.
    """

    geometry: RigGeometry
    sources: Mapping[str, str]
    notes: tuple[str, ...] = ()
    logged: Mapping[str, float] = field(default_factory=dict)


@dataclass
class _Value:
    value: float
    source: str
    shown: str  # how the key is named at its source: "[rig] stroke", "metadata servopneu.rig stroke"


def _stated_by(rig: RigFile | RigGeometry | None) -> dict[str, _Value]:
    if isinstance(rig, RigGeometry):
        return {key: _Value(getattr(rig, key), "the given rig", f"rig.{key}") for key in RIG_KEYS}
    if isinstance(rig, RigFile):
        where = f"rig file {rig.path}" if rig.path is not None else "the rig file"
        return {key: _Value(value, where, f"[rig] {key}") for key, value in rig.rig_values.items()}
    return {}


def _frame_name(frame: pd.DataFrame, k: int) -> str:
    return str(frame.attrs.get("source", f"frame {k}"))


def _stated_by_frames(frames: Sequence[pd.DataFrame], skip: Mapping[str, _Value]) -> dict[str, _Value]:
    """The values the logs' own rig records state (``attrs["rig"]``); every log must state the same."""
    out: dict[str, _Value] = {}
    for k, frame in enumerate(frames):
        values = frame.attrs.get("rig") or {}
        sources = frame.attrs.get("rig_sources") or {}
        for key, value in values.items():
            if key in skip or key not in RIG_KEYS:
                continue
            source = sources.get(key, f"log {_frame_name(frame, k)}")
            here = _Value(float(value), source, f"rig {key}")
            first = out.setdefault(key, here)
            if not math.isclose(first.value, here.value, rel_tol=1e-9, abs_tol=0.0):
                raise InputError(f"{source}: rig {key} = {here.value:g} {UNITS[key]}, but {first.source} has "
                                 f"{first.value:g} {UNITS[key]}; these logs are not of one rig (give one rig file for "
                                 f"all the logs of a rig, and identify one rig at a time)")
    return out


def _noise(x: np.ndarray) -> float:
    """Robust white-noise std of a signal: MAD of its second differences / sqrt(6) (a slow drift cancels)."""
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _logged(frames: Sequence[pd.DataFrame]) -> dict[str, tuple[float, float, list[tuple[str, float]]]]:
    """key -> (median over the logs, the largest sensor noise [SI], [(log, its median)]) of the operating
    values the logs carry."""
    out = {}
    for key, signal in LOGGED_SIGNAL.items():
        columns = [(_frame_name(f, k), f[signal].to_numpy(dtype=float)) for k, f in enumerate(frames)
                   if signal in f and len(f[signal])]
        if not columns:
            continue
        medians = [(name, float(np.median(x))) for name, x in columns]
        value = float(np.median([m for _, m in medians]))
        where = medians[0][0] if len(medians) == 1 else f"{len(medians)} logs ({medians[0][0]}, ...)"
        plausible = PLAUSIBLE[key]
        if not plausible.lower <= value <= plausible.upper:
            raise InputError(f"{where}: the logged {signal} has a median of {value:g} {UNITS[key]}, not plausible as "
                             f"{plausible.what} ({plausible.lower:g} ... {plausible.upper:g} {UNITS[key]}); check "
                             f"the sensor and its scale and offset in [signals.{signal}]")
        out[key] = (value, max(_noise(x) for _, x in columns), medians)
    return out


def _load_bundle(bundle: Bundle | str | os.PathLike[str] | None) -> tuple[Bundle | None, str]:
    if bundle is None or isinstance(bundle, Bundle):
        return bundle, "the bundle"
    if isinstance(bundle, (str, os.PathLike)):
        path = Path(bundle)
        return (Bundle.load(path) if path.exists() else None), f"bundle {path}"
    raise InputError(f"bundle: expected a Bundle, a bundle path or None, found {type(bundle).__name__}")


def _in_units(key: str, value: float) -> str:
    if key == "supply_pressure":
        return f"{value / 1e5:.4f} bar ({value:.6g} Pa)"
    return f"{value:.6g} {UNITS[key]}"


def _apart(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), abs(b))


def _missing(key: str, rig: RigFile | RigGeometry | None, frames: Sequence[pd.DataFrame], purpose: str) -> InputError:
    what = f"{DESCRIPTIONS[key]}, needed for {purpose}"
    from_logs = key in LOGGED_SIGNAL and bool(frames)  # a command that reads logs could take it from them
    logged = f" and no log has a {LOGGED_SIGNAL[key]} signal" if from_logs else ""
    if isinstance(rig, RigFile):
        name = f"rig file {rig.path}" if rig.path is not None else "rig file"
        fix = f"add {key} to [rig]" + (f" or map [signals.{LOGGED_SIGNAL[key]}]" if from_logs else "")
        return RigFileError(f"{name}: [rig] has no {key}{logged}: {what}; {fix}")
    where = f"log {_frame_name(frames[0], 0)}" if frames else "rig"
    return InputError(f"{where}: no rig {key} (the logs carry no rig record and no rig file was given){logged}: "
                      f"{what}; pass a rig file (--rig RIG.toml) whose [rig] gives {key}")


def resolve_rig(rig: RigFile | RigGeometry | str | os.PathLike[str] | None = None,
                frames: Sequence[pd.DataFrame] = (), bundle: Bundle | str | os.PathLike[str] | None = None, *,
                purpose: str, bundle_role: str = "target") -> ResolvedRig:
    """The rig a command uses, from the rig file, the logged signals and the existing bundle (module docstring).

    Parameters
    ----------
    rig : the rig file (path or :class:`RigFile`), a :class:`RigGeometry` stated in full, or None
    frames : the logs as read (:func:`~servopneu.identify.logs.reader.read_log`: ``attrs["rig"]`` the rig
        values their rig file or own record states, columns ``ps`` [Pa] and ``T`` [K] where logged)
    bundle : the existing bundle (a :class:`Bundle` or its path; a path that does not exist yet is none)
    purpose : what needs the rig, completing "needed for ..." (``"identify valve"``)
    bundle_role : ``"target"``: the bundle a section is written into (``-o``): it gives the operating
        point where the logs and rig file do not, and a contradiction of its identity is an error;
        ``"plant"``: the bundle under validation: its rig is the one used, and where the rig file or the
        logs say otherwise, a note says so

    Returns
    -------
    ResolvedRig

    Raises
    ------
    RigFileError : the rig file lacks a key no other source gives (named, with what it is and how to give it)
    InputError : no rig file and the logs carry no rig; logs whose rig records disagree; a logged supply or
        temperature that is not plausible; a rig file or log that contradicts the target bundle's rig
    BundleError : the bundle cannot be read
    """
    if bundle_role not in BUNDLE_ROLES:
        raise ValueError(f"bundle_role: expected one of {BUNDLE_ROLES}, found {bundle_role!r}")
    if isinstance(rig, (str, os.PathLike)):
        rig = load_rig_file(rig)
    if rig is not None and not isinstance(rig, (RigFile, RigGeometry)):
        raise InputError(f"rig: expected a rig file (path or RigFile) or a RigGeometry, found {type(rig).__name__}")
    existing, bundle_name = _load_bundle(bundle)
    stated = _stated_by(rig)
    stated.update(_stated_by_frames(frames, stated))
    logged = _logged(frames)
    notes: list[str] = []
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    for key in RIG_KEYS:
        if key in CONDITION_KEYS and key in logged:
            value, noise, medians = logged[key]
            signal = LOGGED_SIGNAL[key]
            values[key] = value
            sources[key] = f"logged {signal}" + (f" (median of {len(medians)} logs)" if len(medians) > 1 else "")
            if key in stated and abs(stated[key].value - value) <= max(3.0 * noise, NOISE_FLOOR[key]):
                # the same value within the sensor's noise: the stated one stands (a bundle of one rig keeps
                # one number whichever log set wrote it)
                values[key] = stated[key].value
                sources[key] = (f"{stated[key].source} (the logged {signal} agrees within 3 x its noise, "
                                f"{noise:.3g} {UNITS[key]})")
            spread = max(m for _, m in medians) - min(m for _, m in medians)
            if len(medians) > 1 and spread > NOMINAL_TOLERANCE * value:
                low, high = min(medians, key=lambda m: m[1]), max(medians, key=lambda m: m[1])
                notes.append(f"the logged {signal} differs between logs by {100 * spread / value:.1f} %: "
                             f"{_in_units(key, low[1])} in {low[0]}, {_in_units(key, high[1])} in {high[0]}; "
                             f"the median {_in_units(key, value)} is used")
            if key in stated and _apart(stated[key].value, value) > NOMINAL_TOLERANCE:
                s = stated[key]
                notes.append(f"{s.source}: {s.shown} = {_in_units(key, s.value)} differs from the logged {signal} "
                             f"{_in_units(key, value)} by {100 * _apart(s.value, value):.1f} %; the logged value is used")
        elif key in stated:
            values[key], sources[key] = stated[key].value, stated[key].source
        elif existing is not None and (key in CONDITION_KEYS or bundle_role == "plant"):
            # the bundle gives an operating value (the supply its valve logs measured), never a geometry
            # or a mass for a section to be written: those are the user's statement, checked against it
            values[key], sources[key] = getattr(existing.rig, key), bundle_name
        elif key in PHYSICAL_DEFAULTS:
            values[key], sources[key] = PHYSICAL_DEFAULTS[key], "default (dry air, standard atmosphere)"
        elif key == "temperature":
            values[key], sources[key] = DEFAULT_TEMPERATURE, "assumed"
            notes.append(f"temperature: no T logged and none stated: {DEFAULT_TEMPERATURE:g} K assumed (ISO 8778 "
                         f"reference air; 10 K off is 3.4 % in the mass flows); give [rig] temperature or log T")
        else:
            raise _missing(key, rig, frames, purpose)
    if existing is not None:
        _against_bundle(existing, bundle_name, values, sources, bundle_role, notes)
        if bundle_role == "plant":
            return ResolvedRig(existing.rig, dict.fromkeys(RIG_KEYS, bundle_name), tuple(notes),
                               {k: v[0] for k, v in logged.items()})
    try:
        geometry = RigGeometry(**values)
    except ParameterError as exc:  # a combination (a logged supply below the stated atmosphere)
        raise InputError(f"the rig from {', '.join(dict.fromkeys(sources.values()))}: {exc}") from None
    return ResolvedRig(geometry, sources, tuple(notes), {k: v[0] for k, v in logged.items()})


def _against_bundle(existing: Bundle, name: str, values: Mapping[str, float], sources: Mapping[str, str],
                    role: str, notes: list[str]) -> None:
    """The resolved values against the bundle's rig: identity keys must agree (target) or are noted (plant);
    operating values more than :data:`NOMINAL_TOLERANCE` apart are noted."""
    differ = []
    for key in RIG_KEYS:
        if sources[key] == name:
            continue
        ours = values[key]
        if key in CONDITION_KEYS:
            theirs, what = _bundle_condition(existing, key, role)
            if _apart(ours, theirs) > NOMINAL_TOLERANCE:
                kept = ("the bundle's rig keeps its own; each section records the conditions it was measured at"
                        if role == "target" else "the replay uses the bundle's")
                notes.append(f"{name}: {what} is {_in_units(key, theirs)}, this run's {key} {_in_units(key, ours)} "
                             f"({sources[key]}), {100 * _apart(ours, theirs):.1f} % apart; {kept}")
            continue
        theirs = getattr(existing.rig, key)
        if not math.isclose(ours, theirs, rel_tol=1e-12, abs_tol=0.0):
            if role == "target":
                raise InputError(f"{name}: rig.{key}: the bundle's rig has {theirs!r}, {sources[key]} {ours!r}; a bundle "
                                 f"describes one rig (write to a new bundle, or correct the rig file)")
            differ.append(f"{key} {ours:g} (bundle {theirs:g})")
    if differ:
        notes.append(f"the rig differs from {name}'s: {', '.join(differ)}; the replay uses the bundle's")


def _bundle_condition(existing: Bundle, key: str, role: str) -> tuple[float, str]:
    """The bundle's operating value to compare with: for a replay the valve map's own conditions (what the
    simulated flows use), else the bundle's rig."""
    if role == "plant" and existing.valve is not None:
        attribute = "supply_pressure" if key == "supply_pressure" else "supply_temperature"
        return float(getattr(existing.valve, attribute)), f"the valve map's {attribute} (valve.conditions)"
    return float(getattr(existing.rig, key)), f"the bundle's rig {key}"


def stated_summary(values: Mapping[str, float]) -> str:
    """What a rig record states, in a few words, and what it does not give (for ``identify inspect``).

    Parameters
    ----------
    values : rig key -> value [SI] (partial)

    Returns
    -------
    str : "stroke 1 m, piston area 0.000419 m^2, supply 700000 Pa; not given: moving_mass"
    """
    shown = (("stroke", "stroke"), ("piston_area", "piston area"), ("supply_pressure", "supply"))
    parts = [f"{label} {values[key]:g} {UNITS[key]}" for key, label in shown if key in values]
    missing = [key for key in RIG_KEYS if key not in values and key not in PHYSICAL_DEFAULTS]
    return "; ".join(([", ".join(parts)] if parts else []) + ([f"not given: {', '.join(missing)}"] if missing else []))
