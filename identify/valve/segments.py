"""The clamped-piston experiment found from the signals alone: clamp check, steps, noise levels.

A log is a valve-step log if the measured position stays constant within sensor noise (the
piston is clamped, docs/explanation/identification.md#the-valve-map-identify-valve: V_i = V_i0 + A y_clamp) and the command
holds stretches of constant value on both sides of the null. Nothing here reads the
workbench's experiment metadata.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant.errors import InputError

#: MAD -> standard deviation of a normal distribution
_MAD = 1.4826


class ValveDataError(InputError):
    """Logs that cannot give a valve map (moving piston, saturated sensor, one sign only, too short)."""


def noise_std(x: np.ndarray) -> float:
    """Robust white-noise std of a signal: MAD of second differences / sqrt(6).

    Second differences cancel a locally linear trend, so a ramping pressure does not inflate the
    estimate; the median ignores the few samples at a step's corner.

    Parameters
    ----------
    x : samples [any unit]

    Returns
    -------
    float : std [unit of x] (0 for fewer than 5 samples)
    """
    x = np.asarray(x, dtype=float)
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    return float(_MAD * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def first_difference_std(x: np.ndarray) -> float:
    """Robust std of a constant signal's noise: MAD of first differences / sqrt(2).

    Parameters
    ----------
    x : samples [any unit]

    Returns
    -------
    float : std [unit of x]
    """
    d = np.diff(np.asarray(x, dtype=float))
    if d.size < 2:
        return 0.0
    return float(_MAD * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def check_clamped(t: np.ndarray, y: np.ndarray, stroke: float, where: str, *, smooth_samples: int = 20,
                  noise_factor: float = 6.0) -> dict[str, float]:
    """Check that the piston does not move; return the clamp position and the position noise.

    The running mean of y over ``smooth_samples`` must stay within max(noise_factor * sigma_y, 2 ADC
    steps) of the log's median, sigma_y the robust noise of y (first differences). A motion of the
    size of a motion experiment (over 5 % of the stroke) is named as such.

    Parameters
    ----------
    t : time [s]; y : measured position [m]; stroke : L [m]; where : the log, for messages

    Returns
    -------
    dict : y_clamp [m] (median), y_noise [m], y_tolerance [m], y_deviation [m] (largest of the running mean)

    Raises
    ------
    ValveDataError : the piston moves (names the log, the time and the displacement [mm])
    """
    y = np.asarray(y, dtype=float)
    sigma = first_difference_std(y)
    levels = np.unique(y[: min(y.size, 2000)])
    lsb = float(np.min(np.diff(levels))) if levels.size > 1 else 0.0
    tol = max(noise_factor * sigma, 2.0 * lsb, 1e-6)
    # reference: where the log starts (so the message says when the piston left it)
    start = float(np.median(y[: max(smooth_samples, min(200, y.size))]))
    w = max(1, min(smooth_samples, y.size))
    mean = np.convolve(y, np.ones(w) / w, mode="valid")
    dev = np.abs(mean - start)
    worst = float(dev.max()) if dev.size else 0.0
    if worst > tol:
        k = int(np.argmax(dev > tol)) + w - 1  # the window's last sample: when the departure is seen
        span = float(y.max() - y.min())
        if span > 0.05 * stroke:
            raise ValveDataError(f"{where}: the piston moves over {span * 1e3:.1f} mm (from t = {t[k]:.3f} s): this "
                                 f"is a motion log, not a clamped-piston valve-step log; 'identify valve' needs the "
                                 f"piston clamped")
        raise ValveDataError(f"{where}: the piston is not clamped: y moves {worst * 1e3:.3f} mm from its initial "
                             f"{start:.4f} m, first at t = {t[k]:.3f} s (tolerance {tol * 1e3:.3f} mm = "
                             f"{noise_factor:g} x the position noise {sigma * 1e3:.3f} mm)")
    return {"y_clamp": float(np.median(y)), "y_noise": sigma, "y_tolerance": tol, "y_deviation": worst}


def check_not_saturated(name: str, x: np.ndarray, t: np.ndarray, where: str, *, min_run: int = 15,
                        ends: tuple[float, float] | None = None, end_tolerance: float = 2000.0) -> None:
    """A sensor pinned at its extreme: ``min_run`` or more consecutive identical readings at the
    signal's maximum or minimum (white noise of a few ADC steps makes such runs vanishingly rare).

    A chamber that settled at its physical end (atmosphere or supply) may read constant on a coarse
    or quiet sensor; that is no saturation, so a flat extreme within ``end_tolerance`` [Pa] of
    ``ends`` = (p_atm, ps) [Pa] is accepted.

    Parameters
    ----------
    name : the signal; x : its samples [Pa]; t : time [s]; where : the log, for messages;
    min_run : consecutive equal samples that count as pinned; ends : (p_atm, ps) [Pa] or None

    Raises
    ------
    ValveDataError : names the signal, the value [bar], where and how long it stays there
    """
    x = np.asarray(x, dtype=float)
    for label, extreme, end in (("maximum", x.max(), None if ends is None else ends[1]),
                                ("minimum", x.min(), None if ends is None else ends[0])):
        if end is not None and abs(extreme - end) <= end_tolerance:
            continue
        at = x == extreme
        if at.sum() < min_run:
            continue
        # longest run of consecutive samples at the extreme
        edges = np.diff(np.concatenate([[0], at.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        lengths = ends - starts
        j = int(np.argmax(lengths))
        if lengths[j] >= min_run:
            raise ValveDataError(f"{where}: {name} is saturated: it stays at its {label} {extreme / 1e5:.4f} bar for "
                                 f"{lengths[j]} consecutive samples from t = {t[starts[j]]:.3f} s (a sensor at the "
                                 f"end of its range); expected a noisy reading")


@dataclass
class Step:
    """One stretch of constant command in a log.

    log : the log's index; t0, t1 : its time span [s]; u : its median command [V];
    i0, i1 : sample indices [i0, i1); used : whether it gives flow data; reason : why not;
    chambers : per chamber, the used sample range (i_start, i_end) or None; ps : median supply [Pa] or None.
    """

    log: int
    t0: float
    t1: float
    u: float
    i0: int
    i1: int
    used: bool = False
    reason: str = ""
    chambers: dict[int, tuple[int, int] | None] = field(default_factory=dict)
    ps: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"log": self.log, "t0": round(self.t0, 6), "t1": round(self.t1, 6), "u": self.u, "used": self.used,
                "reason": self.reason, "ps": self.ps,
                "chambers": {str(k): (None if v is None else [int(v[0]), int(v[1])]) for k, v in self.chambers.items()}}


def find_steps(t: np.ndarray, u: np.ndarray, log: int, *, min_samples: int = 5) -> tuple[list[Step], float]:
    """Stretches of constant command (a change beyond the command's own noise starts a new one,
    and so does a gap in the time stamps longer than 1.5 sample periods).

    The tolerance is max(10 sigma_u, 0.01 V): sigma_u the robust noise of u's first differences,
    so a logged command with noise or quantisation still splits only at real changes.

    Parameters
    ----------
    t : time [s]; u : command [V]; log : the log's index (stored in each step); min_samples :
    shorter stretches are dropped

    Returns
    -------
    (steps, tolerance [V]) : the stretches of at least ``min_samples`` samples, and the tolerance
    """
    u = np.asarray(u, dtype=float)
    tol = max(10.0 * first_difference_std(u), 0.01)
    dt = np.diff(np.asarray(t, dtype=float))
    # a gap in the samples (rows the reader dropped) also ends a stretch: the differentiator
    # assumes evenly spaced samples
    gaps = dt > 1.5 * float(np.median(dt)) if dt.size else np.zeros(0, dtype=bool)
    cuts = np.flatnonzero((np.abs(np.diff(u)) > tol) | gaps) + 1
    bounds = np.concatenate([[0], cuts, [u.size]])
    steps = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < min_samples:
            continue
        steps.append(Step(log, float(t[a]), float(t[b - 1]), float(np.median(u[a:b])), int(a), int(b)))
    return steps, tol


def active_range(dp_dt_smooth: np.ndarray, start: int, stop: int, threshold: float) -> tuple[int, int] | None:
    """The samples of a step before the pressure settles.

    Parameters
    ----------
    dp_dt_smooth : smoothed dp/dt of the log [Pa/s]; start, stop : the step's usable samples;
    threshold : |dp/dt| below which the chamber counts as settled [Pa/s]

    Returns
    -------
    (start, k) or None : k one past the last sample above the threshold; None if none is
    """
    seg = np.abs(dp_dt_smooth[start:stop]) > threshold
    if not seg.any():
        return None
    last = int(np.flatnonzero(seg)[-1])
    return start, start + last + 1


def steps_table(steps: list[Step], names: list[str]) -> pd.DataFrame:
    """One row per step.

    Parameters
    ----------
    steps : the steps; names : log names by index

    Returns
    -------
    DataFrame : log, t0, t1 [s], u [V], used, reason
    """
    return pd.DataFrame([{"log": names[s.log], "t0": s.t0, "t1": s.t1, "u": s.u, "used": s.used, "reason": s.reason}
                         for s in steps])
