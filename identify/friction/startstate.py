"""sigma0, sigma1 and Fs with each window's start state estimated too (errors in variables).

A window's simulation starts from the velocity and the friction the smoothing filters measured at
its first sample (:mod:`.dynamic`). Those carry noise (the Savitzky-Golay velocity about
sigma_y ||h_v||, ~0.5 mm/s for 20 um of position noise; the friction the force noise and M a), and
on stiff bristles a slip's break-away time is so sensitive to the start that a fit with the start
held at the measured values is biased: more damping makes the simulated slip less sensitive to a
wrong start, so sigma1 came out 2-4 times too large (on a truth with sigma0 = 8e4 N/m: +200 %). Here the
start velocity and friction of every window are parameters with the measurement as a Gaussian prior
(maximum a posteriori; the errors-in-variables treatment of Söderström 2007, *Automatica* 43,
939-958): residual ``[(y_sim - y)/sigma_y, (v0 - v0_meas)/sd_v, (F0 - F0_meas)/sd_F]`` per window.

Fs is fitted with sigma0 and sigma1: a slip's break-away happens when the bristle force reaches
about Fs, so a 1 % error of the map's Fs (an extrapolation of the steady curve to v = 0) moved the
simulated break-aways enough to pull sigma0 +11 % and sigma1 4x away (same data, map held).

Three global parameters and two per window give block-arrow normal equations; Levenberg-Marquardt
reduces them by the Schur complement to a 3x3 system per iteration (the structure of bundle
adjustment, Triggs et al. 2000, *Vision Algorithms*, LNCS 1883, section 6.1). scipy's
``least_squares`` with a sparse Jacobian solves the same problem only inexactly (LSMR) and took
10-20x the iterations (tests/identify/friction/test_startstate.py compares both on a small problem).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from servopneu.plant import LuGre
from servopneu.plant.simulator import mechanics_windows

from .dynamic import Window, start_bristles

#: finite-difference steps: log sigma0, log sigma1 [-]; start states [prior standard deviations]
THETA_STEP = 1e-3
START_STEP = 0.05
#: largest change of log sigma0 or log sigma1 in one iteration [-] (a factor 1.35), and of log Fs (5 %)
MAX_LOG_STEP = 0.3
MAX_LOG_FS_STEP = 0.05
#: largest change of log vs in one iteration [-] (15 %), and the bounds of vs [m/s] (the joint fit's)
MAX_LOG_VS_STEP = 0.15
VS_BOUNDS = (1e-5, 10.0)
#: bounds of sigma0 [N/m] and sigma1 [N s/m] (those of the joint fit, windowfit.joint_parameters); Fs >= Fc
SIGMA0_BOUNDS = (1.0, 1e9)
SIGMA1_BOUNDS = (1e-3, 1e7)
#: scaled error [-] of a window whose simulation runs away (non-finite)
RUNAWAY = 1e3
#: start-state grid [prior standard deviations] searched for every window before a fit: a slip's cost is
#: multimodal in its start (the slip a cycle early or late), and Levenberg-Marquardt from the measured
#: start stayed in a minimum 20x the best one on some windows, which made the profile in sigma1 rugged
START_GRID = (-3.0, -1.5, 0.0, 1.5, 3.0)


@dataclass(frozen=True)
class WindowBatch:
    """The windows of a fit as concatenated arrays for :func:`~servopneu.plant.simulator.mechanics_windows`.

    force [N], y [m] : all windows' samples, concatenated; offsets : window w is offsets[w]:offsets[w+1];
    y0 [m], v0 [m/s], friction0 [N] : measured start states; v0_std [m/s], friction0_std [N] : their
    prior standard deviations; y_std [m] : each window's position noise (the residual's scale); dt [s].
    """

    force: np.ndarray
    y: np.ndarray
    offsets: np.ndarray
    y0: np.ndarray
    v0: np.ndarray
    friction0: np.ndarray
    v0_std: np.ndarray
    friction0_std: np.ndarray
    y_std: np.ndarray
    dt: float

    @classmethod
    def of(cls, windows: Sequence[Window]) -> WindowBatch:
        sizes = np.array([w.y.size for w in windows], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

        def col(name: str) -> np.ndarray:
            return np.array([getattr(w, name) for w in windows], dtype=float)
        return cls(np.ascontiguousarray(np.concatenate([w.force for w in windows])),
                   np.ascontiguousarray(np.concatenate([w.y for w in windows])), offsets, col("y0"),
                   col("measured_v0"), col("measured_friction0"), col("v0_std"), col("friction0_std"),
                   col("y_std"), float(windows[0].dt))

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)


def batch_errors(batch: WindowBatch, lugre: LuGre, mass: float, nsub: int, starts: np.ndarray) -> np.ndarray:
    """(y_sim - y) / y_std [-] of every sample, each window's mean removed (the start position is a
    nuisance the free mass cannot see), for start states ``starts`` (W, 2) in prior standard deviations
    from the measured v0 and friction0. A window that runs away counts as RUNAWAY everywhere."""
    v0 = batch.v0 + starts[:, 0] * batch.v0_std
    f0 = batch.friction0 + starts[:, 1] * batch.friction0_std
    z0 = start_bristles(f0, v0, lugre)
    y = mechanics_windows(lugre, mass, batch.force, batch.offsets, batch.dt, nsub, batch.y0, v0, z0)
    sizes = batch.sizes
    e = (y - batch.y) / np.repeat(batch.y_std, sizes)
    sums = np.add.reduceat(e, batch.offsets[:-1])
    bad = np.repeat(~np.isfinite(sums), sizes)
    e = e - np.repeat(np.where(np.isfinite(sums), sums, 0.0) / sizes, sizes)
    return np.where(bad | ~np.isfinite(e), RUNAWAY, e)


@dataclass(frozen=True)
class StartStateFit:
    """The result of :func:`fit_with_starts`: the estimate (the map as given), the start states (W, 2)
    in prior standard deviations, the cost (sum of squared scaled errors and prior terms [-]), its
    per-window part, iterations and simulations of all windows it took."""

    lugre: LuGre
    starts: np.ndarray
    cost: float
    window_cost: np.ndarray
    iterations: int
    evaluations: int


def _window_sums(x: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return np.add.reduceat(x, offsets[:-1], axis=0)


class _Problem:
    """The scaled errors of one batch as a function of theta = (log sigma0, log sigma1, log Fs, log vs) and
    the start states, with forward-difference Jacobians; the perturbed simulations run on two threads
    (the compiled kernel releases the GIL)."""

    def __init__(self, batch: WindowBatch, start: LuGre, mass: float, nsub: int, vary_vs: bool = False) -> None:
        self.batch, self.start, self.mass, self.nsub, self.vary_vs = batch, start, mass, nsub, vary_vs
        self.evaluations = 0

    def lugre(self, theta: np.ndarray) -> LuGre:
        return dataclasses.replace(self.start, sigma0=math.exp(theta[0]), sigma1=math.exp(theta[1]),
                                   Fs=max(math.exp(theta[2]), self.start.Fc),
                                   vs=math.exp(theta[3]) if self.vary_vs else self.start.vs, stderr={}, fit={})

    def errors(self, theta: np.ndarray, s: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        return batch_errors(self.batch, self.lugre(theta), self.mass, self.nsub, s)

    def jacobians(self, theta: np.ndarray, s: np.ndarray, e: np.ndarray, with_theta: bool,
                  columns: Sequence[int] = (0, 1, 2)) -> tuple[np.ndarray, np.ndarray | None]:
        """(B, A): d e / d start states (N, 2) and, with ``with_theta``, d e / d theta[columns] (N, k)."""
        jobs = []
        for k in range(2):
            ds = s.copy()
            ds[:, k] += START_STEP
            jobs.append((theta, ds, START_STEP))
        if with_theta:
            for j in columns:
                dx = theta.copy()
                dx[j] += THETA_STEP
                jobs.append((dx, s, THETA_STEP))
        with ThreadPoolExecutor(max_workers=2) as threads:
            cols = list(threads.map(lambda job: (self.errors(job[0], job[1]) - e) / job[2], jobs))
        B = np.stack(cols[:2], axis=1)
        return B, (np.stack(cols[2:], axis=1) if with_theta else None)


def batch_window_cost(batch: WindowBatch, lugre: LuGre, mass: float, nsub: int, starts: np.ndarray) -> np.ndarray:
    """Each window's cost [-]: its squared scaled errors and prior terms at ``lugre`` and ``starts`` (W, 2)."""
    e = batch_errors(batch, lugre, mass, nsub, starts)
    return _window_sums(e * e, batch.offsets) + np.sum(starts * starts, axis=1)


