"""sigma0 and sigma1 from the presliding windows where the bristle mode rings (paper eqs 7-9 and 12, F_e = 0).

sigma1 damps the bristle mode, sqrt(sigma0/M) [rad/s] with damping ratio
``zeta = (sigma1 + sigma2) / (2 sqrt(sigma0 M))`` (eqs 7-8 linearised about z = 0, v = 0). On stiff
bristles (sigma2/sigma0 of a few samples) a slow presliding swing or a stick hardly excites that
mode and the slips' break-away timing is what carries sigma1 in the joint fit: -70 ... +160 % between
data sets of one rig (tests/identify/friction, scripts/friction_acceptance.py). A fast force change
well below break-away (a position step of a fraction of Fs/sigma0 under the lab's loop:
``identify plan``'s presliding steps) makes the piston ring for tens of milliseconds, and the
ring-down is the damping itself.

The windows used are picked from the signals: the measured friction stays below EXCITED_FRICTION x Fs
(no slip, so Fc, Fs, vs hardly act) and the measured force changes by more than EXCITED_SWING x Fs within a
quarter period of the bristle mode (the mode is excited; slow sines and the motion runs' sticks and
reversals change it 10 times slower). sigma0 (the ring's frequency) and sigma1 (its decay) are then fitted
on them, Fc, Fs, vs, sigma2 held at the joint fit's values, every window's start state estimated
(:mod:`.startstate`). The identification takes both from the ring-downs where the samples resolve the
ring (a period of at least :data:`~.uncertainty_policy.RINGDOWN_MIN_SAMPLES` samples), else it keeps the joint fit's sigma0 (static
deflections) and refits sigma1 alone with it: on a heavy stiff-bristle truth (8 kg, sigma0 4e4 N/m, an
11 Hz mode, 89 samples per period) the joint fit put sigma0 18-33 % high and sigma1 fitted with it came out
+61 ... +221 %, both fitted on the ring-downs -1.3 and -2.3 %; on a light very stiff one (1.5 kg, 3e5 N/m,
71 Hz, 14 samples) the joint sigma0 was +0.1 % and the ring-downs' -7.8 %, while at 27 samples (1.6e5 N/m
on 2.9 kg) they give -3.7 %, from 42 samples up (sticky) within 3.3 %.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from servopneu.plant import LuGre

from .dynamic import Window, white_noise_std, window_error
from .startstate import WindowBatch, fit_with_starts, profiled_stderr, with_starts

#: a window takes part if the 99th percentile of its measured |friction| stays below this fraction of Fs
EXCITED_FRICTION = 0.5
#: ... and the measured force changes by more than this fraction of Fs within a quarter period of the bristle
#: mode, (pi/2) sqrt(M/sigma0) (and by more than EXCITED_NOISE times the force noise): the mode is excited.
#: Measured (lab loop, 1 kHz, typical sensors; sticky rig plan rehearsal, three stiff truths): windows
#: holding one of 0.1-1 mm position steps 0.16-0.82; every window of the slow presliding sines, and the
#: sticks and reversals of motion runs from 5 to 320 mm/s, below 0.08
EXCITED_SWING = 0.15
EXCITED_NOISE = 20.0
#: sigma1 is taken from the ring-downs only with at least this many windows
MIN_EXCITED_WINDOWS = 8
#: the fit starts from the joint sigma1 and from this fraction of it (its cost has local minima)
START_FRACTIONS = (1.0, 0.3)


@dataclass(frozen=True)
class RingdownFit:
    """sigma0 [N/m] and sigma1 [N s/m] fitted on ``windows`` ring-down windows with their cluster-robust
    ``stderr`` (clusters = windows; ``{"sigma0": ..., "sigma1": ...}``, sigma1 only where sigma0 was held;
    :data:`~.uncertainty_policy.RINGDOWN_UNCERTAINTY` not included), the other four held; ``starts`` the windows' estimated start states."""

    sigma0: float
    sigma1: float
    stderr: dict
    windows: tuple[Window, ...]
    starts: np.ndarray

    def to_record(self) -> dict:
        """The fit record's entry (free-form settings)."""
        return {"sigma0": self.sigma0, "sigma1": self.sigma1, "stderr": dict(self.stderr),
                "windows": len(self.windows), "logs": sorted({w.log for w in self.windows})}


