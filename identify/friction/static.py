"""Static LuGre parameters from the friction-velocity map (docs/explanation/models.md#lugre-friction-eqs-79).

At constant velocity the LuGre model (paper eqs 7-9) gives ``F_ss(v) = g(v) sign v + sigma2 v``,
``g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)``; each steady segment of a motion log gives one point
(mean velocity, mean measured friction). ``Fs >= Fc`` is enforced through ``Fs = Fc + Fs_excess``.
"""

from __future__ import annotations

import math
import warnings as warnings_module
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import lsq_linear
from scipy.stats import f as f_distribution

from servopneu.plant import Bounds, Parameter
from servopneu.plant.errors import InputError
from servopneu.plant.friction import UNITS as LUGRE_UNITS
from servopneu.plant.friction import steady_state_friction

from ..fitting import FitResult, fit_least_squares
from .segments import Segment
from .uncertainty_policy import MIN_MAP_DOF, UNDETERMINED_STDERR

STATIC_NAMES = ("Fc", "Fs_excess", "vs", "sigma2")
#: Stribeck velocities of the profile likelihood, per decade
PROFILE_PER_DECADE = 24
#: coverage of a one-standard-error interval
ONE_SIGMA = 0.6827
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
    #: half-widths of the one-stderr profile-likelihood interval along vs (:func:`stribeck_profile`) of
    #: Fc, Fs, vs, sigma2 [SI]: unlike the linearised stderr they see a Fs-vs valley; empty if not computed
    profile_stderr: Mapping[str, float] = field(default_factory=dict)
    #: how offsets were fitted: "per-log", "pooled" (one common to the logs) or "none"
    offset_mode: str = "none"
    #: False when the profile likelihood does not bound vs on both sides within the data's speeds
    vs_determined: bool = True

    def residual(self, values: dict[str, float]) -> np.ndarray:
        """Measured minus model friction at the points [N] for ``values`` (Fc, Fs, vs, sigma2)."""
        return static_residual(self.points, values)


def static_residual(points: pd.DataFrame, values: dict[str, float]) -> np.ndarray:
    """F_ss(v) - F_measured [N] at each point (docs/explanation/identification.md#the-friction-identify-friction map), for values Fc, Fs, vs, sigma2."""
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