def search_starts(batch: WindowBatch, lugre: LuGre, mass: float, nsub: int, starts: np.ndarray) -> np.ndarray:
    """Every window's best start state (W, 2) at ``lugre`` among ``starts`` and the START_GRID points
    (each window chooses its own; prior terms included)."""
    def window_cost(s: np.ndarray) -> np.ndarray:
        return batch_window_cost(batch, lugre, mass, nsub, s)
    best, best_cost = starts.copy(), window_cost(starts)
    for a in START_GRID:
        for b in START_GRID:
            trial = np.broadcast_to(np.array([a, b]), starts.shape)
            cost = window_cost(trial)
            better = cost < best_cost
            best[better], best_cost[better] = trial[better], cost[better]
    return best


def fit_with_starts(batch: WindowBatch, start: LuGre, mass: float, nsub: int, *,
                    starts: np.ndarray | None = None, free_rounds: int = 8, max_iterations: int = 40,
                    rtol: float = 1e-4, on_iteration: Callable[[LuGre, float], None] | None = None,
                    fit_parameters: bool = True, vary: Sequence[bool] = (True, True, True, False),
                    search: bool = False) -> StartStateFit:
    """sigma0, sigma1, Fs, and vs if ``vary[3]`` (Fc, sigma2 and else vs of ``start`` held) and every window's start state by
    Levenberg-Marquardt (module docstring); the first ``free_rounds`` iterations move the start states
    alone (from the measured ones a joint step is poorly scaled: sigma1 ran to zero before the starts
    settled). ``fit_parameters=False`` moves the start states alone (the windows' best starts at ``start``).

    Stops when an iteration lowers the cost by less than ``rtol`` (relative) and moves log sigma0,
    log sigma1, log Fs (and log vs) by less than 1e-3, after ``max_iterations`` or when no step lowers the cost.
    """
    nwin = batch.offsets.size - 1
    x = np.array([math.log(start.sigma0), math.log(max(start.sigma1, SIGMA1_BOUNDS[0])), math.log(start.Fs),
                  math.log(start.vs)])
    vary = tuple(vary) + (False,) * (4 - len(vary))
    problem = _Problem(batch, start, mass, nsub, vary_vs=bool(vary[3]))
    columns = [j for j in range(4) if vary[j]]
    lower = np.log([SIGMA0_BOUNDS[0], SIGMA1_BOUNDS[0], max(start.Fc, 1e-300), VS_BOUNDS[0]])
    upper = np.array([math.log(SIGMA0_BOUNDS[1]), math.log(SIGMA1_BOUNDS[1]), np.inf, math.log(VS_BOUNDS[1])])
    max_step = np.array([MAX_LOG_STEP, MAX_LOG_STEP, MAX_LOG_FS_STEP, MAX_LOG_VS_STEP])[columns]
    s = np.zeros((nwin, 2)) if starts is None else np.array(starts, dtype=float)
    if search:
        s = search_starts(batch, start, mass, nsub, s)

    def total(e: np.ndarray, s: np.ndarray) -> float:
        return float(e @ e) + float(np.sum(s * s))

    e = problem.errors(x, s)
    cost = total(e, s)
    lam, it, rel = 1e-2, 0, 1.0
    eye = np.eye(2)
    offsets = batch.offsets
    fit_parameters = fit_parameters and bool(columns)
    joint = fit_parameters and free_rounds <= 0
    for it in range(1, max_iterations + 1):
        B, A = problem.jacobians(x, s, e, joint, columns)
        BB = _window_sums(B[:, :, None] * B[:, None, :], offsets) + eye
        gb = _window_sums(B * e[:, None], offsets) + s
        if A is not None:
            U = A.T @ A
            ga = A.T @ e
            W = _window_sums(A[:, :, None] * B[:, None, :], offsets)     # (W, k theta, 2 start)
        improved = False
        dx = np.zeros(x.size)
        step = np.zeros(len(columns))
        while lam < 1e8:
            Vi = np.linalg.inv(BB + lam * BB * eye)
            if A is not None:
                WVi = W @ Vi
                schur = U + lam * np.diag(np.diag(U)) - np.einsum("wij,wkj->ik", WVi, W)
                rhs = -ga + np.einsum("wij,wj->i", WVi, gb)
                step = np.clip(np.linalg.solve(schur, rhs), -max_step, max_step)
                # projected onto the bounds (a step that would leave them stops at them)
                step = np.clip(x[columns] + step, lower[columns], upper[columns]) - x[columns]
                dx = np.zeros(x.size)
                dx[columns] = step
                ds = -np.einsum("wij,wj->wi", Vi, gb + np.einsum("wji,j->wi", W, step))
            else:
                ds = -np.einsum("wij,wj->wi", Vi, gb)
            e_new = problem.errors(x + dx, s + ds)
            cost_new = total(e_new, s + ds)
            if cost_new < cost:
                rel = (cost - cost_new) / cost
                x, s, e, cost = x + dx, s + ds, e_new, cost_new
                lam = max(lam / 3.0, 1e-7)
                improved = True
                break
            lam *= 4.0
        if on_iteration is not None:
            on_iteration(problem.lugre(x), cost)
        if not joint:
            settled = not improved or rel < 1e-3
            if not fit_parameters:
                if settled:
                    break
                continue
            # the start states settled (or stalled): move sigma0, sigma1, Fs with them from now on
            joint = it >= free_rounds or settled
            lam = max(lam, 1e-2)
            continue
        if not improved or (rel < rtol and float(np.max(np.abs(dx))) < 1e-3):
            break
    window_cost = _window_sums(e * e, offsets) + np.sum(s * s, axis=1)
    return StartStateFit(problem.lugre(x), s, cost, window_cost, it, problem.evaluations)