def ringdown_period(sigma0: float, mass: float) -> float:
    """Period [s] of the undamped bristle mode, 2 pi sqrt(M/sigma0) (eqs 7-8 linearised about z = 0, v = 0):
    sigma0 [N/m], mass [kg]."""
    return 2.0 * math.pi * math.sqrt(mass / sigma0)


def force_swing(win: Window, lugre: LuGre, mass: float) -> float:
    """Largest change [N] of the window's measured force within a quarter period of the bristle mode,
    (pi/2) sqrt(M/sigma0) [s] (sigma0 of ``lugre`` [N/m], ``mass`` [kg])."""
    k = max(1, int(round(0.25 * ringdown_period(lugre.sigma0, mass) / win.dt)))
    f = win.force
    return float(np.max(np.abs(f[k:] - f[:-k]))) if f.size > k else 0.0


def excited_windows(windows: Sequence[Window], lugre: LuGre, mass: float) -> list[Window]:
    """The windows below break-away whose force excites the bristle mode (module docstring)."""
    out = []
    for win in windows:
        if win.friction is None or float(np.quantile(np.abs(win.friction), 0.99)) >= EXCITED_FRICTION * lugre.Fs:
            continue
        if force_swing(win, lugre, mass) > max(EXCITED_SWING * lugre.Fs, EXCITED_NOISE * white_noise_std(win.force)):
            out.append(win)
    return out


def fit_ringdown(windows: Sequence[Window], lugre: LuGre, mass: float, nsub: int, *,
                 vary_sigma0: bool = True) -> RingdownFit | None:
    """sigma0 (if ``vary_sigma0``, else that of ``lugre``) and sigma1 on the excited windows of ``windows``,
    the other four of ``lugre`` held; None with fewer than MIN_EXCITED_WINDOWS of them.

    Parameters
    ----------
    windows : simulation windows (any kind; the excited ones are picked)
    lugre : the joint fit (its sigma0 picks the windows and, with its sigma1, starts the search)
    mass : moving mass [kg]; nsub : fixed substeps per sample

    Returns
    -------
    RingdownFit or None
    """
    excited = excited_windows(windows, lugre, mass)
    if len(excited) < MIN_EXCITED_WINDOWS:
        return None
    batch = WindowBatch.of(excited)
    fits = [fit_with_starts(batch, dataclasses.replace(lugre, sigma1=f * lugre.sigma1), mass, nsub,
                            vary=(vary_sigma0, True, False), max_iterations=60, search=True)
            for f in START_FRACTIONS]
    best = min(fits, key=lambda fit: fit.cost)
    labels = [f"{w.log}@{w.t0:.6f}" for w in excited]
    sd = profiled_stderr(batch, best.lugre, mass, nsub, best.starts, labels, vary=(vary_sigma0, True, False))
    stderr = {n: sd.get(n, math.inf) for n in (("sigma0", "sigma1") if vary_sigma0 else ("sigma1",))}
    return RingdownFit(best.lugre.sigma0, best.lugre.sigma1, stderr, tuple(excited), best.starts)


def ringdown_curves(fit: RingdownFit, lugre: LuGre, joint: LuGre, mass: float, nsub: int) -> pd.DataFrame:
    """The ring-down windows for a figure: per window (``window``, ``log``) t [s], y_measured [m],
    y_simulated [m] with ``lugre`` (the ring-down's sigma0, sigma1) and y_joint [m] with ``joint`` (the
    joint fit's), both from the window's estimated start state, the start position eliminated as in the
    fit (mean error removed)."""
    rows = []
    for k, win in enumerate(with_starts(fit.windows, fit.starts)):
        rows.append(pd.DataFrame({"log": win.log, "window": k, "t": win.t0 + np.arange(win.y.size) * win.dt,
                                  "y_measured": win.y,
                                  "y_simulated": win.y + window_error(win, lugre, mass, nsub),
                                  "y_joint": win.y + window_error(win, joint, mass, nsub)}))
    return pd.concat(rows, ignore_index=True)
