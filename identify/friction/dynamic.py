"""Dynamic LuGre parameters by simulation error (paper eq. 12 with eqs 7-9).

Each *window* is a short stretch of one log (a reversal, a stick, a slip, a presliding swing):
the mechanical subsystem alone, ``M y'' = A (p1 - p2)(t) - F_a`` (F_e = 0), is simulated by
:func:`servopneu.plant.simulate_mechanics` driven by the measured pneumatic force, from the
state the data give at the window's start, and compared with the measured position. Windows
are short because the free mass driven by a measured force drifts: a force error integrates
twice, and sliding in the Stribeck region is unstable open-loop (the closed loop that ran on the
rig is not simulated). Windows of several logs are fitted jointly with shared parameters.

Initial bristle state, from the force balance at the window's start (eqs 7-8 solved for z):
``F_a = sigma0 z + sigma1 (v - sigma0 |v| z / g(v)) + sigma2 v``
``=> z0 = (F_a - (sigma1 + sigma2) v) / (sigma0 (1 - sigma1 |v| / g(v)))``, bounded to
``|z0| <= g(v)/sigma0`` (eqs 10-11).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from servopneu.plant import LuGre, simulate_mechanics
from servopneu.plant.friction import stribeck
from servopneu.plant.simulator import default_mechanics_step, mechanics_samples, substeps_for

from .segments import END_STOP_MARGIN, Signals

#: a log takes part in the windows only if its smoothed span exceeds this [m] and PRESLIDING_NOISE times
#: its running mean's noise (takes_part)
MIN_PRESLIDING = 1e-5
PRESLIDING_NOISE = 10.0
#: window length [s] of one simulation-error window
WINDOW = 0.3
#: at most this many windows per log (evenly spread over the candidates), and in all
MAX_WINDOWS_PER_LOG = 40
MAX_WINDOWS = 400


@dataclass(frozen=True)
class Window:
    """One simulation window: samples [i0, i1) of log ``log``; kind "reversal", "stick-slip",
    "presliding" or "low-speed"; the measured force [N] and position [m] over it, the start state
    the simulation uses (y0 [m], v0 [m/s], friction0 [N]), the measured one (``measured_v0``,
    ``measured_friction0``; the same until :mod:`.startstate` estimates the start) with its standard
    deviations ``v0_std`` [m/s], ``friction0_std`` [N], and the position noise ``y_std`` [m]."""

    log: str
    kind: str
    t0: float
    t1: float
    force: np.ndarray
    y: np.ndarray
    y0: float
    v0: float
    friction0: float
    dt: float
    friction: np.ndarray | None = None
    v0_std: float = 5e-4
    friction0_std: float = 0.1
    y_std: float = 2e-5
    measured_v0: float | None = None
    measured_friction0: float | None = None

    def __post_init__(self) -> None:
        # v0, friction0 start the simulation (estimated by startstate.fit_with_starts); the measured
        # ones stay the prior's centre
        if self.measured_v0 is None:
            object.__setattr__(self, "measured_v0", self.v0)
        if self.measured_friction0 is None:
            object.__setattr__(self, "measured_friction0", self.friction0)

    def to_dict(self) -> dict:
        return {"log": self.log, "kind": self.kind, "t0": round(float(self.t0), 6), "t1": round(float(self.t1), 6)}


def start_bristles(friction0: np.ndarray, v0: np.ndarray, lugre: LuGre) -> np.ndarray:
    """Bristle deflection z0 [m] from the start friction [N] and velocity [m/s] (force balance of eqs
    7-8, module docstring), bounded by Fs/sigma0 (paper eqs 10-11); element-wise."""
    g = stribeck(v0, lugre.Fc, lugre.Fs, lugre.vs)
    den = lugre.sigma0 * np.maximum(1.0 - lugre.sigma1 * np.abs(v0) / g, 0.05)
    bound = lugre.Fs / lugre.sigma0
    return np.clip((friction0 - (lugre.sigma1 + lugre.sigma2) * v0) / den, -bound, bound)


def initial_bristle(friction0: float, v0: float, lugre: LuGre) -> float:
    """:func:`start_bristles` of one window [m]."""
    return float(start_bristles(np.float64(friction0), np.float64(v0), lugre))


def find_windows(sig: Signals, *, v_slow: float, kind_hint: str | None = None, window: float = WINDOW,
                 max_windows: int = MAX_WINDOWS_PER_LOG, y_noise: float = 2e-5) -> list[Window]:
    """Candidate windows of one log: stretches of ``window`` [s] that reach |v| < v_slow [m/s]
    (rest, reversal, stick, slow slip), move the piston measurably (more than 5 position-noise
    steps ``y_noise`` [m]) or change the force, and stay clear of the end stops.

    kind_hint : "presliding" for logs that never leave presliding (their windows are named so).
    At most ``max_windows``, evenly spread over the candidates.
    """
    n = int(round(window / sig.dt))
    if sig.t.size < n + 2:
        return []
    y_s = savgol_filter(sig.y, min(51, (sig.y.size // 2) * 2 - 1), 3, mode="interp")
    out: list[tuple[int, str]] = []
    force_noise = 2.0 * float(np.median(np.abs(np.diff(sig.force)))) + 1e-9
    for tile in range(0, sig.t.size - n - n // 3, n):
        # start where the piston is slowest in the tile's first third (in a stick rather than inside a
        # slip): the centred SG velocity there is accurate, while a slip's narrow velocity peak is
        # smoothed by the filter and would start the simulation with a wrong v0
        i0 = tile + int(np.argmin(np.abs(sig.v[tile:tile + n // 3])))
        i1 = i0 + n
        seg_y = sig.y[i0:i1]
        if seg_y.min() < END_STOP_MARGIN or seg_y.max() > sig.stroke - END_STOP_MARGIN:
            continue
        v = sig.v[i0:i1]
        slow = np.abs(v) < v_slow
        if not slow.any():
            continue
        moved = np.ptp(seg_y) > 5 * y_noise
        pushed = np.ptp(sig.force[i0:i1]) > 10 * force_noise
        if not (moved or pushed):
            continue
        if kind_hint:
            kind = kind_hint
        elif np.any(np.sign(v[~slow]) > 0) and np.any(np.sign(v[~slow]) < 0):
            kind = "reversal"
        elif slow.all():
            kind = "stick"
        else:
            kind = "slip"
        out.append((i0, kind))
    if len(out) > max_windows:
        pick = np.unique(np.linspace(0, len(out) - 1, max_windows).round().astype(int))
        out = [out[k] for k in pick]
    v0_std, friction0_std, y_std = start_state_noise(sig)
    return [Window(sig.name, kind, float(sig.t[i0]), float(sig.t[i0 + n - 1]),
                   np.ascontiguousarray(sig.force[i0:i0 + n]), np.ascontiguousarray(sig.y[i0:i0 + n]),
                   float(y_s[i0]), float(sig.v[i0]), float(sig.friction[i0]), sig.dt,
                   np.ascontiguousarray(sig.friction[i0:i0 + n]), v0_std, friction0_std, y_std)
            for i0, kind in out]


def smoothed_span(y: np.ndarray) -> float:
    """Range [m] of the position y [m] after a 51-sample running mean (0 for shorter logs)."""
    return float(np.ptp(np.convolve(y, np.ones(51) / 51, mode="valid"))) if y.size > 51 else 0.0


def takes_part(y: np.ndarray) -> bool:
    """Whether a log's position y [m] moves enough to take part in the fit. A presliding log moves less
    than the pipeline's MIN_MOTION, 0.2 mm (the bristles deflect ~Fs/sigma0: 0.5 mm on stiff ones, and
    the sticky rig's lab loop moved its 0.5 mm and 3 mm presliding sines by 23 and 74 um): it takes part
    where its smoothed span clears PRESLIDING_NOISE times the running mean's own noise, which a clamped
    piston's does not."""
    return smoothed_span(y) > max(MIN_PRESLIDING, PRESLIDING_NOISE * white_noise_std(y) / math.sqrt(51))


