"""The flow data of one valve path, and the opening (dead zone, knots) built from per-amplitude openings.

A path is a chamber and a sign of u (plant/valve_flow.py: u > 0 fills chamber 1 from supply
and empties chamber 2; u < 0 the reverse). Both model families give each path
q = a(u_g) * B(p) over the steps of amplitude u_g: the openings a_g are normalised to 1 at the
largest amplitude, the branch B carries the flow at full opening.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from servopneu.plant.valve import PATHS
from servopneu.plant.valve_record import build_opening  # noqa: F401  (the opening of per-path dead zones and openings)

#: path index of (chamber, sign of u), plant/valve_flow.py's chamber_path
PATH_OF: Mapping[tuple[int, int], int] = MappingProxyType({(1, 1): 0, (1, -1): 1, (2, -1): 2, (2, 1): 3})


def path_name(chamber: int, sign: int) -> str:
    """The plant's name of the path feeding ``chamber`` for a command of ``sign``.

    Parameters
    ----------
    chamber : 1 or 2; sign : +1 (u > 0) or -1 (u < 0)

    Returns
    -------
    str : one of ``servopneu.plant.valve.PATHS``
    """
    return PATHS[PATH_OF[(chamber, sign)]]


def charging(chamber: int, sign: int) -> bool:
    """Whether the path is a supply -> chamber one.

    Parameters
    ----------
    chamber : 1 or 2; sign : +1 (u > 0) or -1 (u < 0)

    Returns
    -------
    bool : True for supply -> chamber (chamber 1 at u > 0, chamber 2 at u < 0)
    """
    return (chamber == 1) == (sign > 0)


@dataclass(frozen=True)
class PathData:
    """Points of one path. p [Pa], q [kg/s] measured, sigma [kg/s] noise of q, group : amplitude
    index per point, amplitudes [V] (|u| of each group, ascending), ps, pa [Pa], T [K] supply temperature."""

    chamber: int
    sign: int
    p: np.ndarray
    q: np.ndarray
    sigma: np.ndarray
    group: np.ndarray
    amplitudes: np.ndarray
    ps: float
    pa: float
    T: float

    @property
    def name(self) -> str:
        return path_name(self.chamber, self.sign)

    @property
    def charging(self) -> bool:
        return charging(self.chamber, self.sign)

    @property
    def x(self) -> np.ndarray:
        """Normalised pressure (p - p_atm)/(ps - p_atm) [-] (the plant's convention)."""
        return (self.p - self.pa) / (self.ps - self.pa)

    @property
    def weights(self) -> np.ndarray:
        return 1.0 / self.sigma

    @property
    def signed_q(self) -> np.ndarray:
        """Flow along the path (positive from supply into the chamber, or from the chamber to exhaust) [kg/s]."""
        return self.q if self.charging else -self.q


def group_amplitudes(u_abs: Sequence[float], tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Cluster command amplitudes closer than ``tolerance``.

    Parameters
    ----------
    u_abs : |u| of each point [V]; tolerance : largest gap inside a cluster [V]

    Returns
    -------
    (amplitudes [V], label of each point) : the clusters' medians, ascending
    """
    u_abs = np.asarray(u_abs, dtype=float)
    order = np.argsort(u_abs)
    labels = np.empty(u_abs.size, dtype=int)
    centres: list[list[float]] = []
    for i in order:
        if centres and u_abs[i] - centres[-1][-1] <= tolerance:
            centres[-1].append(u_abs[i])
        else:
            centres.append([u_abs[i]])
        labels[i] = len(centres) - 1
    return np.array([float(np.median(c)) for c in centres]), labels


def dead_zone_from_openings(amplitudes: np.ndarray, openings: np.ndarray) -> float:
    """Dead zone: the line through the openings of the two smallest amplitudes, extrapolated to zero
    opening. Exact when the opening is linear from the dead zone to the second amplitude
    (:func:`opening_curvature` tells how far the third departs from that line).

    Parameters
    ----------
    amplitudes : ascending [V]; openings : at them [-]

    Returns
    -------
    float : dead zone [V], clipped to [0, smallest amplitude); 0 with fewer than two amplitudes
    """
    if amplitudes.size < 2 or openings[1] <= openings[0]:
        return 0.0
    u1, u2 = amplitudes[:2]
    a1, a2 = openings[:2]
    dz = u1 - a1 * (u2 - u1) / (a2 - a1)
    return float(min(max(dz, 0.0), u1 * (1 - 1e-6)))


def opening_curvature(amplitudes: np.ndarray, openings: np.ndarray) -> float | None:
    """How far the third smallest amplitude's opening lies off the line through the two smallest.

    0 for an opening linear from the dead zone on (the extrapolated dead zone is then exact); large
    when the opening bends, and then the dead zone is exact only if the bend lies beyond the second
    amplitude.

    Parameters
    ----------
    amplitudes : ascending [V]; openings : at them [-]

    Returns
    -------
    float or None : (a3 - line) / a3 [%]; None with fewer than three amplitudes
    """
    if amplitudes.size < 3 or openings[1] <= openings[0] or openings[2] <= 0:
        return None
    (u1, u2, u3), (a1, a2, a3) = amplitudes[:3], openings[:3]
    predicted = a2 + (a2 - a1) / (u2 - u1) * (u3 - u2)
    return float(100.0 * (a3 - predicted) / a3)


def dead_zone_stderr(amplitudes: np.ndarray, openings: np.ndarray, names: Sequence[str],
                     covariance: np.ndarray | None) -> float | None:
    """Standard error of :func:`dead_zone_from_openings`, propagated to first order from the
    covariance of the openings (the largest amplitude's is fixed at 1, not a parameter).

    Parameters
    ----------
    amplitudes : ascending [V]; openings : at them [-]; names : the covariance's parameter names
    (the openings are ``a_0``, ``a_1``, ...); covariance : their covariance or None

    Returns
    -------
    float or None : [V]; None without a covariance or with fewer than two amplitudes
    """
    if covariance is None or amplitudes.size < 2 or openings[1] <= openings[0]:
        return None
    (u1, u2), (a1, a2) = amplitudes[:2], openings[:2]
    grad = {"a_0": -(u2 - u1) * a2 / (a2 - a1) ** 2, "a_1": a1 * (u2 - u1) / (a2 - a1) ** 2}
    g = np.array([grad.get(n, 0.0) for n in names])
    var = float(g @ np.asarray(covariance) @ g)
    return float(np.sqrt(var)) if var >= 0 else None
