"""Checks of one logged signal: time stamps, finiteness, physical plausibility of the unit.

Each check returns ``None`` or one sentence saying what was expected and what was found
(with a fix where the cause is likely, e.g. "is it in bar? set scale = 1e5"); the reader
prefixes the file, signal and topic.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from servopneu.plant.rig import P_ATM, PLAUSIBLE, RigGeometry

#: plausible median of a logged absolute pressure [Pa]: chambers sit between atmosphere
#: and supply (up to a high 25 bar); a median well below atmosphere is a unit error
PRESSURE_RANGE = (0.8e5, 25e5)
#: |u| above this is not a valve command [V]
U_MAX = 15.0
#: air temperature range [K]
T_RANGE = (200.0, 400.0)
#: raw pressure units a logger may use, tried in this order: (name, Pa per unit)
_PRESSURE_UNITS = (("bar", 1e5), ("kPa", 1e3), ("MPa", 1e6), ("psi", 6894.757), ("hPa (mbar)", 1e2), ("Pa", 1.0))
_LENGTH_UNITS = (("mm", 1e-3), ("cm", 1e-2), ("um", 1e-6), ("m", 1.0))


def _t(t_ns: np.ndarray, k: int, origin_ns: int) -> str:
    return f"t = {(int(t_ns[k]) - origin_ns) / 1e9:.6g} s"


def check_times(t_ns: np.ndarray, origin_ns: int) -> str | None:
    """Time stamps must increase strictly (in file order).

    Parameters
    ----------
    t_ns : a signal's time stamps [ns].
    origin_ns : the log's first time stamp [ns]; times in the message are [s] after it.

    Returns
    -------
    str or None
        What is wrong (duplicated or backward stamps, the first of them), or None.
    """
    if len(t_ns) < 2:
        return None
    dt = np.diff(t_ns)
    bad = dt <= 0
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    dup = int(np.count_nonzero(dt == 0))
    back = int(np.count_nonzero(dt < 0))
    what = " and ".join(p for p in (f"{dup} duplicated" if dup else "", f"{back} going backwards" if back else "") if p)
    return (f"time stamps must increase strictly, found {what} (first at message {k + 1}: "
            f"{_t(t_ns, k + 1, origin_ns)} after {_t(t_ns, k, origin_ns)})")


def check_finite(values: np.ndarray, t_ns: np.ndarray, origin_ns: int) -> str | None:
    """Values must be finite numbers.

    Parameters
    ----------
    values : a signal's values.
    t_ns : their time stamps [ns].
    origin_ns : the log's first time stamp [ns].

    Returns
    -------
    str or None
        How many values are NaN or infinite and where the first is, or None.
    """
    bad = ~np.isfinite(values)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    return (f"{int(bad.sum())} NaN or infinite values, first at {_t(t_ns, k, origin_ns)} "
            f"(message {k}: {values[k]!r}); expected finite numbers")


def _factor(value: float) -> str:
    """1e5 rather than 100000: the way a user writes a unit factor in a rig file."""
    exponent = np.log10(abs(value))
    if exponent == round(exponent) and value > 0:
        return "1" if exponent == 0 else f"1e{int(round(exponent))}"
    return f"{value:g}"


def _suggest_scale(raw: float, units: tuple[tuple[str, float], ...], lo: float, hi: float, offset: float) -> str | None:
    for unit, factor in units:
        if lo <= raw * factor + offset <= hi:
            return f"is it in {unit}? set scale = {_factor(factor)}"
    return None


def check_plausible(signal: str, values: np.ndarray, scale: float, offset: float,
                    rig: RigGeometry | Mapping[str, float], t_ns: np.ndarray, origin_ns: int) -> str | None:
    """Is a signal in SI in the range its unit implies?

    Pressures [Pa absolute] between vacuum and a few times the supply, positions [m] within
    about the stroke, |u| [V] at most :data:`U_MAX`, temperatures [K] of air.

    Parameters
    ----------
    signal : the signal name (y, p1, p2, ps, u, y_ref, T).
    values : its values in SI.
    scale, offset : the mapping that made them SI (to suggest another scale in the message).
    rig : the rig, or the rig values known (stroke [m], else the longest plausible stroke;
        atmospheric pressure [Pa], else the standard atmosphere).
    t_ns : time stamps [ns]; origin_ns : the log's first [ns].

    Returns
    -------
    str or None
        What is implausible and which scale or offset would fix it, or None.
    """
    if len(values) == 0:
        return None
    known = rig.to_dict() if isinstance(rig, RigGeometry) else rig
    if signal in ("p1", "p2", "ps"):
        return _pressure(values, scale, offset, float(known.get("atmospheric_pressure", P_ATM)), t_ns, origin_ns)
    if signal in ("y", "y_ref"):
        return _position(values, scale, offset, known.get("stroke"))
    if signal == "u":
        peak = float(np.max(np.abs(values)))
        if peak <= U_MAX:
            return None
        k = int(np.argmax(np.abs(values)))
        raw = (values[k] - offset) / scale
        hint = "is it in mV? set scale = 1e-3" if abs(raw) * 1e-3 <= U_MAX else "check scale and offset"
        return (f"|u| reaches {peak:.4g} V at {_t(t_ns, k, origin_ns)}; expected at most {U_MAX:g} V relative "
                f"to the valve null; {hint}")
    if signal == "T":
        median = float(np.median(values))
        if T_RANGE[0] <= median <= T_RANGE[1]:
            return None
        raw = (median - offset) / scale
        hint = ("is it in degC? set offset = 273.15" if T_RANGE[0] <= raw + 273.15 <= T_RANGE[1]
                else "check scale and offset")
        return f"median {median:.4g} K is not a plausible air temperature (expected {T_RANGE[0]:g} to {T_RANGE[1]:g} K); {hint}"
    return None


def _pressure(values: np.ndarray, scale: float, offset: float, atmospheric_pressure: float,
              t_ns: np.ndarray, origin_ns: int) -> str | None:
    lo, hi = PRESSURE_RANGE
    median = float(np.median(values))
    if not lo <= median <= hi:
        raw = (median - offset) / scale
        hint = _suggest_scale(raw, _PRESSURE_UNITS, lo, hi, 0.0)
        if hint is None:
            hint = "check scale and offset"
            for unit, factor in _PRESSURE_UNITS:
                if lo <= raw * factor + atmospheric_pressure <= hi:
                    scale = "" if factor == 1.0 else f"scale = {_factor(factor)} and "
                    hint = f"is it gauge pressure{'' if factor == 1.0 else ' in ' + unit}? set {scale}offset = {atmospheric_pressure:g}"
                    break
        return f"median {median:.4g} Pa is not a plausible absolute pressure (expected {lo:g} to {hi:g} Pa); {hint}"
    nonpositive = values <= 0
    if nonpositive.any():
        k = int(np.argmax(nonpositive))
        return (f"{int(nonpositive.sum())} values <= 0 Pa (first at {_t(t_ns, k, origin_ns)}: {values[k]:.4g} Pa); "
                f"an absolute pressure is positive; is it gauge pressure? set offset = {atmospheric_pressure:g}")
    return None


def _position(values: np.ndarray, scale: float, offset: float, stroke: float | None) -> str | None:
    # a stroke not known yet: no position beyond the longest plausible stroke
    length = PLAUSIBLE["stroke"].upper if stroke is None else stroke
    lo, hi = -0.05 * length, 1.05 * length
    vmin, vmax = float(values.min()), float(values.max())
    if lo <= vmin and vmax <= hi:
        return None
    raw_min, raw_max = sorted(((vmin - offset) / scale, (vmax - offset) / scale))
    hint = "check scale and offset (y is 0 at the chamber-1 end)"
    for unit, factor in _LENGTH_UNITS:
        if lo <= raw_min * factor + offset and raw_max * factor + offset <= hi:
            hint = f"is it in {unit}? set scale = {_factor(factor)}"
            break
    return (f"values from {vmin:.4g} to {vmax:.4g} m lie outside the stroke [{lo:g}, {hi:g}] m "
            + (f"(L = {length:g} m from the rig); " if stroke is not None else
               f"(the rig's stroke is not known: {length:g} m, the longest plausible); ") + hint)
