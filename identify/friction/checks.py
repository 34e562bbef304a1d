"""What motion logs must show before LuGre friction is fitted to them.

Friction is dissipative: at steady speed it opposes the motion, so the force that keeps the piston
moving, A (p1 - p2) - M y'' = F (paper eq. 12 with F_e = 0), points along the velocity on average.
A force balance pointing against the motion is a wiring mistake (p1 and p2 swapped, or y inverted),
and every parameter fitted to it is meaningless. Per log, before that: the signals are their own
sensors, the chamber pressures lie between the atmosphere and the supply, and a position that moves
under a logged reference y_ref stays near it (a scale slip between the two, cm for m, moves it away and
shrinks its span; a position beyond the stroke the unit check names).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant.errors import InputError

from .. import frame_checks
from .segments import END_STOP_MARGIN, Signals

#: chamber pressures may exceed [p_atm, ps] by this share of ps - p_atm: a moving piston compresses
#: or expands a chamber faster than the valve fills or vents it [-]
PRESSURE_MARGIN = 0.1
#: samples moving faster than this [m/s] (and than half the log's cruising speed) enter the force-direction check
MOVING = 1e-3
#: correlation time of the measured friction [s] (the acceleration filter's span): samples this far apart count once
CORRELATION_TIME = 0.1
#: significance [standard errors] of a force balance against the motion
SIGNIFICANCE = 3.0
#: a logged reference must span this much [m] for the position to be compared with it ...
REFERENCE_SPAN = 0.01
#: ... and a position whose span differs from the reference's by more than this factor either way, and
#: which sits away from it, has another scale
SPAN_FACTOR = 3.0


def check_frame(frame: pd.DataFrame, name: str, rig: Any) -> None:
    """One motion log's signals against each other and the rig.

    Parameters
    ----------
    frame : the log (t [s], y [m], p1, p2 [Pa], optionally ps [Pa], y_ref [m]); name : the log;
    rig : its RigGeometry

    Raises
    ------
    InputError : a unit the reader would refuse, a signal mapped twice, a pressure outside
        [p_atm, ps], a position whose span disagrees with its reference's by a scale factor
    """
    for problem in (frame_checks.units(frame, rig), frame_checks.same_signal(frame),
                    frame_checks.pressure_range(frame, rig, margin=PRESSURE_MARGIN),
                    reference_span(frame, rig.stroke)):
        if problem:
            raise InputError(f"log {name}: {problem}")


def reference_span(frame: pd.DataFrame, stroke: float) -> str | None:
    """A position that follows a logged reference stays near it; one read with a wrong scale k does not.

    A tracking loop lags and overshoots by tens of percent of a move, and a stuck piston under a
    presliding reference moves far less than it, but both stay where the reference is. A scale slip
    between y and y_ref (cm or mm read with another unit's scale) makes the spans differ by the factor
    k and puts the position (1 - k) of its distance from y = 0 away from the reference: both are
    required (span ratio outside 1/3..3, medians further apart than half the reference's span and 5 %
    of the stroke).

    Parameters
    ----------
    frame : the log (y, y_ref [m]); stroke : the rig's stroke L [m]

    Returns
    -------
    str or None : both spans, where each sits, and the likely cause
    """
    if "y_ref" not in frame or "y" not in frame or not len(frame):
        return None
    y, ref = frame["y"].to_numpy(dtype=float), frame["y_ref"].to_numpy(dtype=float)
    ref_span, span = float(np.ptp(ref)), float(np.ptp(y))
    if ref_span < REFERENCE_SPAN:
        return None
    ratio = span / ref_span
    apart = abs(float(np.median(y)) - float(np.median(ref)))
    if 1.0 / SPAN_FACTOR <= ratio <= SPAN_FACTOR or apart <= max(0.5 * ref_span, 0.05 * stroke):
        return None
    return (f"y spans {1e3 * span:.4g} mm about {float(np.median(y)):.4g} m while its reference y_ref spans "
            f"{1e3 * ref_span:.4g} mm about {float(np.median(ref)):.4g} m ({ratio:.3g} x): expected the position "
            f"near its reference; one of them has the wrong scale (a position in mm or cm read with another "
            f"unit's scale?): check scale in [signals.y] and [signals.y_ref]")


def _direction(sig: Signals) -> tuple[float, float, int, bool] | None:
    """(mean friction along the motion at steady speed [N], its stderr [N], samples, both directions) of one
    log, the force offset removed where the log moves both ways (a pressure-sensor offset adds to one
    direction what it takes from the other)."""
    inside = (sig.y > END_STOP_MARGIN) & (sig.y < sig.stroke - END_STOP_MARGIN)
    if not inside.any():
        return None
    # steady speed: at least half the log's cruising speed (its 90th percentile), where the bristles have
    # settled and F is the steady-state friction; slower samples hold reversals and sticks
    fast = max(MOVING, 0.5 * float(np.quantile(np.abs(sig.v[inside]), 0.9)))
    pos, neg = inside & (sig.v > fast), inside & (sig.v < -fast)
    n_pos, n_neg = int(pos.sum()), int(neg.sum())
    if n_pos + n_neg == 0:
        return None
    along = np.sign(sig.v) * sig.friction
    if n_pos and n_neg:
        offset = 0.5 * (float(np.mean(sig.friction[pos])) + float(np.mean(sig.friction[neg])))
        value = 0.5 * (float(np.mean(sig.friction[pos])) - float(np.mean(sig.friction[neg])))
        spread = float(np.std(np.sign(sig.v[pos | neg]) * (sig.friction[pos | neg] - offset)))
    else:
        sel = pos | neg
        value, spread = float(np.mean(along[sel])), float(np.std(along[sel]))
    n = n_pos + n_neg
    independent = max(1.0, n * sig.dt / CORRELATION_TIME)
    return value, spread / math.sqrt(independent), n, bool(n_pos and n_neg)


def check_force_direction(signals: Sequence[Signals]) -> None:
    """The measured friction must oppose the motion (on average over the logs that move).

    Parameters
    ----------
    signals : the logs' signals (v [m/s], friction = A (p1 - p2) - M a [N], y [m])

    Raises
    ------
    InputError : the force balance points against the motion beyond its noise (names the logs)
    """
    found = {s.name: d for s in signals if (d := _direction(s)) is not None}
    # a log moving both ways shows the friction free of a force offset; where any does, only those decide
    both = {name: d for name, d in found.items() if d[3]}
    per_log = both or found
    if not per_log:
        return
    n = sum(d[2] for d in per_log.values())
    mean = sum(d[0] * d[2] for d in per_log.values()) / n
    se = math.sqrt(sum((d[1] * d[2]) ** 2 for d in per_log.values())) / n
    if mean >= -SIGNIFICANCE * se:
        return
    against = [name for name, d in per_log.items() if d[0] < 0]
    label = ", ".join(against) if len(against) <= 3 else f"{against[0]} and {len(against) - 1} more"
    raise InputError(f"log {label}: the pneumatic force A (p1 - p2) - M y'' pushes against the motion: "
                     f"{-mean:.3g} +- {se:.2g} N against the velocity on average at steady speed "
                     f"({len(against)} of {len(per_log)} moving logs); friction opposes the motion, so the force "
                     f"that moves the piston must point with it: p1 and p2 are swapped, or y is inverted "
                     f"(check [signals.p1] is the chamber at y = 0, and the sign of scale in [signals.y])")


def check_motion_logs(loaded: Sequence[tuple[str, pd.DataFrame, Any, Any]], signals: Sequence[Signals]) -> None:
    """Every check of this module, before the friction fit.

    Parameters
    ----------
    loaded : (name, frame, RigGeometry, log record) per log; signals : their :class:`Signals`

    Raises
    ------
    InputError : the first problem found (one line naming the log)
    """
    for name, frame, rig, _ in loaded:
        check_frame(frame, name, rig)
    check_force_direction(signals)
