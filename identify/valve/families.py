"""Both model families fitted to the four valve paths, refined through the fitting adapter, and
turned into the plant's :class:`PerondiGuenther` / :class:`ISO6358Valve`.

Per path the science (perondi.py, iso.py) finds the solution; the adapter
(:func:`servopneu.identify.fitting.fit_least_squares`) then refines all of the path's parameters
jointly (branch and openings) from there, which gives the stderr and the covariance of the record.
Each family's AIC/BIC adds its paths' weighted residuals and parameter counts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from servopneu.plant.parameters import Bounds, Parameter
from servopneu.plant.valve import PATHS, ValveModel
from servopneu.plant.valve_record import valve_from_paths

from ..fitting import FitResult, fit_least_squares
from . import iso, perondi
from .paths import PATH_OF, PathData, dead_zone_from_openings, dead_zone_stderr, opening_curvature

FAMILIES = ("perondi-guenther", "iso6358")


@dataclass
class FamilyFit:
    """One family fitted to every path: the plant model, per-path adapter results, statistics."""

    family: str
    model: ValveModel
    paths: dict[str, FitResult]
    path_details: dict[str, dict[str, Any]]
    rss: float
    n: int
    k: int
    dead_zones: dict[str, float] = field(default_factory=dict)

    @property
    def aic(self) -> float:
        return perondi.information(self.rss, self.n, self.k)[0]

    @property
    def bic(self) -> float:
        return perondi.information(self.rss, self.n, self.k)[1]



def _opening_parameters(prefix: str, openings: np.ndarray, amplitudes: np.ndarray) -> list[Parameter]:
    # the largest amplitude's opening is 1 by definition (normalisation), not a parameter
    return [Parameter(f"{prefix}a_{i}", float(np.clip(a, 0.0, 1.0)), "1", bounds=Bounds(0.0, 1.0))
            for i, a in enumerate(openings[:-1])]


def _openings_from(values: Mapping[str, float], prefix: str, G: int) -> np.ndarray:
    return np.array([values[f"{prefix}a_{i}"] for i in range(G - 1)] + [1.0])


def refine_pg(data: PathData, start: perondi.PGPathFit) -> tuple[FitResult, np.ndarray, np.ndarray, float]:
    """Joint weighted least squares of one path's Bernstein coefficients and openings through the
    fitting adapter, from the alternating solution (for stderr and covariance).

    Parameters
    ----------
    data : the path's points; start : the alternating least-squares fit

    Returns
    -------
    (FitResult, Bernstein coefficients [kg/s], openings [-], scale [kg/s]) : the adapter's result
    (coefficients in units of ``scale``); the coefficients fall back to ``start``'s if the joint
    solution's branch turns negative
    """
    G = data.amplitudes.size
    Phi = perondi.branch_design(data.x, start.degree, data.charging)
    w, y = data.weights, data.signed_q
    scale = max(float(np.max(np.abs(start.bernstein))), 1e-12)
    lower = 0.0 if start.constrained else -math.inf
    params = [Parameter(f"c_{j}", float(c / scale), "kg/s", bounds=Bounds(lower, math.inf))
              for j, c in enumerate(start.bernstein)]
    params += _opening_parameters("", start.openings, data.amplitudes)

    def residual(v: dict[str, float]) -> np.ndarray:
        c = np.array([v[f"c_{j}"] for j in range(start.degree + 1)]) * scale
        a = _openings_from(v, "", G)
        return w * (y - a[data.group] * (Phi @ c))

    result = fit_least_squares(residual, params, x_scale="jac")
    v = result.values()
    coef = np.array([v[f"c_{j}"] for j in range(start.degree + 1)]) * scale
    openings = _openings_from(v, "", G)
    if not np.all(perondi.branch_design(np.linspace(0, 1, 201), start.degree, data.charging)[1:-1] @ coef >= 0):
        # keep the non-negative alternating solution (the record's values and stderr stay the joint fit's)
        coef, openings = start.bernstein, start.openings
    return result, coef, openings, scale


def refine_iso(data: PathData, start: iso.ISOPathFit, fit_m: bool) -> tuple[FitResult, float, float, float, np.ndarray]:
    """Joint weighted least squares of one path's C, b (m when ``fit_m``) and openings through the
    fitting adapter, from the per-b closed-form solution.

    Parameters
    ----------
    data : the path's points; start : the scalar-search fit; fit_m : vary the subsonic index m

    Returns
    -------
    (FitResult, C [m^3/(s Pa)], b [-], m [-], openings [-]) : the adapter's result has C relative to
    ``C0_of(start)``
    """
    G = data.amplitudes.size
    w, y = data.weights, data.signed_q
    C0 = C0_of(start)
    params = [Parameter("C", 1.0, "m^3/(s Pa)", bounds=Bounds(0.0, math.inf)),
              Parameter("b", start.b, "1", bounds=Bounds(*iso.B_BOUNDS)),
              Parameter("m", start.m, "1", bounds=Bounds(*iso.M_BOUNDS))]
    params += _opening_parameters("", start.openings, data.amplitudes)

    def residual(v: dict[str, float]) -> np.ndarray:
        a = _openings_from(v, "", G)
        return w * (y - a[data.group] * v["C"] * C0 * iso.unit_flow(data, v["b"], v["m"]))

    result = fit_least_squares(residual, params, fixed=() if fit_m else ("m",), x_scale="jac")
    v = result.values()
    return result, v["C"] * C0, v["b"], v["m"], _openings_from(v, "", G)


def C0_of(start: iso.ISOPathFit) -> float:
    """The scale of the adapter's relative conductance in :func:`refine_iso`.

    Parameters
    ----------
    start : the scalar-search fit

    Returns
    -------
    float : the starting C [m^3/(s Pa)] (1e-9 if it is not positive)
    """
    return start.C if start.C > 0 else 1e-9


def _path_order(paths: Mapping[tuple[int, int], PathData]) -> list[tuple[str, PathData]]:
    by_index = {PATH_OF[key]: d for key, d in paths.items()}
    return [(PATHS[i], by_index[i]) for i in range(4)]


def fit_families(paths: Mapping[tuple[int, int], PathData], conditions: Mapping[str, float],
                 command_range: tuple[float, float], *, degrees: tuple[int, ...], iso_m: float,
                 fit_iso_m: bool, families: tuple[str, ...] = FAMILIES) -> dict[str, FamilyFit]:
    """Fit the requested families to the four paths ((chamber, sign) -> PathData).

    Parameters
    ----------
    paths : the four paths' data; conditions : supply_pressure [Pa], atmospheric_pressure [Pa],
    supply_temperature [K]; command_range : (u_min, u_max) [V]; degrees : candidate degrees of P;
    iso_m : ISO subsonic index; fit_iso_m : fit it; families : which families

    Returns
    -------
    dict : family name -> FamilyFit
    """
    out = {}
    ordered = _path_order(paths)
    if "perondi-guenther" in families:
        results, details, dzs = {}, {}, {}
        rss = n = k = 0
        for name, d in ordered:
            start = perondi.fit_path(d, degrees)
            res, coef, openings, scale = refine_pg(d, start)
            results[name] = res
            dz = dead_zone_from_openings(d.amplitudes, openings)
            dzs[name] = dz
            r = float(np.sum(res.residual ** 2))
            rss, n, k = rss + r, n + res.ndata, k + res.nvarys
            details[name] = {"degree": start.degree,
                             "joint_refinement_used": not np.array_equal(coef, start.bernstein),
                             "bic_by_degree": {str(a): b for a, b in start.bic_by_degree.items()},
                             "nonnegative_bernstein_constraint": start.constrained,
                             "bernstein_coefficients": [float(c) for c in coef],
                             "coefficient_scale": scale,
                             "amplitudes_V": [float(a) for a in d.amplitudes],
                             "openings": [float(a) for a in openings], "dead_zone_V": dz,
                             "dead_zone_stderr_V": dead_zone_stderr(d.amplitudes, openings, res.names, res.covariance),
                             "opening_curvature_percent": opening_curvature(d.amplitudes, openings)}
        model = valve_from_paths("perondi-guenther", details, conditions, command_range)
        out["perondi-guenther"] = FamilyFit("perondi-guenther", model, results, details, rss, n, k, dzs)
    if "iso6358" in families:
        results, details, dzs, iso_paths = {}, {}, {}, {}
        rss = n = k = 0
        for name, d in ordered:
            start = iso.fit_path(d, m=iso_m, fit_m=fit_iso_m)
            res, C, b, m, openings = refine_iso(d, start, fit_iso_m)
            results[name] = res
            se = {p.name: p.stderr for p in res.parameters}
            C_se = None if se.get("C") is None else se["C"] * (C / res["C"].value if res["C"].value else 0.0)
            iso_paths[name] = {"C": Parameter(f"valve.paths.{name}.C", C, "m^3/(s Pa)", stderr=C_se),
                               "b": Parameter(f"valve.paths.{name}.b", b, "1", stderr=se.get("b")),
                               "m": Parameter(f"valve.paths.{name}.m", m, "1", stderr=se.get("m"))}
            dz = dead_zone_from_openings(d.amplitudes, openings)
            dzs[name] = dz
            r = float(np.sum(res.residual ** 2))
            rss, n, k = rss + r, n + res.ndata, k + res.nvarys
            details[name] = {"C": C, "b": b, "m": m, "C_scale": C0_of(start), "amplitudes_V": [float(a) for a in d.amplitudes],
                             "openings": [float(a) for a in openings], "dead_zone_V": dz,
                             "dead_zone_stderr_V": dead_zone_stderr(d.amplitudes, openings, res.names, res.covariance),
                             "opening_curvature_percent": opening_curvature(d.amplitudes, openings)}
        # the map's C, b, m carry their stderr (Parameters); the record keeps the values
        model = valve_from_paths("iso6358", {name: {**details[name], **iso_paths[name]} for name in details},
                                 conditions, command_range)
        out["iso6358"] = FamilyFit("iso6358", model, results, details, rss, n, k, dzs)
    return out