def white_noise_std(x: np.ndarray) -> float:
    """Standard deviation of the white noise on a smooth signal sampled fast [same unit]: from the
    second differences (noise variance times 6, the signal's part negligible at 1 kHz), by the
    median absolute deviation so that steps and slips do not count."""
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def start_state_noise(sig: Signals) -> tuple[float, float, float]:
    """Standard deviations of a window's measured start velocity [m/s] and friction [N] and of the
    position [m], from the log's own noise (:func:`white_noise_std` of y and of the force) through the
    Savitzky-Golay filters of :func:`~.segments.signals_from_frame` (noise gain ||h||):
    sd_v = sd_y ||h_v||, sd_F^2 = (sd_force ||h_0||)^2 + (M sd_y ||h_a||)^2.

    Each at least the position's ADC-like floor (a noise-free log would otherwise pin the start states)."""
    nv = int(round(sig.windows["velocity"] / sig.dt))
    na = int(round(sig.windows["acceleration"] / sig.dt))
    y_std = max(white_noise_std(sig.y), 1e-7)
    f_std = white_noise_std(sig.force)
    h_v = float(np.linalg.norm(savgol_coeffs(nv, 3, deriv=1, delta=sig.dt)))
    h_0 = float(np.linalg.norm(savgol_coeffs(na, 3)))
    h_a = float(np.linalg.norm(savgol_coeffs(na, 3, deriv=2, delta=sig.dt)))
    v_std = y_std * h_v
    friction_std = math.hypot(f_std * h_0, sig.mass * y_std * h_a)
    return v_std, max(friction_std, 1e-6), y_std


