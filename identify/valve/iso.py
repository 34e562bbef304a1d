"""ISO 6358 fit of one valve path: q = a(u_g) C rho0 p_up sqrt(T0/T) psi(p_down/p_up; b, m)
(docs/explanation/models.md#valve-mass-flow; plant/valve_flow.py's iso6358_flow, ISO 6358-1:2013 laminar end).

For a fixed critical ratio b (and index m) the model is linear in the products a_g C, one
closed-form scale per amplitude; b minimises the weighted residual (bounded scalar search),
m stays at its classical 0.5 unless asked to vary. C is the scale at the largest amplitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from servopneu.plant.rig import RHO0, T0
from servopneu.plant.valve_flow import LAMINAR_RATIO

from .paths import PathData

B_BOUNDS = (0.01, 0.95)
M_BOUNDS = (0.2, 1.5)


def psi(r: np.ndarray, b: float, m: float) -> np.ndarray:
    """ISO 6358 normalised flow psi(r) [-], vectorised (plant/valve_flow.py's iso6358_psi; docs/explanation/models.md#valve-mass-flow).

    Parameters
    ----------
    r : pressure ratio p_down / p_up [-]; b : critical ratio [-]; m : subsonic index [-]

    Returns
    -------
    ndarray : 1 for r <= b, [1 - ((r - b)/(1 - b))^2]^m up to 0.999, linear to 0 at r = 1
    """
    r = np.asarray(r, dtype=float)
    s = np.clip((np.minimum(r, LAMINAR_RATIO) - b) / (1.0 - b), 0.0, 1.0)
    out = (1.0 - s * s) ** m
    psi_l = (1.0 - ((LAMINAR_RATIO - b) / (1.0 - b)) ** 2) ** m
    lam = r > LAMINAR_RATIO
    out = np.where(lam, psi_l * np.clip(1.0 - r, 0.0, None) / (1.0 - LAMINAR_RATIO), out)
    return out


def unit_flow(data: PathData, b: float, m: float) -> np.ndarray:
    """Signed path flow per unit sonic conductance at the data's pressures (positive along the path,
    reversed when the chamber is beyond its end pressure), q / C = rho0 p_up sqrt(T0/T) psi.

    Parameters
    ----------
    data : the path's points (pressures, supply, atmosphere, temperature); b, m : ISO 6358 b and m [-]

    Returns
    -------
    ndarray : [kg/s per m^3/(s Pa)]
    """
    if data.charging:
        up, down = np.full(data.p.size, data.ps), data.p
    else:
        up, down = data.p, np.full(data.p.size, data.pa)
    forward = up >= down
    hi, lo = np.where(forward, up, down), np.where(forward, down, up)
    q = RHO0 * hi * math.sqrt(T0 / data.T) * psi(lo / hi, b, m)
    return np.where(forward, q, -q)


@dataclass(frozen=True)
class ISOPathFit:
    """ISO 6358 fit of one path: C [m^3/(s Pa)] at full opening, b, m, openings a_g [-],
    weighted rss, n points, k free parameters."""

    C: float
    b: float
    m: float
    openings: np.ndarray
    rss: float
    n: int
    k: int

    def branch(self, data: PathData) -> np.ndarray:
        return self.C * unit_flow(data, self.b, self.m)


def _scales(data: PathData, g: np.ndarray) -> tuple[np.ndarray, float]:
    w, y = data.weights, data.signed_q
    G = data.amplitudes.size
    num = np.bincount(data.group, w**2 * y * g, G)
    den = np.bincount(data.group, (w * g) ** 2, G)
    s = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    rss = float(np.sum((w * (y - s[data.group] * g)) ** 2))
    return s, rss


def fit_path(data: PathData, *, m: float = 0.5, fit_m: bool = False) -> ISOPathFit:
    """The least-squares ISO 6358 fit of one path.

    Parameters
    ----------
    data : the path's points; m : subsonic index [-] (held unless ``fit_m``); fit_m : fit m too

    Returns
    -------
    ISOPathFit
    """
    def cost(b: float, mm: float) -> float:
        return _scales(data, unit_flow(data, b, mm))[1]

    # coarse grid first: the cost in b can have a shallow second minimum
    grid = np.linspace(*B_BOUNDS, 24)
    b0 = float(grid[int(np.argmin([cost(b, m) for b in grid]))])
    step = grid[1] - grid[0]
    res = minimize_scalar(lambda b: cost(b, m), bounds=(max(B_BOUNDS[0], b0 - step), min(B_BOUNDS[1], b0 + step)),
                          method="bounded", options={"xatol": 1e-5})
    b, mm = float(res.x), m
    if fit_m:
        res2 = minimize(lambda v: cost(v[0], v[1]), [b, m], method="L-BFGS-B", bounds=[B_BOUNDS, M_BOUNDS])
        b, mm = (float(v) for v in res2.x)
    s, rss = _scales(data, unit_flow(data, b, mm))
    C = float(s[-1])
    openings = s / C if C > 0 else s
    k = 2 + (1 if fit_m else 0) + data.amplitudes.size - 1
    return ISOPathFit(C, b, mm, openings, rss, int(data.p.size), k)