def fit_static(points: pd.DataFrame, where: str = "logs", offsets: bool | str = False) -> StaticFit:
    """Fit Fc, Fs, vs, sigma2 to friction-velocity points (both directions, symmetric map).

    Parameters
    ----------
    points : :func:`friction_points` rows (v [m/s], friction [N]); v of either sign
    where : what the points came from, for messages
    offsets : also fit a constant force offset b [N] per log that has points in both directions,
        ``F_measured = F_ss(v) + b``: a pressure-sensor offset dp biases F = A (p1 - p2) - M a by
        A dp in both directions alike, while the symmetric map changes sign with v, so the two
        directions of one log separate them (an asymmetric map could not: its per-direction
        levels absorb any offset). With fewer than MIN_MAP_DOF degrees of freedom left, one offset
        common to the logs instead (or none); ``"per-log"`` or ``"pooled"`` forces a mode

    Returns
    -------
    StaticFit

    Raises
    ------
    InputError : fewer than 5 points or fewer than 3 distinct speeds (the map has 4 parameters).
    """
    warnings: list[str] = []
    speeds = np.abs(points["v"].to_numpy(dtype=float))
    distinct = np.unique(np.round(np.log(speeds[speeds > 1e-4]), 1)) if speeds.size else np.array([])
    if len(points) < 5 or distinct.size < 3:
        raise InputError(f"{where}: expected steady constant-velocity motion at 3 or more speeds (5 or more "
                         f"segments) for the friction-velocity map, found {len(points)} segments at "
                         f"{distinct.size} speeds")
    logs = offset_logs(points) if offsets else []
    index = {log: k for k, log in enumerate(logs)}
    mode = offsets if isinstance(offsets, str) else "per-log" if logs else "none"
    if offsets is True and logs and len(points) - 4 - len(logs) < MIN_MAP_DOF:
        # too few points for an offset per log: one common offset (the same two sensors in every log)
        pooled = len(points) - 5 >= MIN_MAP_DOF
        warnings.append(f"static map: {len(points)} steady segments leave too few degrees of freedom for a force "
                        f"offset per log ({len(logs)} logs + 4 map parameters); "
                        + ("one offset common to all logs fitted" if pooled else "no offset fitted")
                        + ": record more speeds per log")
        mode = "pooled" if pooled else "none"
    if mode == "pooled":
        index = {log: 0 for log in logs}
    elif mode == "none":
        index, logs = {}, []
    which = np.array([index.get(str(log), -1) for log in points["log"]]) if logs else np.zeros(0, int)
    names = [f"offset_{k}" for k in range(len(set(index.values())))]

    v_points, f_points = points["v"].to_numpy(dtype=float), points["friction"].to_numpy(dtype=float)

    def residual(p: dict[str, float]) -> np.ndarray:
        # static_residual without the column look-ups: hundreds of calls per start
        r = steady_state_friction(v_points, p["Fc"], p["Fs"], p["vs"], p["sigma2"]) - f_points
        if names:
            b = np.array([p[n] for n in names] + [0.0])
            r = r + b[which]
        return r
    design = np.zeros((len(points), len(names)))
    if names:
        rows = np.flatnonzero(which >= 0)
        design[rows, which[rows]] = 1.0
    # below a third of the slowest speed the Stribeck term is < 1e-4 of Fs - Fc at every point (Fs free),
    # beyond three times the fastest it is flat over them (Fs - Fc merges with Fc): the grid ends there
    moving = speeds[speeds > 1e-4]          # break-away points sit at v ~ 0: not a speed scale
    lo_v = float(moving.min()) if moving.size else 1e-3
    hi_v = float(moving.max()) if moving.size else 1.0
    grid = np.geomspace(max(1e-5, lo_v / 3), min(10.0, 3 * hi_v), PROFILE_PER_DECADE * 2 + 1)
    # the map is not convex in vs, but linear in the others with vs held: the least-squares start is the
    # best point of its profile over vs (one bounded linear problem per grid point), polished jointly
    profile = stribeck_profile(points, design, grid, with_offsets=True)
    best = profile.iloc[int(np.argmin(profile["chi2"].to_numpy()))]
    start_offsets = [float(best[f"offset_{k}"]) for k in range(len(names))]
    with warnings_module.catch_warnings():
        # lmfit's sqrt of a degenerate covariance: reported through the fit's warnings
        warnings_module.simplefilter("ignore", RuntimeWarning)
        result = fit_least_squares(residual, static_parameters(max(float(best["Fc"]), 1e-3),
                                                               max(float(best["Fs"] - best["Fc"]), 1e-9),
                                                               float(best["vs"]), max(float(best["sigma2"]), 0.0))
                                   + [Parameter(n, b, "N") for n, b in zip(names, start_offsets)],
                                   expressions={"Fs": "Fc + Fs_excess"}, x_scale="jac",
                                   linear={n: (which == k).astype(float) for k, n in enumerate(names)})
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
    spread, bounded = profile_halfwidths(points, design, values, grid, len(points) - 4 - len(names))
    if spread and not all(bounded):
        lo, hi = spread["vs_range"]
        span = (f"{'up to' if not bounded[0] else f'from {1e3 * lo:.3g} to'} {1e3 * hi:.3g} mm/s"
                f"{' or above' if not bounded[1] else ''}")
        # below the grid Fs - Fc grows without bound as vs falls, unless break-away peaks (v ~ 0) hold Fs
        free_fs = not bounded[0] and not (speeds <= 1e-4).any()
        fs = (f"Fs from {spread['Fs_range'][0]:.4g} N up, not bounded" if free_fs
              else f"Fs {spread['Fs_range'][0]:.4g} to {spread['Fs_range'][1]:.4g} N")
        warnings.append(f"vs and Fs are not determined by the map: any vs {span} fits its {len(points)} points "
                        f"within one standard error (profile likelihood; {fs}); record constant-velocity runs "
                        f"below the slowest ({1e3 * slowest:.3g} mm/s), down to about a fifth of it")
        # not determined on a side: at least UNDETERMINED_STDERR of its value
        spread["vs"] = max(spread["vs"], UNDETERMINED_STDERR * values["vs"])
        spread["Fs"] = UNDETERMINED_STDERR * values["Fs"] if free_fs else spread["Fs"]
    found = {log: float(result[names[index[log]]].value) for log in logs}
    found_se = {log: float(result[names[index[log]]].stderr or 0.0) for log in logs}
    half = {n: spread[n] for n in ("Fc", "Fs", "vs", "sigma2")} if spread else {}
    return StaticFit(values, result, points, tuple(warnings), MappingProxyType(found), MappingProxyType(found_se),
                     MappingProxyType(half), mode if logs else "none", not spread or all(bounded))


