"""The closed-loop references of a plan: constant-velocity ramps (friction-velocity map), slow small sines
(presliding) and the paper's tracking references (validation), all inside the stroke margin and below the
speed limit.

Ramps follow datasets.experiments.motion_runs: without friction compensation the cascade loop is a spring
of stiffness KD lambda (paper eqs 26-27); the piston lags the reference by about F_ss(v) / (KD lambda) and
after a reversal unwinds about twice that, so each move's measuring window starts after a catch-up
distance 3 F_ss(v) / (KD lambda) + lag_distance, F_ss the controller's nominal friction map (docs/explanation/models.md#lugre-friction-eqs-79,
eqs 7-9 at steady state). A speed fits the stroke if catch-up + v (accel_time + min_measure_time) fits
inside the margins; accel_time = max(min_accel_time, 2.1875 v / max_accel) keeps the reference's
acceleration below max_accel (2.1875 = peak of the smooth step's slope, eq. 55).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from servopneu.controller.references import PaperPolynomial, PaperSine, Reference, StepTrain
from servopneu.datasets.experiments import RampReference, SlowSine

from .settings import PlanError, PlanSettings

#: the smooth step's peak slope ds/dtau (eq. 55): peak speed of a transition = 2.1875 distance / time
PEAK_SLOPE = 2.1875
_CATCH_UP_FACTOR = 3.0


def accel_time(settings: PlanSettings, v: float) -> float:
    """Acceleration time of a ramp at speed v [m/s]: max(min_accel_time, 2.1875 v / max_accel) [s].

    Parameters
    ----------
    settings : the plan settings; v : speed [m/s]

    Returns
    -------
    float : [s]
    """
    return max(settings.min_accel_time, PEAK_SLOPE * v / settings.max_accel)


def catch_up(settings: PlanSettings, friction: Callable[[float], float], stiffness: float, v: float) -> float:
    """Catch-up distance after a reversal: 3 F_ss(v) / (KD lambda) + lag_distance [m] (module docstring).

    Parameters
    ----------
    settings : the plan settings; friction : F_ss(v) [N] of the nominal model; stiffness : KD lambda [N/m]
    v : speed [m/s]

    Returns
    -------
    float : [m]
    """
    return _CATCH_UP_FACTOR * abs(float(friction(v))) / stiffness + settings.lag_distance


def needed_travel(settings: PlanSettings, friction: Callable[[float], float], stiffness: float, v: float) -> float:
    """Shortest move [m] at speed v [m/s]: catch-up + v (accel_time + min_measure_time).

    Parameters
    ----------
    settings, friction, stiffness : as :func:`catch_up`; v : speed [m/s]

    Returns
    -------
    float : [m]
    """
    return catch_up(settings, friction, stiffness, v) + v * (accel_time(settings, v) + settings.min_measure_time)


def ramp_speeds(settings: PlanSettings, friction: Callable[[float], float], stiffness: float,
                span: float) -> tuple[list[float], str]:
    """Log-spaced ramp speeds [m/s] from min_speed up to the fastest that fits ``span`` [m] (at most
    max_ramp_speed and max_speed), and a note on what capped the top speed.

    Parameters
    ----------
    settings, friction, stiffness : as :func:`catch_up`; span : usable stroke inside the margins [m]

    Returns
    -------
    tuple : (speeds [m/s], note)

    Raises
    ------
    PlanError : the slowest ramp does not fit (names [rig] stroke and what to change).
    """
    v_min = settings.min_speed
    need = needed_travel(settings, friction, stiffness, v_min)
    if need > span:
        raise PlanError(
            f"[rig] stroke: the slowest ramp ({v_min * 1e3:g} mm/s) needs {need:.3g} m between the stroke margins "
            f"(catch-up {catch_up(settings, friction, stiffness, v_min):.3g} m = 3 F_ss/(KD lambda) + lag_distance, "
            f"plus {settings.min_measure_time:g} s measuring), found {span:.3g} m; use a longer stroke, a smaller "
            f"stroke_margin, or raise [controller] KD or lambda (catch-up ~ 1/(KD lambda))")
    v_top = min(settings.max_ramp_speed, settings.max_speed)
    note = f"top speed {v_top:g} m/s (max_ramp_speed {settings.max_ramp_speed:g}, max_speed {settings.max_speed:g})"
    if v_top <= v_min:
        raise PlanError(f"plan max_speed: expected above min_speed = {v_min:g} m/s, found {v_top:g} m/s")
    grid = np.geomspace(v_min, v_top, 400)
    fits = np.array([needed_travel(settings, friction, stiffness, v) <= span for v in grid])
    if not fits.all():
        v_top = float(grid[fits][-1])  # grid[0] = min_speed fits (checked above)
        note = f"top speed {v_top:.3g} m/s: the fastest whose catch-up and {settings.min_measure_time:g} s window fit the stroke"
    speeds = sorted({round(float(v), 6) for v in np.geomspace(v_min, v_top, settings.motion_speeds)})
    return speeds, note


def ramp(settings: PlanSettings, friction: Callable[[float], float], stiffness: float, lo: float, hi: float,
         v: float) -> tuple[RampReference, dict[str, Any]]:
    """One speed's out-and-back ramp centred in [lo, hi] [m], and its record (segments with measuring windows).

    Parameters
    ----------
    settings, friction, stiffness : as :func:`catch_up`; lo, hi : the stroke margins [m]; v : speed [m/s]

    Returns
    -------
    tuple : (RampReference, record: speed, accel_time, travel, catch_up, waypoints, segments)
    """
    ta = accel_time(settings, v)
    dist = catch_up(settings, friction, stiffness, v)
    travel = min(hi - lo, v * (settings.cruise_time + ta) + dist)
    mid = 0.5 * (lo + hi)
    a, b = mid - travel / 2, mid + travel / 2
    ref = RampReference((a, b, a), v, ta, hold=1.0, lead=0.5)
    segments = ref.segments()
    for seg in segments:
        seg["t_measure_start"] = seg["t_cruise_start"] + dist / v
    return ref, {"speed": v, "accel_time": ta, "travel": travel, "catch_up": dist, "waypoints": [a, b, a],
                 "segments": segments}


def presliding(settings: PlanSettings, stroke: float, lo: float, hi: float) -> list[tuple[str, Reference, float, dict[str, Any]]]:
    """Slow sines of the presliding amplitudes [m] and frequencies [Hz] about mid-stroke, then the
    presliding step-response runs: trains of position steps (:class:`StepTrain`) of each step amplitude,
    whose ring-downs carry sigma1 where the bristles are stiff (identify/friction/ringdown.py).

    Parameters
    ----------
    settings : the plan settings; stroke : [m]; lo, hi : the stroke margins [m]

    Returns
    -------
    list : (name, reference, duration [s], record) per (amplitude, frequency) and per step amplitude;
        the record's ``y0`` is where the piston rests before the run [m]

    Raises
    ------
    PlanError : an amplitude that leaves the margins or a sine or step faster than max_speed.
    """
    out = []
    centre = 0.5 * stroke
    for amp in settings.presliding_amplitudes:
        if centre - amp < lo or centre + amp > hi:
            raise PlanError(f"plan presliding_amplitudes: {amp:g} m about mid-stroke leaves the stroke margins "
                            f"[{lo:g}, {hi:g}] m; expected at most {0.5 * (hi - lo):g} m")
        for f in settings.presliding_frequencies:
            if amp * 2 * math.pi * f > settings.max_speed:
                raise PlanError(f"plan presliding_frequencies: {f:g} Hz at {amp:g} m peaks at "
                                f"{amp * 2 * math.pi * f:.3g} m/s, above max_speed = {settings.max_speed:g} m/s")
            lead = 1.0
            name = f"presliding-{amp * 1e6:04.0f}um-{f * 1e3:04.0f}mHz"
            out.append((name, SlowSine(centre, amp, f, lead), lead + settings.presliding_cycles / f,
                        {"amplitude": amp, "frequency": f, "centre": centre, "cycles": settings.presliding_cycles,
                         "lead": lead, "y0": centre - amp}))
    for amp in settings.presliding_step_amplitudes:
        if centre + amp > hi:
            raise PlanError(f"plan presliding_step_amplitudes: {amp:g} m above mid-stroke leaves the stroke margins "
                            f"[{lo:g}, {hi:g}] m; expected at most {hi - centre:g} m")
        rise = settings.presliding_step_rise
        # peak of the smooth step's ds/dtau (eq. 55): 2.1875
        if 2.1875 * amp / rise > settings.max_speed:
            raise PlanError(f"plan presliding_step_rise: {amp:g} m in {rise:g} s peaks at {2.1875 * amp / rise:.3g} m/s, "
                            f"above max_speed = {settings.max_speed:g} m/s")
        ref = StepTrain(centre, amp, rise, settings.presliding_step_hold, settings.presliding_steps)
        out.append((f"presliding-steps-{amp * 1e6:04.0f}um", ref, ref.duration + 0.5,
                    {"test": "steps", "amplitude": amp, "rise": rise, "hold": ref.hold, "steps": ref.steps,
                     "centre": centre, "lead": ref.lead, "y0": centre}))
    return out


def tracking(settings: PlanSettings, stroke: float, lo: float, hi: float) -> tuple[list[tuple[str, Reference]], list[str]]:
    """The paper's references (eqs 55-56 polynomial, 2 rad/s sine) fitted into the margins and the speed limit.

    The polynomial runs between max(lo, 0.05 L) and min(hi, 0.95 L) (the paper's 0.05-0.95 m on its 1 m
    stroke); its rise time grows from 2 s if its peak speed 2.1875 distance / rise would pass max_speed.
    The sine has amplitude min(0.45 L, (hi - lo)/2) about the middle of the margins and omega = min(2 rad/s,
    max_speed / amplitude).

    Parameters
    ----------
    settings : the plan settings; stroke : [m]; lo, hi : the stroke margins [m]

    Returns
    -------
    tuple : ([(name, Reference)], notes on what was resized)
    """
    notes = []
    low, high = max(lo, 0.05 * stroke), min(hi, 0.95 * stroke)
    rise = 2.0
    if PEAK_SLOPE * (high - low) / rise > settings.max_speed:
        rise = PEAK_SLOPE * (high - low) / settings.max_speed
        notes.append(f"paper-polynomial: rise time {rise:.3g} s (not 2 s) to stay below max_speed")
    amp = min(0.45 * stroke, 0.5 * (hi - lo))
    omega = min(2.0, settings.max_speed / amp)
    if omega < 2.0:
        notes.append(f"paper-sine: omega {omega:.3g} rad/s (not 2 rad/s) to stay below max_speed")
    return [("paper-polynomial", PaperPolynomial(low=low, high=high, rise=rise, hold=2.0)),
            ("paper-sine", PaperSine(amplitude=amp, omega=omega, centre=0.5 * (lo + hi)))], notes
