"""Checks of one log frame against the physics of its rig, shared by the valve and friction pipelines.

The reader checks each signal on its own (``logs/signal_checks.py``: a unit's plausible range);
these look at a frame's signals together and against the rig: two pressure columns that are one
signal (a rig file mapping both to one topic), chamber pressures below the atmosphere or above the
supply (gauge readings, a wrong scale), and, for frames handed to a pipeline directly rather than
read from a log, the reader's unit checks. Each returns ``None`` or one sentence saying what the
data show and what to check; the pipelines prefix the log and raise their own error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from servopneu.plant.rig import RigGeometry

from .logs import signal_checks

#: share of rows on which two signals must read the same value to be called one signal [-]
SAME_SHARE = 0.99
#: share of samples outside [p_atm, ps] (beyond the margin) that makes a pressure implausible [-]
OUTSIDE_SHARE = 0.01


def _topic(frame: pd.DataFrame, name: str) -> str | None:
    spec = (frame.attrs.get("signals") or {}).get(name)
    if not isinstance(spec, dict) or not spec.get("topic"):
        return None
    field = spec.get("field")
    return f"{spec['topic']}{' ' + field if field else ''}"


def same_signal(frame: pd.DataFrame, names: Sequence[str] = ("p1", "p2", "ps")) -> str | None:
    """Two columns that read the same value on (nearly) every row are one signal mapped twice.

    Two sensors never agree to the last bit on 99 % of their samples: their noise is independent.

    Parameters
    ----------
    frame : the log frame; names : the columns compared pairwise (those present)

    Returns
    -------
    str or None : which two, on how many rows, and what the rig file maps them to
    """
    present = [n for n in names if n in frame]
    for i, a in enumerate(present):
        for b in present[i + 1:]:
            x, y = frame[a].to_numpy(dtype=float), frame[b].to_numpy(dtype=float)
            if x.size == 0:
                continue
            equal = int(np.count_nonzero(x == y))
            if equal < SAME_SHARE * x.size:
                continue
            ta, tb = _topic(frame, a), _topic(frame, b)
            mapped = (f"; the rig file maps both to {ta}" if ta is not None and ta == tb
                      else f" ({a} on {ta}, {b} on {tb})" if ta is not None and tb is not None else "")
            rows = "every row" if equal == x.size else f"{equal} of {x.size} rows"
            return (f"{a} and {b} are the same signal (identical values on {rows}){mapped}; expected two sensors: "
                    f"map each of [signals.{a}] and [signals.{b}] to its own sensor's topic")
    return None


def supply_of(frame: pd.DataFrame, rig: RigGeometry) -> tuple[float, str]:
    """The supply pressure the chambers are bounded by: the logged ps's median, else the rig's.

    Parameters
    ----------
    frame : the log frame; rig : its geometry (supply_pressure [Pa])

    Returns
    -------
    (ps [Pa], what it is, for messages)
    """
    if "ps" in frame and len(frame):
        return float(np.median(frame["ps"].to_numpy(dtype=float))), "the logged ps"
    return float(rig.supply_pressure), "the rig's supply_pressure"


def pressure_range(frame: pd.DataFrame, rig: RigGeometry, *, margin: float) -> str | None:
    """Chamber pressures must lie between the atmosphere and the supply (absolute pressures, SI).

    A chamber fed by a valve from the supply and vented to the atmosphere can be neither below
    p_atm nor above ps, except for a short overshoot when a moving piston compresses it; a
    reading outside [p_atm - m, ps + m] on more than 1 % of the samples is a gauge sensor, a wrong
    scale or offset, or a wrong supply.

    Parameters
    ----------
    frame : the log frame (p1, p2 [Pa], optionally ps [Pa]); rig : the rig (p_atm, supply);
    margin : m as a fraction of ps - p_atm [-] (noise and overshoot allowed)

    Returns
    -------
    str or None : the signal, its extreme [bar], the bound it crosses and a likely fix
    """
    ps, source = supply_of(frame, rig)
    pa = float(rig.atmospheric_pressure)
    m = margin * max(ps - pa, 0.0)
    for name in ("p1", "p2"):
        if name not in frame or not len(frame):
            continue
        p = frame[name].to_numpy(dtype=float)
        low, high = p < pa - m, p > ps + m
        if np.count_nonzero(low) > OUTSIDE_SHARE * p.size:
            share = 100.0 * np.count_nonzero(low) / p.size
            return (f"{name} reads down to {p.min() / 1e5:.4g} bar, below the atmospheric {pa / 1e5:.4g} bar on "
                    f"{share:.0f} % of the samples; expected absolute pressures [Pa]: a gauge sensor needs "
                    f"offset = {pa:g} in [signals.{name}]")
        if np.count_nonzero(high) > OUTSIDE_SHARE * p.size:
            share = 100.0 * np.count_nonzero(high) / p.size
            return (f"{name} reads up to {p.max() / 1e5:.4g} bar, above the supply {ps / 1e5:.4g} bar ({source}) "
                    f"on {share:.0f} % of the samples; a chamber cannot exceed its supply: check the scale and "
                    f"offset of [signals.{name}] (and of ps, or [rig] supply_pressure)")
    return None


def units(frame: pd.DataFrame, rig: RigGeometry) -> str | None:
    """The reader's unit checks (``logs/signal_checks.py``) on a frame handed over directly.

    A frame read from a log passed them already (the call is then a cheap repeat).

    Parameters
    ----------
    frame : the log frame (t [s] and the signals in SI); rig : the rig (stroke, supply)

    Returns
    -------
    str or None : the signal and what is implausible about its values
    """
    if "t" not in frame or not len(frame):
        return None
    t_ns = np.round(frame["t"].to_numpy(dtype=float) * 1e9).astype(np.int64)
    for name in ("y", "p1", "p2", "ps", "u", "y_ref", "T"):
        if name not in frame:
            continue
        problem = signal_checks.check_plausible(name, frame[name].to_numpy(dtype=float), 1.0, 0.0, rig, t_ns,
                                                int(t_ns[0]))
        if problem:
            return f"{name}: {problem}"
    return None
