"""The covariance of least-squares estimates from a Jacobian that is resolved by construction.

At the solution x of ``min sum r(x)^2`` the covariance is ``s^2 (J^T J)^-1`` with ``J = dr/dx`` and
``s^2 = r.r / (n - p)`` (or 1 where the residual is weighted by known standard deviations), the
convention of NIST StRD's certified standard deviations.

Why the Jacobian is computed here and not taken from the solver: a finite-difference step relative to
``|x|`` vanishes where a parameter is fitted to ~0 (a force offset of 3e-8 N on a residual built from
forces of 40 N: a step of 5e-16 N is below one ulp of the residual). Such a column comes out exactly
zero or quantised (13.96 instead of 1) depending on the last bits of the arithmetic, and the
covariance is then singular or silently wrong. Here each column is

- central differences with the steps ``h_j`` and ``2 h_j``, ``h_j = rel_step * max(|x_j|, floor_j)``:
  relative to the parameter, but never below ``rel_step`` times its typical magnitude ``floor_j`` (an
  absolute floor, e.g. 1 N for a force offset), combined by Richardson extrapolation (the five-point
  stencil); one-sided of second order (steps h, 2h, 4h) where a bound is within ``2 h_j``;
- checked against rounding and truncation: the differences with ``h`` and ``2h`` must agree to
  :data:`RESOLVED_RTOL` of the column (a column quantised by rounding changes with the step, a
  resolved one does not); else the steps of :data:`STEP_FACTORS` are tried in turn, and a column
  that none resolves is reported (no standard errors rather than wrong ones);
- exact where the residual is linear in the parameter (a force offset: its column is the design
  column), given by the caller and checked once against a difference.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: relative central-difference step: eps^(1/3), the step that balances rounding (eps/h) against
#: truncation (h^2) for a smooth residual
CENTRAL_STEP = 6.06e-6
#: a column is resolved when its differences with the steps h and 2h agree to this fraction of its norm:
#: the extrapolated column's own error is then about as large (rounding) or far smaller (truncation)
RESOLVED_RTOL = 1e-4
#: the steps tried, as multiples of the first, until one resolves the column: larger ones against
#: rounding, smaller ones against curvature
STEP_FACTORS = (1.0, 10.0, 0.1, 100.0, 0.01, 1e3, 1e-3, 1e4)


@dataclass(frozen=True, eq=False)
class Jacobian:
    """A Jacobian ``d residual / d x`` at ``x`` and how each column was obtained.

    Attributes
    ----------
    matrix : (n, p) [residual unit / parameter unit]
    residual : (n,) the residual at ``x``
    steps : (p,) the step of each column [parameter unit]; 0 for an exact (linear) column
    discrepancy : (p,) disagreement of the differences with h and 2h relative to the column's norm (0 exact)
    unresolved : indices of the columns that no step resolved (zero, quantised or too curved)
    evaluations : residual evaluations spent
    """

    matrix: np.ndarray
    residual: np.ndarray
    steps: np.ndarray
    discrepancy: np.ndarray
    unresolved: tuple[int, ...] = ()
    evaluations: int = 0


def _column(residual: Callable[[np.ndarray], np.ndarray], x: np.ndarray, j: int, h: float, lo: float, hi: float,
            r0: np.ndarray) -> tuple[np.ndarray, float, float, int]:
    """(column, step, discrepancy, evaluations) of parameter j with step ``h`` (module docstring)."""
    def at(value: float) -> np.ndarray:
        trial = x.copy()
        trial[j] = value
        return np.asarray(residual(trial), dtype=float)

    xj = x[j]
    if xj - 2 * h >= lo and xj + 2 * h <= hi:
        r1, r_1, r2, r_2 = at(xj + h), at(xj - h), at(xj + 2 * h), at(xj - 2 * h)
        d1, d2 = (r1 - r_1) / (2 * h), (r2 - r_2) / (4 * h)
        evaluations = 4
    else:
        side = 1.0 if xj + 4 * h <= hi else -1.0
        if not lo <= xj + side * 4 * h <= hi:
            return np.zeros_like(r0), h, math.inf, 0     # bounds narrower than the steps
        r1, r2, r4 = at(xj + side * h), at(xj + side * 2 * h), at(xj + side * 4 * h)
        d1 = (4 * r1 - r2 - 3 * r0) / (2 * side * h)     # one-sided, second order
        d2 = (4 * r2 - r4 - 3 * r0) / (4 * side * h)
        evaluations = 3
    column = (4 * d1 - d2) / 3                           # Richardson: the h^2 terms cancel
    size = float(np.linalg.norm(column))
    discrepancy = float(np.linalg.norm(d1 - d2)) / size if size > 0 else math.inf
    return column, h, discrepancy, evaluations


def resolved_jacobian(residual: Callable[[np.ndarray], np.ndarray], x: Sequence[float] | np.ndarray,
                      floor: Sequence[float] | np.ndarray, *, rel_step: float = CENTRAL_STEP,
                      lower: Sequence[float] | np.ndarray | None = None,
                      upper: Sequence[float] | np.ndarray | None = None,
                      exact: Mapping[int, np.ndarray] | None = None,
                      r0: np.ndarray | None = None, rtol: float = RESOLVED_RTOL) -> Jacobian:
    """The Jacobian of ``residual`` at ``x`` by resolved finite differences (module docstring).

    Parameters
    ----------
    residual : ``residual(x) -> (n,)`` array for a parameter vector x
    x : (p,) the point [parameter units]
    floor : (p,) each parameter's typical magnitude [its unit], > 0: the step is never below
        ``rel_step * floor``
    rel_step : the step relative to ``max(|x|, floor)`` (:data:`CENTRAL_STEP`; a residual that is a
        simulation with its own discretisation may need 1e-4)
    lower, upper : (p,) bounds the residual may not be evaluated beyond (None: unbounded)
    exact : ``{j: (n,) column}`` of parameters the residual is linear in; checked against a difference
    r0 : the residual at x, if known
    rtol : the agreement that makes a column resolved (:data:`RESOLVED_RTOL`)

    Returns
    -------
    Jacobian

    Raises
    ------
    ValueError : a floor that is not positive and finite, shapes that do not match, or an exact column
        that the residual does not follow (a programming error of the caller)
    """
    x = np.asarray(x, dtype=float)
    floor = np.broadcast_to(np.asarray(floor, dtype=float), x.shape)
    if not np.all(np.isfinite(floor) & (floor > 0)):
        raise ValueError(f"floor: expected positive finite magnitudes, found {floor.tolist()}")
    lo = np.full(x.shape, -math.inf) if lower is None else np.asarray(lower, dtype=float)
    hi = np.full(x.shape, math.inf) if upper is None else np.asarray(upper, dtype=float)
    evaluations = 1 if r0 is None else 0
    r0 = np.asarray(residual(x) if r0 is None else r0, dtype=float)
    scale = np.maximum(np.abs(x), floor)
    J = np.empty((r0.size, x.size))
    steps, discrepancy = np.zeros(x.size), np.zeros(x.size)
    unresolved = []
    for j in range(x.size):
        if exact is not None and j in exact:
            column = np.asarray(exact[j], dtype=float)
            if column.shape != r0.shape:
                raise ValueError(f"exact column {j}: expected shape {r0.shape}, found {column.shape}")
            h = rel_step * scale[j] if x[j] + rel_step * scale[j] <= hi[j] else -rel_step * scale[j]
            trial = x.copy()
            trial[j] += h
            diff = (np.asarray(residual(trial), dtype=float) - r0) / h
            evaluations += 1
            size = max(float(np.linalg.norm(column)), float(np.linalg.norm(diff)))
            if size > 0 and float(np.linalg.norm(diff - column)) > RESOLVED_RTOL * size:
                raise ValueError(f"exact column {j}: the residual is not linear in parameter {j} with that column "
                                 f"(difference {np.linalg.norm(diff - column):.3g} of {size:.3g})")
            J[:, j] = column
            continue
        best = None
        for factor in STEP_FACTORS:
            found = _column(residual, x, j, factor * rel_step * scale[j], lo[j], hi[j], r0)
            evaluations += found[3]
            if best is None or found[2] < best[2]:
                best = found
            if best[2] <= rtol:
                break
        J[:, j], steps[j], discrepancy[j] = best[0], best[1], best[2]
        if not best[2] <= rtol:
            unresolved.append(j)
    return Jacobian(J, r0, steps, discrepancy, tuple(unresolved), evaluations)


def least_squares_covariance(J: np.ndarray, r: np.ndarray, scale: Sequence[float] | np.ndarray, *,
                             scale_covar: bool = True) -> np.ndarray | None:
    """``s^2 (J^T J)^-1`` by the singular values of the column-scaled Jacobian.

    Parameters
    ----------
    J : (n, p) the Jacobian at the solution; r : (n,) the residual there
    scale : (p,) each parameter's magnitude (columns are scaled by it, so that sigma0 ~ 1e5 N/m beside
        vs ~ 1e-2 m/s does not look singular)
    scale_covar : multiply by ``s^2 = r.r / (n - p)`` (True) or not (residual weighted by known
        standard deviations)

    Returns
    -------
    (p, p) array, symmetric; None when J is rank-deficient (a singular value below
    ``max(n, p) eps`` of the largest) or there are no degrees of freedom to estimate s^2
    """
    J = np.asarray(J, dtype=float)
    n, p = J.shape
    s_col = np.where(np.abs(scale) > 0, np.abs(np.asarray(scale, dtype=float)), 1.0)
    if scale_covar and n <= p:
        return None
    if not np.all(np.isfinite(J)):
        return None
    _, sv, vt = np.linalg.svd(J * s_col, full_matrices=False)
    if sv.size < p or not sv[0] > 0 or sv[-1] <= sv[0] * max(n, p) * np.finfo(float).eps:
        return None
    cov = (vt.T / sv ** 2) @ vt * np.outer(s_col, s_col)
    if scale_covar:
        cov = cov * float(r @ r) / (n - p)
    return 0.5 * (cov + cov.T)
