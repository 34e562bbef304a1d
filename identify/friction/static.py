"""Static LuGre parameters from the friction-velocity map (NOTES.md, "LuGre friction").

At constant velocity the LuGre model (paper eqs 7-9) gives ``F_ss(v) = g(v) sign v + sigma2 v``,
``g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)``; each steady segment of a motion log gives one point
(mean velocity, mean measured friction). ``Fs >= Fc`` is enforced through ``Fs = Fc + Fs_excess``.
"""

from __future__ import annotations

import math
import warnings as warnings_module
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from servopneu.plant import Bounds, Parameter
from servopneu.plant.errors import InputError
from servopneu.plant.friction import UNITS as LUGRE_UNITS
from servopneu.plant.friction import steady_state_friction

from ..fitting import FitResult, fit_least_squares
from .segments import Segment

STATIC_NAMES = ("Fc", "Fs_excess", "vs", "sigma2")
#: the LuGre units (plant.friction.UNITS) and the fit's Fs - Fc parameter
UNITS: Mapping[str, str] = MappingProxyType({**LUGRE_UNITS, "Fs_excess": "N"})


def friction_points(segments: Sequence[Segment]) -> pd.DataFrame:
    """The friction-velocity points of the steady segments used: one row per segment with log, t0, t1 [s],
    v [m/s], friction [N], friction_std [N], samples."""
    rows = [{"log": s.log, "t0": s.t0, "t1": s.t1, "v": s.v_mean, "friction": s.friction_mean,
             "friction_std": s.friction_std, "samples": s.samples} for s in segments if s.used]
    return pd.DataFrame(rows, columns=["log", "t0", "t1", "v", "friction", "friction_std", "samples"])


@dataclass(frozen=True)
class StaticFit:
    """A steady-state map fit: ``values`` (Fc, Fs, vs, sigma2), the adapter's ``result`` (None when the
    direction was not fitted), the ``points`` used, ``warnings`` (identifiability)."""

    values: dict[str, float]
    result: FitResult
    points: pd.DataFrame
    warnings: tuple[str, ...]
    #: force offset [N] per log (fit_static(offsets=True)) and its stderr [N]; empty otherwise
    offsets: Mapping[str, float] = field(default_factory=dict)
    offset_stderr: Mapping[str, float] = field(default_factory=dict)

    def residual(self, values: dict[str, float]) -> np.ndarray:
        """Measured minus model friction at the points [N] for ``values`` (Fc, Fs, vs, sigma2)."""
        return static_residual(self.points, values)


def static_residual(points: pd.DataFrame, values: dict[str, float]) -> np.ndarray:
    """F_ss(v) - F_measured [N] at each point (NOTES.md map), for values Fc, Fs, vs, sigma2."""
    v = points["v"].to_numpy(dtype=float)
    model = steady_state_friction(v, values["Fc"], values["Fs"], values["vs"], values["sigma2"])
    return model - points["friction"].to_numpy(dtype=float)


def static_parameters(Fc: float, Fs_excess: float, vs: float, sigma2: float) -> list[Parameter]:
    """The adapter's parameters for the map: bounds that only exclude the unphysical."""
    return [Parameter("Fc", Fc, "N", bounds=Bounds(1e-6, math.inf)),
            Parameter("Fs_excess", Fs_excess, "N", bounds=Bounds(0.0, math.inf)),
            Parameter("vs", vs, "m/s", bounds=Bounds(1e-5, 10.0)),
            Parameter("sigma2", sigma2, "N s/m", bounds=Bounds(0.0, math.inf)),
            Parameter("Fs", Fc + Fs_excess, "N", bounds=Bounds(0.0, math.inf))]


def offset_logs(points: pd.DataFrame) -> list[str]:
    """The logs whose points include both directions: their force offset is identifiable."""
    out = []
    for log, part in points.groupby("log", sort=False):
        v = part["v"].to_numpy(dtype=float)
        if (v > 1e-4).any() and (v < -1e-4).any():
            out.append(str(log))
    return out


