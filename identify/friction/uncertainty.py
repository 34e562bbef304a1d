"""Standard errors that survive correlated residuals: the cluster-robust (sandwich) covariance.

A least-squares covariance ``s^2 (J^T J)^-1`` assumes independent residuals. Simulation errors are
correlated within a window (a wrong start state or a slow force error bends the whole window), and
the map's points carry slow sensor drift. The sandwich ``B^-1 (sum_c g_c g_c^T) B^-1`` with
``B = J^T J`` and ``g_c = J_c^T r_c`` summed over independent clusters c (a window, a map point) is
valid whatever the correlation inside a cluster (Liang & Zeger 1986; White 1980).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..covariance import Jacobian, resolved_jacobian

#: the agreement of the differences with h and 2h that resolves a column of the simulated windows'
#: residual (:func:`jacobian`)
SIMULATION_RTOL = 1e-2


def jacobian(residual: Callable[[np.ndarray], np.ndarray], x: np.ndarray, floor: np.ndarray, *,
             lower: np.ndarray | None = None, upper: np.ndarray | None = None, rel_step: float = 1e-4) -> Jacobian:
    """The Jacobian d residual / d x at x, resolved (:func:`servopneu.identify.covariance.resolved_jacobian`):
    central steps rel_step max(|x|, floor) within the bounds, each column checked against rounding (a
    parameter at or near 0, sigma1 or Fs - Fc on their bound, keeps a step of rel_step floor). rel_step
    1e-4: the residual is a simulation on a fixed grid, whose rounding exceeds that of a formula."""
    return resolved_jacobian(residual, x, floor, rel_step=rel_step, lower=lower, upper=upper, rtol=SIMULATION_RTOL)


def raised_to(cov: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """``cov`` with each standard deviation raised to ``floor`` where that is larger, the correlations
    kept (rows and columns scaled); a zero variance stays zero."""
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    factor = np.where((floor > sd) & (sd > 0), floor / np.where(sd > 0, sd, 1.0), 1.0)
    return cov * np.outer(factor, factor)


def cluster_covariance(J: np.ndarray, r: np.ndarray, clusters: Sequence[slice | np.ndarray],
                       scale: np.ndarray | None = None,
                       fine: Sequence[slice | np.ndarray] | None = None) -> np.ndarray:
    """Cluster-robust covariance of least-squares estimates (module docstring), with the small-sample
    factor G/(G - 1) for G clusters.

    J : (n, p) Jacobian of the residual at the solution; r : (n,) residual there; clusters : slices or index arrays of
    the residual that are independent of each other (together covering it); scale : typical magnitude
    of each parameter (the computation runs on J * scale, so that parameters of very different size,
    sigma0 ~ 1e5 N/m beside vs ~ 1e-2 m/s, do not make J^T J numerically singular); fine : smaller
    clusters inside those (e.g. the windows of each log), used when there are too few clusters.

    With G clusters the meat has rank at most G - 1 (the scores sum to zero at the optimum): for G <= p
    some combinations of the p parameters would get zero variance. Then the covariance is the fine
    clusters' (rank enough, blind to correlation between them) with each variance raised to the coarse
    one where that is larger.
    """
    if fine is not None and len(clusters) <= J.shape[1]:
        coarse = cluster_covariance(J, r, clusters, scale)
        return raised_to(cluster_covariance(J, r, fine, scale), np.sqrt(np.maximum(np.diag(coarse), 0.0)))
    s = np.ones(J.shape[1]) if scale is None else np.where(np.abs(scale) > 0, np.abs(scale), 1.0)
    J = J * s
    B = J.T @ J
    Binv = np.linalg.pinv(B)
    meat = np.zeros_like(B)
    for c in clusters:
        g = J[c].T @ r[c]
        meat += np.outer(g, g)
    G = len(clusters)
    cov = Binv @ meat @ Binv * (G / max(G - 1, 1)) * np.outer(s, s)
    return 0.5 * (cov + cov.T)