def stribeck_profile(points: pd.DataFrame, offsets: np.ndarray, vs_grid: np.ndarray,
                     with_offsets: bool = False) -> pd.DataFrame:
    """The map's profile over the Stribeck velocity: for each vs [m/s] held, the least-squares
    Fc, Fs [N], sigma2 [N s/m] and the residual sum of squares chi2 [N^2]. With vs held the map
    (docs/explanation/identification.md#the-friction-identify-friction) is linear in Fc, Fs - Fc >= 0, sigma2 >= 0 and the offsets (``offsets``: the points'
    (n, k) 0/1 design), so each is one bounded linear least-squares problem (scipy ``lsq_linear``)."""
    v = points["v"].to_numpy(dtype=float)
    F = points["friction"].to_numpy(dtype=float)
    sign = np.sign(v)
    lower = np.r_[1e-6, 0.0, 0.0, np.full(offsets.shape[1], -np.inf)]
    rows = []
    for vs in np.sort(np.asarray(vs_grid, dtype=float)):
        # measured = model + b (fit_static's residual is model + b - measured)
        A = np.column_stack([sign, sign * np.exp(-(v / vs) ** 2), v, offsets])
        sol = lsq_linear(A, F, bounds=(lower, np.inf))
        row = {"vs": vs, "chi2": float(np.sum((A @ sol.x - F) ** 2)), "Fc": sol.x[0], "Fs": sol.x[0] + sol.x[1],
               "sigma2": sol.x[2]}
        if with_offsets:
            row.update({f"offset_{k}": b for k, b in enumerate(sol.x[3:])})
        rows.append(row)
    return pd.DataFrame(rows)


def profile_halfwidths(points: pd.DataFrame, offsets: np.ndarray, values: Mapping[str, float],
                       vs_grid: np.ndarray, dof: int) -> tuple[dict[str, Any], tuple[bool, bool]]:
    """One-stderr intervals from the :func:`stribeck_profile`: the vs whose chi2 lies within
    ``chi2_min (1 + F_{1,dof}(0.683)/dof)`` (profile likelihood with the noise variance estimated,
    Venzon & Moolgavkar 1988; for a linear model exactly the linearised interval times t_dof(0.841)),
    the ends located between grid points by bisection, and the Fc, Fs, sigma2 along them. Returns
    half-widths about ``values`` (keys Fc, Fs, vs, sigma2 [SI]) with the ranges (``vs_range``,
    ``Fs_range``), and whether the interval ends inside the grid below and above (False: not
    determined on that side); ({}, (True, True)) for dof < 1."""
    if dof < 1:
        return {}, (True, True)
    profile = stribeck_profile(points, offsets, np.append(vs_grid, values["vs"]))
    chi2 = profile["chi2"].to_numpy()
    best = float(chi2.min())
    level = best * (1.0 + f_distribution.ppf(ONE_SIGMA, 1, dof) / dof) + 1e-12 * max(best, 1.0)
    inside = np.flatnonzero(chi2 <= level)
    lo, hi = int(inside.min()), int(inside.max())
    vs = profile["vs"].to_numpy()
    ends = []
    for a, b in ((lo - 1, lo), (hi + 1, hi)):
        if 0 <= a < len(vs):
            # bisection on log vs between the last grid point inside and the first outside
            out_v, in_v = math.log(vs[a]), math.log(vs[b])
            for _ in range(12):
                mid = 0.5 * (out_v + in_v)
                if float(stribeck_profile(points, offsets, np.array([math.exp(mid)]))["chi2"].iloc[0]) <= level:
                    in_v = mid
                else:
                    out_v = mid
            ends.append(math.exp(in_v))
    part = pd.concat([profile.iloc[lo:hi + 1], stribeck_profile(points, offsets, np.array(ends))])
    out: dict[str, Any] = {n: float(np.max(np.abs(part[n] - values[n]))) for n in ("Fc", "Fs", "vs", "sigma2")}
    out["vs_range"] = (float(part["vs"].min()), float(part["vs"].max()))
    out["Fs_range"] = (float(part["Fs"].min()), float(part["Fs"].max()))
    return out, (lo > 0, hi < len(vs) - 1)