def fit_static(points: pd.DataFrame, where: str = "logs", offsets: bool = False) -> StaticFit:
    """Fit Fc, Fs, vs, sigma2 to friction-velocity points (both directions, symmetric map).

    Parameters
    ----------
    points : :func:`friction_points` rows (v [m/s], friction [N]); v of either sign
    where : what the points came from, for messages
    offsets : also fit a constant force offset b [N] per log that has points in both directions,
        ``F_measured = F_ss(v) + b``: a pressure-sensor offset dp biases F = A (p1 - p2) - M a by
        A dp in both directions alike, while the symmetric map changes sign with v, so the two
        directions of one log separate them (an asymmetric map could not: its per-direction
        levels absorb any offset)

    Returns
    -------
    StaticFit

    Raises
    ------
    InputError : fewer than 5 points or fewer than 3 distinct speeds (the map has 4 parameters).
    """
    speeds = np.abs(points["v"].to_numpy(dtype=float))
    distinct = np.unique(np.round(np.log(speeds[speeds > 1e-4]), 1)) if speeds.size else np.array([])
    if len(points) < 5 or distinct.size < 3:
        raise InputError(f"{where}: expected steady constant-velocity motion at 3 or more speeds (5 or more "
                         f"segments) for the friction-velocity map, found {len(points)} segments at "
                         f"{distinct.size} speeds")
    F = np.abs(points["friction"].to_numpy(dtype=float))
    # initial values: a line through the faster half of the map (sigma2, Fc), Fs from the slowest points
    order = np.argsort(speeds)
    fast = order[len(order) // 2:]
    if np.ptp(speeds[fast]) > 0:
        sigma2, Fc = np.polyfit(speeds[fast], F[fast], 1)
    else:
        sigma2, Fc = 0.0, float(F.mean())
    sigma2 = max(float(sigma2), 0.0)
    Fc = max(float(Fc), 1e-3)
    slow = order[:2]
    Fs_excess = max(float(F[slow].mean() - Fc - sigma2 * speeds[slow].mean()), 0.05 * Fc)
    warnings: list[str] = []
    result = None
    logs = offset_logs(points) if offsets else []
    index = {log: k for k, log in enumerate(logs)}
    which = np.array([index.get(str(log), -1) for log in points["log"]]) if logs else np.zeros(0, int)
    names = [f"offset_{k}" for k in range(len(logs))]

    def residual(p: dict[str, float]) -> np.ndarray:
        r = static_residual(points, p)
        if names:
            b = np.array([p[n] for n in names] + [0.0])
            r = r + b[which]
        return r
    # the map is not convex in vs: start from several Stribeck velocities across the measured speeds
    moving = speeds[speeds > 1e-4]          # break-away points sit at v ~ 0: not a speed scale
    lo_v = float(moving.min()) if moving.size else 1e-3
    for vs in np.geomspace(lo_v / 4, max(float(np.median(moving)) if moving.size else 1e-2, lo_v), 6):
        with warnings_module.catch_warnings():
            # lmfit's sqrt of a degenerate covariance at an exploratory start: the kept fit reports it
            warnings_module.simplefilter("ignore", RuntimeWarning)
            trial = fit_least_squares(residual, static_parameters(Fc, Fs_excess, float(vs), sigma2)
                                      + [Parameter(n, 0.0, "N") for n in names],
                                      expressions={"Fs": "Fc + Fs_excess"}, x_scale="jac")
        if result is None or trial.chisqr < result.chisqr:
            result = trial
    warnings += [f"static map: {w}" for w in result.warnings]
    values = {k: result[k].value for k in ("Fc", "Fs", "vs", "sigma2")}
    slowest = float(speeds[speeds > 1e-4].min()) if (speeds > 1e-4).any() else math.inf
    below = np.unique(np.round(np.log(moving[moving < values["vs"]]), 1)) if moving.size else np.array([])
    if slowest <= 2.0 * values["vs"] and below.size < 2:
        # the Stribeck drop's width rests on the points below vs: one speed there cannot show its shape
        warnings.append(f"vs and Fs rest on {below.size} speed{'s' if below.size != 1 else ''} below vs = "
                        f"{1e3 * values['vs']:.3g} mm/s in the map; record constant-velocity runs at about vs/2 and "
                        f"vs/4 ({0.5e3 * values['vs']:.2g} and {0.25e3 * values['vs']:.2g} mm/s) for a reliable "
                        f"Stribeck curve")
    if slowest > 2.0 * values["vs"]:
        warnings.append(f"vs and Fs are poorly determined by the map: no steady segment below 2 vs = "
                        f"{2e3 * values['vs']:.3g} mm/s (slowest {1e3 * slowest:.3g} mm/s); record "
                        f"constant-velocity runs down to about vs/2")
    found = {log: float(result[n].value) for log, n in zip(logs, names)}
    found_se = {log: float(result[n].stderr or 0.0) for log, n in zip(logs, names)}
    return StaticFit(values, result, points, tuple(warnings), MappingProxyType(found), MappingProxyType(found_se))
