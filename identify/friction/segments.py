"""Signals and segments of motion logs: velocity, acceleration, measured friction, and what each
stretch of a log is (steady sliding, stick-slip, rest, end stop), found from the signals alone.

Velocity and acceleration come from centred Savitzky-Golay filters (zero lag: a centred
polynomial fit has no phase shift, so v, a and the pressures stay aligned sample for sample);
the price is the window's smoothing, stated in :class:`Signals`. Friction is the mechanical
force balance with no external force, ``F_a = A (p1 - p2) - M a`` (paper eq. 12, F_e = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from servopneu.plant.errors import InputError
from servopneu.plant.rig import RigGeometry

#: SG window for the velocity [s] and for the acceleration [s] (cubic fits)
VELOCITY_WINDOW = 0.051
ACCEL_WINDOW = 0.101
#: window [s] of the running statistics used to classify the motion
CLASSIFY_WINDOW = 0.5
#: end-stop margin [m]: samples this close to 0 or the stroke are an end stop
END_STOP_MARGIN = 0.005
#: largest change of the mean friction between the halves of a steady part, relative [-]
STATIONARY = 0.02
#: shortest stick-slip move [s] whose slips give break-away peaks (a constant-velocity run, not a swing)
MIN_STICK_SLIP_MOVE = 5.0
#: a slip drops the friction by at least this fraction of its break-away peak [-]
SLIP_DROP = 0.03
#: velocity [m/s] at which a break-away peak enters the map (F_ss(0+) = Fs; any v << vs)
BREAK_AWAY_VELOCITY = 1e-5
#: stops shorter than this [s] inside a move of one direction are sticks of a stick-slip, not a reversal
MERGE_GAP = 3.0
#: running-mean window [s] on which a move's plateau is judged (shorter for short moves)
PLATEAU_WINDOW = 2.0
#: relative half-width of a move's plateau about its cruise velocity [-]
PLATEAU_BAND = 0.1


@dataclass(frozen=True)
class Signals:
    """One log on a uniform time base with derived signals (SI).

    name : the log's name; t [s], y [m], force = A (p1 - p2) [N], v [m/s], a [m/s^2] (centred
    Savitzky-Golay, no lag; windows ``windows`` [s]), friction = force - M a [N] (eq. 12, F_e = 0);
    dt : sample period [s]; mass [kg], area [m^2], stroke [m] : from the rig.
    """

    name: str
    t: np.ndarray
    y: np.ndarray
    force: np.ndarray
    v: np.ndarray
    a: np.ndarray
    friction: np.ndarray
    dt: float
    mass: float
    area: float
    stroke: float
    windows: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Segment:
    """A stretch [t0, t1] [s] of one log and what it is.

    kind : "steady" (near-constant velocity), "stick-slip", "break-away" (the friction peak before a
    slip, a point of the map near Fs), "rest", "end-stop", "transient";
    used : whether the static map uses it; reason : why (not) in one phrase;
    v_mean [m/s], friction_mean [N], friction_std [N] (over the part used), samples.
    """

    log: str
    kind: str
    t0: float
    t1: float
    used: bool
    reason: str
    v_mean: float = math.nan
    friction_mean: float = math.nan
    friction_std: float = math.nan
    samples: int = 0

    def to_dict(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return None if math.isnan(x) else float(x)

        return {"log": self.log, "kind": self.kind, "t0": round(float(self.t0), 6), "t1": round(float(self.t1), 6),
                "used": bool(self.used), "reason": self.reason, "v_mean": num(self.v_mean),
                "friction_mean": num(self.friction_mean), "friction_std": num(self.friction_std),
                "samples": int(self.samples)}


def _odd(n: float, at_least: int) -> int:
    k = max(at_least, int(round(n)))
    return k if k % 2 else k + 1


#: a step between samples longer than this many sample periods is a gap, not jitter
MAX_GAP = 5.0


def uniform(t: np.ndarray, where: str) -> tuple[np.ndarray, float]:
    """A uniform time base over t [s] (the median sample period dt [s]) for resampling a log whose
    stamps jitter (ROS 2 recorders stamp on arrival); an InputError for non-increasing times or a gap
    longer than MAX_GAP periods (interpolating over it would fake a motion)."""
    if t.size < 3:
        raise InputError(f"{where}: expected a motion log of at least 3 samples, found {t.size}")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise InputError(f"{where}: t: expected strictly increasing times [s], found a step of {d[k]:g} s "
                         f"at t = {t[k]:g} s")
    dt = float(np.median(d))
    if np.max(d) > MAX_GAP * dt:
        k = int(np.argmax(d))
        raise InputError(f"{where}: t: expected samples every {dt:g} s, found a gap of {d[k]:g} s at "
                         f"t = {t[k]:g} s (cut the log at the gap)")
    n = int(np.floor((t[-1] - t[0]) / dt)) + 1
    return t[0] + dt * np.arange(n), dt


def signals_from_frame(frame: pd.DataFrame, rig: RigGeometry, name: str) -> Signals:
    """:class:`Signals` of one log frame (columns t [s], y [m], p1, p2 [Pa absolute]).

    Parameters
    ----------
    frame : a log as :func:`servopneu.identify.read_log` returns it (or the same columns)
    rig : the rig's geometry (piston area, moving mass, stroke)
    name : the log's name, for messages

    Samples are put on a uniform time base (linear interpolation, the median period) first:
    Savitzky-Golay filters assume one. Row k of the frame is taken as one instant for every
    signal (the reader pairs the topics of one control tick).

    Returns
    -------
    Signals

    Raises
    ------
    InputError : a missing or non-finite column, a gap in the times, a log too short to differentiate.
    """
    where = f"log {name}"
    for col in ("t", "y", "p1", "p2"):
        if col not in frame:
            raise InputError(f"{where}: no {col} signal; friction needs t, y, p1, p2")
        bad = ~np.isfinite(frame[col].to_numpy(dtype=float))
        if bad.any():
            raise InputError(f"{where}: {col}: expected finite values, found {int(bad.sum())} non-finite")
    t_raw = frame["t"].to_numpy(dtype=float)
    t, dt = uniform(t_raw, where)
    column = {c: np.interp(t, t_raw, frame[c].to_numpy(dtype=float)) for c in ("y", "p1", "p2")}
    y = column["y"]
    nv = _odd(VELOCITY_WINDOW / dt, 5)
    na = _odd(ACCEL_WINDOW / dt, 7)
    if y.size < na:
        raise InputError(f"{where}: expected at least {na} samples ({ACCEL_WINDOW:g} s) to differentiate y, "
                         f"found {y.size}")
    v = savgol_filter(y, nv, 3, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(y, na, 3, deriv=2, delta=dt, mode="interp")
    # the same centred smoothing on the force keeps F_a = A pD - M a consistent in bandwidth
    force = rig.piston_area * (column["p1"] - column["p2"])
    friction = savgol_filter(force, na, 3, mode="interp") - rig.moving_mass * a
    return Signals(name, t, y, force, v, a, friction, dt, rig.moving_mass, rig.piston_area, rig.stroke,
                   {"velocity": nv * dt, "acceleration": na * dt})


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the True runs of a boolean array."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _merge(runs: list[tuple[int, int]], gap: int, stop: np.ndarray) -> list[tuple[int, int]]:
    """Join runs separated by fewer than ``gap`` samples that contain no end stop."""
    out: list[tuple[int, int]] = []
    for i0, i1 in runs:
        if out and i0 - out[-1][1] < gap and not stop[out[-1][1]:i0].any():
            out[-1] = (out[-1][0], i1)
        else:
            out.append((i0, i1))
    return out


def _running_mean(x: np.ndarray, n: int) -> np.ndarray:
    c = np.cumsum(np.concatenate([[0.0], x]))
    out = np.empty_like(x)
    h = n // 2
    idx = np.arange(x.size)
    lo = np.clip(idx - h, 0, x.size)
    hi = np.clip(idx + h + 1, 0, x.size)
    out[:] = (c[hi] - c[lo]) / (hi - lo)
    return out


def cruise_level(vl: np.ndarray, band: float) -> float:
    """The velocity [m/s] a move cruises at: the median of the most populated relative band
    [c, (1 + band) c] of its running-mean velocity ``vl`` [m/s] (one sign).

    Not the median of the whole move: the ramp up, the catch-up after a reversal and the braking
    are part of the move, and where they take a large share of it (fast runs, short cruises, a long
    catch-up) they pull the median out of the +-band of the cruise, which then falls apart into
    fragments whose lengths depend on the noise. The cruise is where the velocity stays longest, so
    the densest band finds it whatever the share of the transients.
    """
    a = np.sort(np.abs(vl))
    a = a[a > 0.0]
    if a.size == 0:
        return float(np.median(vl))
    counts = np.searchsorted(a, (1.0 + band) * a, side="right") - np.arange(a.size)
    k = int(np.argmax(counts))
    sign = 1.0 if float(np.median(vl)) >= 0.0 else -1.0
    return sign * float(np.median(a[k:k + int(counts[k])]))


def break_aways(sig: Signals, i0: int, i1: int, sign: float, *, lead: float = 0.3) -> list[Segment]:
    """The break-away peaks of a stick-slipping move [i0, i1) in direction ``sign`` (at least
    MIN_STICK_SLIP_MOVE long, its mean velocity steady over most of it): for each slip
    (velocity rising above 60 % of the move's 95th percentile after at least 50 ms below 5 % of it
    within the last 0.5 s), the largest friction in the ``lead`` [s] before the slip. A slowly loaded
    LuGre contact breaks away at about Fs = F_ss(0+) (the bristles reach g(v)/sigma0 while v is
    still a small creep; on test truths the peaks sat within 0.1 % of Fs, above F_ss at the creep
    velocity), so each peak is a map point at v = +-BREAK_AWAY_VELOCITY (docs/explanation/identification.md#the-valve-map-identify-valve: the information
    on Fs of a stick-slipping rig is in these peaks). The force is smoothed less here (21 samples) than for the
    map, so that the peak is not rounded off.
    """
    v = sign * sig.v[i0:i1]
    if (i1 - i0) * sig.dt < MIN_STICK_SLIP_MOVE:
        return []   # not a steady stick-slip (e.g. a presliding swing): its load varies from slip to slip
    mean = _running_mean(v, max(3, int(round(PLATEAU_WINDOW / sig.dt))))
    if np.mean(np.abs(mean - np.median(mean)) <= 0.5 * abs(float(np.median(mean)))) < 0.6:
        return []   # the mean velocity is not steady over the move: a swing, not a driven stick-slip
    light = savgol_filter(sig.force[i0:i1], _odd(0.021 / sig.dt, 5), 3, mode="interp") - sig.mass * sig.a[i0:i1]
    f = sign * light
    vmax = float(np.percentile(v, 95))
    hi, lo = v > 0.6 * vmax, v < 0.05 * vmax
    back_n, lead_n, stick_n = int(round(0.5 / sig.dt)), int(round(lead / sig.dt)), int(round(0.05 / sig.dt))
    out: list[Segment] = []
    last_peak = -1
    for k in np.flatnonzero(hi[1:] & ~hi[:-1]) + 1:
        back = max(0, k - back_n)
        # a real stick (the piston nearly at rest for 50 ms) before the slip: a slip out of a slow
        # glide breaks away below Fs
        if int(lo[back:k].sum()) < stick_n or k - lead_n < 0:
            continue
        p = k - lead_n + int(np.argmax(f[k - lead_n:k]))
        if p <= last_peak:
            continue   # the same slip seen again (the velocity chattering about the threshold)
        if f[p] <= 0.0:
            continue   # friction not opposing the move (a reversal's force still from the other way)
        last_peak = p
        after = f[k:k + lead_n]
        if after.size == 0 or float(after.min()) > (1.0 - SLIP_DROP) * float(f[p]):
            continue   # no drop after the peak: a glide speeding up (e.g. a presliding swing), not a slip
        out.append(Segment(sig.name, "break-away", float(sig.t[i0 + p]), float(sig.t[i0 + k]), True,
                           "friction peak before a slip: Fs", sign * BREAK_AWAY_VELOCITY,
                           sign * float(f[p]), 0.0, 1))
    if out:
        # slips of one steady stick-slip move break away at one level; an odd low one was a slip
        # triggered early (a glide, a disturbance): keep the peaks within 5 % of the move's top decile
        top = float(np.percentile([abs(s.friction_mean) for s in out], 90))
        out = [s for s in out if abs(s.friction_mean) >= 0.95 * top]
    return out


def find_segments(sig: Signals, *, v_min: float = 5e-4, max_scatter: float = 0.6, stuck_fraction: float = 0.05,
                  skip_distance: float | None = None, min_duration: float = 0.3) -> list[Segment]:
    """Classify one log into segments from its signals alone.

    A *move* is a run of one velocity sign with the running-mean speed (over ``CLASSIFY_WINDOW``)
    above ``v_min`` [m/s], away from the end stops (``END_STOP_MARGIN``). Its *plateau* is the
    longest stretch whose running-mean velocity is within ``PLATEAU_BAND`` (10 %) of the move's cruise
    velocity (:func:`cruise_level`: the densest velocity band, not the median of the whole move).
    A plateau in which more than ``stuck_fraction`` of the samples are (almost) at rest
    (|v| < 0.1 |cruise|), or whose velocity scatter exceeds ``max_scatter`` times the cruise
    velocity, is stick-slip: it is not a
    steady point of the friction-velocity map (the dynamic fit uses it). Of a steady plateau the
    bristle transient after the velocity change is skipped: the first ``skip_distance`` [m] of
    travel (default: the first half of the plateau, until the bristle stiffness is known).

    Parameters
    ----------
    sig : the log's signals
    v_min : slowest motion that counts as moving [m/s]
    max_scatter : largest relative velocity scatter of a steady plateau [-]
    stuck_fraction : fraction of samples at rest that makes a plateau stick-slip [-]
    skip_distance : travel skipped at the start of a plateau [m] (None: half the plateau)
    min_duration : shortest usable steady part [s]

    Returns
    -------
    list of Segment, in time order
    """
    n = sig.t.size
    w = max(3, int(round(CLASSIFY_WINDOW / sig.dt)))
    vm = _running_mean(sig.v, w)
    stop = (sig.y < END_STOP_MARGIN) | (sig.y > sig.stroke - END_STOP_MARGIN)
    segments: list[Segment] = []
    for i0, i1 in _runs(stop):
        segments.append(Segment(sig.name, "end-stop", sig.t[i0], sig.t[i1 - 1], False, "at an end stop"))
    for sign in (1.0, -1.0):
        moving = (sign * vm > v_min) & ~stop
        for i0, i1 in _merge(_runs(moving), int(round(MERGE_GAP / sig.dt)), stop):
            if (i1 - i0) * sig.dt < min_duration:
                continue
            # a stick-slipping move is steady only on average: judge the plateau on a window
            # spanning several slips where the move is long enough
            wl = max(3, min(int(round(PLATEAU_WINDOW / sig.dt)), (i1 - i0) // 8))
            vl = _running_mean(sig.v[i0:i1], wl)
            med = cruise_level(vl, PLATEAU_BAND)
            near = np.abs(vl - med) <= PLATEAU_BAND * abs(med)
            plateaus = _runs(near)
            j0, j1 = max(plateaus, key=lambda p: p[1] - p[0])
            j0, j1 = i0 + j0, i0 + j1
            seg_v = sig.v[j0:j1]
            stuck = float(np.mean(np.abs(seg_v) < 0.1 * abs(med)))
            scatter = float(np.std(seg_v) / abs(med))
            if stuck > stuck_fraction or scatter > max_scatter:
                segments.append(Segment(sig.name, "stick-slip", sig.t[j0], sig.t[j1 - 1], False,
                                        f"stick-slip ({stuck:.0%} of samples at rest, velocity scatter "
                                        f"{scatter:.0%}): not a steady point; break-away peaks and "
                                        f"simulation windows instead", med, samples=j1 - j0))
                segments += break_aways(sig, i0, i1, sign)
                continue
            if skip_distance is None:
                k0 = j0 + (j1 - j0) // 2
                why = "first half skipped (bristle transient)"
            else:
                travel = np.abs(sig.y[j0:j1] - sig.y[j0])
                k0 = j0 + int(np.searchsorted(travel, skip_distance)) if travel[-1] > skip_distance else j1
                why = f"first {skip_distance * 1e3:.3g} mm skipped (bristle transient)"
            if (j1 - k0) * sig.dt < min_duration:
                segments.append(Segment(sig.name, "transient", sig.t[j0], sig.t[j1 - 1], False,
                                        f"too short after the bristle transient ({(j1 - k0) * sig.dt:.2g} s)",
                                        med, samples=j1 - j0))
                continue
            f = sig.friction[k0:j1]
            half = f.size // 2
            drift = float(np.mean(f[half:]) - np.mean(f[:half]))
            if abs(drift) > STATIONARY * abs(float(np.mean(f))):
                # the bristles are still relaxing (or the piston still catching up): not the steady map
                segments.append(Segment(sig.name, "transient", sig.t[k0], sig.t[j1 - 1], False,
                                        f"friction still changing ({drift:+.3g} N between halves)",
                                        float(np.mean(sig.v[k0:j1])), samples=j1 - k0))
                continue
            segments.append(Segment(sig.name, "steady", sig.t[k0], sig.t[j1 - 1], True, why,
                                    float(np.mean(sig.v[k0:j1])), float(np.mean(f)), float(np.std(f)), j1 - k0))
    if not any(s.kind in ("steady", "stick-slip") for s in segments) and n:
        pass
    return sorted(segments, key=lambda s: s.t0)