def profiled_stderr(batch: WindowBatch, lugre: LuGre, mass: float, nsub: int, starts: np.ndarray,
                    clusters: Sequence[str], vary_vs: bool = False,
                    vary: Sequence[bool] = (True, True, True)) -> dict[str, float]:
    """Cluster-robust standard errors of sigma0 [N/m], sigma1 [N s/m], Fs [N] (and vs [m/s] with
    ``vary_vs``, where the fit moved it; ``vary`` masks sigma0, sigma1, Fs as in :func:`fit_with_starts`,
    the others held) with the start states
    profiled out: the sandwich H^-1 (G/(G-1) sum_c g_c g_c^T) H^-1 of the Schur-complement Hessian H
    and the per-cluster scores g_c (each window's theta-gradient minus what its start state absorbs);
    clusters (one label per window, e.g. its log) are assumed independent of each other."""
    problem = _Problem(batch, lugre, mass, nsub, vary_vs=vary_vs)
    x = np.array([math.log(lugre.sigma0), math.log(max(lugre.sigma1, 1e-6)), math.log(lugre.Fs), math.log(lugre.vs)])
    e = problem.errors(x, starts)
    columns = [j for j, on in enumerate(tuple(vary)[:3] + (bool(vary_vs),)) if on]
    B, A = problem.jacobians(x, starts, e, True, columns)
    offsets = batch.offsets
    Vi = np.linalg.inv(_window_sums(B[:, :, None] * B[:, None, :], offsets) + np.eye(2))
    W = _window_sums(A[:, :, None] * B[:, None, :], offsets)
    WVi = W @ Vi
    H = A.T @ A - np.einsum("wij,wkj->ik", WVi, W)
    score = _window_sums(A * e[:, None], offsets) - np.einsum("wij,wj->wi", WVi,
                                                              _window_sums(B * e[:, None], offsets) + starts)
    labels = list(dict.fromkeys(clusters))
    Hi = np.linalg.pinv(H)

    def sandwich(per: np.ndarray) -> np.ndarray:
        g = per.shape[0]
        return np.sqrt(np.maximum(np.diag(Hi @ (g / max(g - 1, 1) * per.T @ per) @ Hi), 0.0))
    if len(labels) < 2 and score.shape[0] < 2:
        return {}
    sd = sandwich(np.array([score[[c == lab for c in clusters]].sum(axis=0) for lab in labels]))
    if len(labels) <= score.shape[1]:
        # G clusters give a meat of rank <= G - 1 (uncertainty.cluster_covariance): the windows' own
        # sandwich where it is larger
        sd = np.maximum(sd, sandwich(score))
    # theta is in logs: d value = value d log value
    names = ("sigma0", "sigma1", "Fs", "vs")
    return {names[j]: float(getattr(lugre, names[j]) * sd[k]) for k, j in enumerate(columns)}


def with_starts(windows: Sequence[Window], starts: np.ndarray) -> list[Window]:
    """The windows started from the estimated states (start states (W, 2) in prior standard
    deviations from the measured ones, which each window keeps)."""
    out = []
    for w, (a, b) in zip(windows, starts):
        out.append(dataclasses.replace(w, v0=w.measured_v0 + a * w.v0_std,
                                       friction0=w.measured_friction0 + b * w.friction0_std))
    return out
