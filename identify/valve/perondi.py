"""Perondi-Guenther fit of one valve path: q = a(u_g) B(x), B = (1 - x) P(x) charging, x P(x)
discharging (docs/explanation/models.md#valve-mass-flow; plant/valve.py's PerondiGuenther).

The data of one path is rank-1 in (pressure, amplitude): alternating weighted least squares
(fix the openings a_g, solve the linear problem for P; fix P, each a_g in closed form), with P
in a Bernstein basis. The unconstrained solution is kept when its branch is non-negative on
[0, 1]; otherwise the Bernstein coefficients are held non-negative (scipy.optimize.nnls), a
sufficient condition for B >= 0 that loses little at the degrees used. The degree is the
one of least BIC.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from servopneu.plant.valve_record import bernstein_to_power

from .paths import PathData

_GRID = np.linspace(0.0, 1.0, 201)  # the plant's non-negativity grid (valve.py)
_GRID.setflags(write=False)


def bernstein(x: np.ndarray, degree: int) -> np.ndarray:
    """Bernstein basis b_{j,d}(x) = C(d, j) x^j (1 - x)^(d - j).

    Parameters
    ----------
    x : normalised pressure [-] (clipped to [0, 1]); degree : d

    Returns
    -------
    ndarray : shape (len(x), d + 1)
    """
    xc = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    j = np.arange(degree + 1)
    binom = np.array([math.comb(degree, k) for k in j], dtype=float)
    return binom * xc[:, None] ** j * (1.0 - xc[:, None]) ** (degree - j)


def branch_design(x: np.ndarray, degree: int, is_charging: bool) -> np.ndarray:
    """Design matrix of the branch B(x): (1 - x) b_j(x) charging, x b_j(x) discharging. The factor uses
    x unclipped, as the plant continues the branch linearly outside [0, 1].

    Parameters
    ----------
    x : normalised pressure [-]; degree : of P; is_charging : supply -> chamber path

    Returns
    -------
    ndarray : shape (len(x), degree + 1)
    """
    factor = (1.0 - x) if is_charging else x
    return factor[:, None] * bernstein(x, degree)


@dataclass(frozen=True)
class PGPathFit:
    """Perondi-Guenther fit of one path.

    degree : of P; bernstein : its coefficients [kg/s]; power : the same in the power basis
    (plant layout); openings : a_g per amplitude [-] (1 at the largest); rss : weighted residual
    sum of squares [-]; n : points; k : free parameters; constrained : whether NNLS was needed;
    bic_by_degree : the criterion of each degree tried.
    """

    degree: int
    bernstein: np.ndarray
    power: np.ndarray
    openings: np.ndarray
    rss: float
    n: int
    k: int
    constrained: bool
    bic_by_degree: dict[int, float]

    def branch(self, x: np.ndarray, is_charging: bool) -> np.ndarray:
        """B(x) at full opening [kg/s]."""
        return branch_design(np.asarray(x, dtype=float), self.degree, is_charging) @ self.bernstein


def information(rss: float, n: int, k: int) -> tuple[float, float]:
    """AIC and BIC of a Gaussian least-squares fit.

    Parameters
    ----------
    rss : (weighted) residual sum of squares; n : points; k : free parameters

    Returns
    -------
    (AIC, BIC) : n ln(RSS/n) + 2k, n ln(RSS/n) + k ln n
    """
    base = n * math.log(max(rss, 1e-300) / n)
    return base + 2 * k, base + k * math.log(n)


def _solve_branch(gram: np.ndarray, rhs: np.ndarray, grid_design: np.ndarray) -> tuple[np.ndarray, bool]:
    """min ||A c - y||^2 from its normal equations (gram = A'A, rhs = A'y): the unconstrained solution
    if its branch is non-negative on the grid, else the one with non-negative Bernstein coefficients
    (NNLS on the Cholesky factor: ||A c - y||^2 = ||L' c - L^-1 A'y||^2 + const, L L' = A'A)."""
    ridge = 1e-13 * np.trace(gram) * np.eye(gram.shape[0])  # keeps a rank-deficient Gram factorable
    L = np.linalg.cholesky(gram + ridge)
    z = np.linalg.solve(L, rhs)
    coef = np.linalg.solve(L.T, z)
    if np.all(grid_design[1:-1] @ coef >= 0):
        return coef, False
    coef, _ = nnls(L.T, z, maxiter=50 * gram.shape[0])
    return coef, True


def fit_degree(data: PathData, degree: int, *, iterations: int = 500, rtol: float = 1e-10) -> PGPathFit:
    """Alternating weighted least squares for one degree of P, on per-amplitude Gram matrices (each
    sweep costs O(G d^2) whatever the number of points); a(u_max) = 1 after each sweep.

    Parameters
    ----------
    data : the path's points; degree : of P; iterations : at most; rtol : relative change of the
    residual that ends the iterations

    Returns
    -------
    PGPathFit
    """
    x, w, y = data.x, data.weights, data.signed_q
    G = data.amplitudes.size
    Phi = branch_design(x, degree, data.charging) * w[:, None]
    yw = y * w
    grid = branch_design(_GRID, degree, data.charging)
    M = np.array([Phi[data.group == g].T @ Phi[data.group == g] for g in range(G)])
    v = np.array([Phi[data.group == g].T @ yw[data.group == g] for g in range(G)])
    yy = np.array([yw[data.group == g] @ yw[data.group == g] for g in range(G)])
    a = np.ones(G)
    rss_prev = math.inf
    constrained = False
    for _ in range(iterations):
        coef, constrained = _solve_branch(np.einsum("g,gij->ij", a**2, M), a @ v, grid)
        cMc = np.einsum("i,gij,j->g", coef, M, coef)
        cv = v @ coef
        a = np.where(cMc > 0, cv / np.where(cMc > 0, cMc, 1.0), 0.0)
        scale = a[-1] if a[-1] > 0 else 1.0
        a, coef = a / scale, coef * scale  # a(u_max) = 1: the branch is the full-opening flow
        rss = float(np.sum(yy - 2 * a * (v @ coef) + a**2 * np.einsum("i,gij,j->g", coef, M, coef)))
        if abs(rss_prev - rss) <= rtol * max(abs(rss), 1e-300):
            break
        rss_prev = rss
    rss = float(np.sum((yw - a[data.group] * (Phi @ coef)) ** 2))
    k = degree + 1 + G - 1
    return PGPathFit(degree, coef, bernstein_to_power(coef), a, rss, int(y.size), k, constrained, {})


def fit_path(data: PathData, degrees: Sequence[int] = tuple(range(1, 9))) -> PGPathFit:
    """The least-BIC Perondi-Guenther fit of one path over ``degrees`` of P.

    Parameters
    ----------
    data : the path's points; degrees : candidate degrees of P

    Returns
    -------
    PGPathFit : the chosen fit, with ``bic_by_degree`` of every candidate
    """
    fits = {d: fit_degree(data, d) for d in degrees}
    bic = {d: information(f.rss, f.n, f.k)[1] for d, f in fits.items()}
    best = min(bic, key=bic.get)
    f = fits[best]
    return PGPathFit(f.degree, f.bernstein, f.power, f.openings, f.rss, f.n, f.k, f.constrained, bic)