def simulate_window(win: Window, lugre: LuGre, mass: float, *, v0: float | None = None,
                    frame: bool = False, nsub: int | None = None, with_friction: bool = False) -> np.ndarray:
    """Simulated position [m] over a window, driven by its measured force (eq. 12, F_e = 0), from
    the window's measured start state (``v0`` [m/s] overrides the start velocity).

    The same computation as :func:`servopneu.plant.simulate_mechanics` (through
    :func:`servopneu.plant.simulator.mechanics_samples`: a fit simulates hundreds of windows per evaluation and the DataFrame it builds would
    cost more than the simulation; ``frame=True`` goes through the public function, which the tests
    compare against). ``with_friction``: return (N, 2) columns y [m] and F_a [N].
    """
    v0 = win.v0 if v0 is None else v0
    z0 = initial_bristle(win.friction0, v0, lugre)
    t_end = (win.y.size - 1) * win.dt
    if frame:
        out = simulate_mechanics(lugre, mass, win.force, t_end, win.dt, win.y0, v0, z0=z0)
        return out["y"].to_numpy()
    if nsub is None:
        nsub = substeps_for(win.dt, default_mechanics_step(lugre, mass, win.dt))
    out = mechanics_samples(lugre, mass, win.force, win.dt, nsub, win.y0, v0, z0)
    return out[:, [0, 3]] if with_friction else out[:, 0]


def window_error(win: Window, lugre: LuGre, mass: float, nsub: int | None = None) -> np.ndarray:
    """Simulated minus measured position [m] over one window, the start position eliminated.

    The free mass is invariant under a shift of y, so the start position is a nuisance parameter
    eliminated exactly by removing the mean error. The start velocity is the Savitzky-Golay
    estimate (noise ~0.2 mm/s): its error dies out within the bristle or viscous time constant
    (micrometres), and estimating it per window instead would absorb the bristle mode that
    carries sigma1 (tried: sigma1 errors grew from ~20 % to ~70 % on a stiff-bristle truth).
    """
    y = simulate_window(win, lugre, mass, nsub=nsub)
    e = y - win.y
    return e - e.mean()


def window_residual(windows: Sequence[Window], mass: float, scale: float,
                    nsub: int | None = None) -> Callable[[LuGre], np.ndarray]:
    """r(lugre) = (y_sim - y_meas)/scale over all windows, concatenated [-]; a window whose simulation
    runs away (non-finite) counts as a large constant error rather than failing the fit."""
    def residual(lugre: LuGre) -> np.ndarray:
        parts = []
        for win in windows:
            try:
                r = window_error(win, lugre, mass, nsub) / scale
            except ValueError:
                r = np.full(win.y.size, np.nan)
            parts.append(np.where(np.isfinite(r), r, 1e3))
        return np.concatenate(parts) if parts else np.zeros(0)
    return residual


def integrated_correlation_time(residual: np.ndarray, lengths: Sequence[int]) -> float:
    """Integrated autocorrelation time [samples] of a residual made of pieces of ``lengths``:
    1 + 2 sum of the pooled autocorrelation up to its first negative value. Least-squares
    covariances assume independent samples; stderr are scaled by its square root."""
    pieces, start = [], 0
    for n in lengths:
        pieces.append(residual[start:start + n] - residual[start:start + n].mean())
        start += n
    var = sum(float(np.dot(p, p)) for p in pieces)
    if var <= 0:
        return 1.0
    tau = 1.0
    max_lag = max(1, min(lengths) // 2) if lengths else 1
    for lag in range(1, max_lag):
        c = sum(float(np.dot(p[:-lag], p[lag:])) for p in pieces if p.size > lag) / var
        if c <= 0:
            break
        tau += 2.0 * c
    return tau


def fixed_substeps(lugre: LuGre, mass: float, dt: float, margin: float = 3.0) -> int:
    """Substeps per sample for a whole fit: those of :func:`default_mechanics_step` for bristles
    ``margin`` times stiffer and more damped than ``lugre``, held fixed so that the residual is a
    smooth function of the parameters (a step count that changed with sigma0 would make it jump)."""
    stiff = LuGre(lugre.sigma0 * margin, lugre.sigma1 * margin, lugre.sigma2 * margin, lugre.Fc,
                  lugre.Fs, lugre.vs)
    return substeps_for(dt, default_mechanics_step(stiff, mass, dt))

