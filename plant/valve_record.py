"""A valve map built from its paths' openings and branches: as ``identify valve`` builds it, and as
its fit record (and a parameter vector drawn from the record's covariance) rebuilds it.

Both families are separable, q = a(u) B(p) per path (:mod:`.valve`). A path (a chamber and a sign
of u) is identified at a few command amplitudes u_g [V]: its openings a_g [-] there (1 at the largest
amplitude), a dead zone where the line through the two smallest amplitudes' openings reaches zero, and
its branch at full opening: Perondi-Guenther's P(x) as Bernstein coefficients [kg/s] (the charging
branch (1 - x) P(x), the discharging one x P(x); Perondi and Guenther 2003), or ISO 6358's C
[m^3/(s Pa)], b and m [1] (ISO 6358-1:2013, eq. 1). The fit record (``valve.fit.settings.paths``)
keeps exactly these per path, and its covariance names them
``<path>.opening_at_<u>V``, ``<path>.bernstein_<j>``, ``<path>.C`` / ``.b`` / ``.m``
(:func:`opening_key`, :func:`bernstein_key`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import BundleError
from .valve import PATHS, ISO6358Valve, Opening, PerondiGuenther, ValveModel

#: (chamber, sign of u) of each path of :data:`~.valve.PATHS` (u > 0 fills chamber 1 and empties chamber 2)
PATH_SIDES: Mapping[str, tuple[int, int]] = MappingProxyType({
    "supply_to_chamber_1": (1, 1), "chamber_1_to_exhaust": (1, -1),
    "supply_to_chamber_2": (2, -1), "chamber_2_to_exhaust": (2, 1)})
#: the ISO 6358 branch parameters of a path
ISO_KEYS = ("C", "b", "m")


def opening_key(amplitude: float) -> str:
    """The record's name of a path's opening at an amplitude (after ``<path>.``).

    Parameters
    ----------
    amplitude : the command amplitude [V]

    Returns
    -------
    str : ``opening_at_<u>V`` (``%g`` of the amplitude)
    """
    return f"opening_at_{amplitude:g}V"


def bernstein_key(j: int) -> str:
    """The record's name of a path's j-th Bernstein coefficient (after ``<path>.``).

    Parameters
    ----------
    j : the coefficient's index (0 ... degree)

    Returns
    -------
    str : ``bernstein_<j>``
    """
    return f"bernstein_{j}"


def bernstein_to_power(b: Sequence[float]) -> np.ndarray:
    """Power-basis coefficients of sum_j b_j C(d, j) x^j (1 - x)^(d - j) (an exact change of basis).

    Parameters
    ----------
    b : Bernstein coefficients b_0 ... b_d [kg/s]

    Returns
    -------
    numpy.ndarray : ascending power coefficients [kg/s] (the layout of :class:`~.valve.PerondiGuenther`'s branches)
    """
    d = len(b) - 1
    out = np.zeros(d + 1)
    P = np.polynomial.polynomial
    for j, bj in enumerate(b):
        term = math.comb(d, j) * P.polymul(P.polypow([0.0, 1.0], j), P.polypow([1.0, -1.0], d - j))
        out[: term.size] += bj * term
    return out


def opening_zero(amplitudes: Sequence[float], openings: Sequence[float]) -> float | None:
    """Where the line through the two smallest amplitudes' openings reaches zero opening [V], unclipped.

    Parameters
    ----------
    amplitudes : ascending [V]; openings : at them [-]

    Returns
    -------
    float or None : None with fewer than two amplitudes or openings that do not grow between them
    """
    if len(amplitudes) < 2 or openings[1] <= openings[0]:
        return None
    (u1, u2), (a1, a2) = amplitudes[:2], openings[:2]
    return float(u1 - a1 * (u2 - u1) / (a2 - a1))


def build_opening(sides: Mapping[tuple[int, int], tuple[float, Sequence[float], Sequence[float]]]) -> Opening:
    """The :class:`~.valve.Opening` from per-path dead zones and openings.

    One knot vector: +-dead zones and +-amplitudes of every path; each chamber's opening at a knot
    is its own piecewise-linear curve through (dead zone, 0) and (amplitude, opening), made
    monotone in |u| (a running maximum) and clipped to [0, 1].

    Parameters
    ----------
    sides : (chamber, sign) -> (dead zone [V], amplitudes [V], openings [-])

    Returns
    -------
    Opening
    """
    knots = {0.0}
    for (_, sign), (dz, amps, _) in sides.items():
        knots.update(sign * float(v) for v in (dz, *amps) if v > 0)
    u = np.array(sorted(knots))
    values = {}
    for chamber in (1, 2):
        a = np.zeros(u.size)
        for sign in (1, -1):
            if (chamber, sign) not in sides:
                continue
            dz, amps, op = sides[(chamber, sign)]
            xs = np.concatenate([[dz], amps])
            ys = np.clip(np.concatenate([[0.0], op]), 0.0, 1.0)
            side = (u * sign) > 0
            mag = np.abs(u[side])
            a[side] = np.interp(mag, xs, ys, left=0.0)
            # monotone away from the null (the bundle's rule); ascending |u| order on each side
            idx = np.flatnonzero(side)
            idx = idx[np.argsort(mag)]
            a[idx] = np.maximum.accumulate(a[idx])
        values[chamber] = a
    return Opening(tuple(u), tuple(values[1]), tuple(values[2]))


def valve_from_paths(family: str, paths: Mapping[str, Mapping[str, Any]], conditions: Mapping[str, float],
                     command_range: tuple[float, float]) -> ValveModel:
    """The valve map of a family from its four paths' details (the fit record's ``settings.paths`` layout).

    Parameters
    ----------
    family : ``"perondi-guenther"`` or ``"iso6358"``
    paths : path name (:data:`~.valve.PATHS`) -> ``dead_zone_V`` [V], ``amplitudes_V`` [V] (ascending),
        ``openings`` [-] at them, and ``bernstein_coefficients`` [kg/s] (Perondi-Guenther) or ``C``
        [m^3/(s Pa)], ``b``, ``m`` [1] (ISO 6358; numbers or :class:`~.parameters.Parameter`, whose
        stderr the map keeps)
    conditions : ``supply_pressure``, ``atmospheric_pressure`` [Pa], ``supply_temperature`` [K] of the map
    command_range : (u_min, u_max) [V]

    Returns
    -------
    ValveModel

    Raises
    ------
    BundleError
        An unknown family, a missing path or key, or values the model refuses (a negative flow
        branch, an ISO parameter out of range, ...).
    """
    if family not in ("perondi-guenther", "iso6358"):
        raise BundleError(f"valve.model: expected 'perondi-guenther' or 'iso6358', found {family!r}")
    sides, branches, iso_paths = {}, [], {}
    for name in PATHS:
        det = paths.get(name)
        if not isinstance(det, Mapping):
            raise BundleError(f"valve.fit.settings.paths.{name}: missing")
        try:
            sides[PATH_SIDES[name]] = (float(det["dead_zone_V"]), np.asarray(det["amplitudes_V"], dtype=float),
                                       np.asarray(det["openings"], dtype=float))
            if family == "perondi-guenther":
                branches.append(tuple(float(c) for c in bernstein_to_power(det["bernstein_coefficients"])))
            else:
                iso_paths[name] = {k: det[k] for k in ISO_KEYS}
        except KeyError as exc:
            raise BundleError(f"valve.fit.settings.paths.{name}.{exc.args[0]}: missing") from None
    common = (build_opening(sides), conditions["supply_pressure"], conditions["atmospheric_pressure"],
              conditions["supply_temperature"], command_range)
    if family == "perondi-guenther":
        return PerondiGuenther(*common, branches=tuple(branches))
    return ISO6358Valve(*common, paths=iso_paths)


def _record_paths(valve: ValveModel) -> Mapping[str, Mapping[str, Any]]:
    settings = valve.fit.get("settings") if isinstance(valve.fit, Mapping) else None
    paths = settings.get("paths") if isinstance(settings, Mapping) else None
    if not isinstance(paths, Mapping):
        raise BundleError("valve.fit.settings.paths: missing (the section was not identified from logs)")
    return paths


def record_parameters(valve: ValveModel) -> dict[str, float]:
    """The parameter vector of a valve section's fit record, by the names of its covariance.

    Parameters
    ----------
    valve : a section identified from logs (its ``fit`` holds ``settings.paths``)

    Returns
    -------
    dict
        ``<path>.opening_at_<u>V`` [1] and ``<path>.bernstein_<j>`` [kg/s] (Perondi-Guenther) or
        ``<path>.C`` [m^3/(s Pa)], ``.b``, ``.m`` [1] (ISO 6358): the values the map is built from.

    Raises
    ------
    BundleError
        No per-path details in the record, or a path without them.
    """
    values: dict[str, float] = {}
    for name, det in _record_paths(valve).items():
        try:
            for u, a in zip(det["amplitudes_V"], det["openings"]):
                values[f"{name}.{opening_key(u)}"] = float(a)
            if valve.model == "perondi-guenther":
                for j, c in enumerate(det["bernstein_coefficients"]):
                    values[f"{name}.{bernstein_key(j)}"] = float(c)
            else:
                values.update({f"{name}.{k}": float(det[k]) for k in ISO_KEYS})
        except (KeyError, TypeError) as exc:
            raise BundleError(f"valve.fit.settings.paths.{name}: expected the path's amplitudes, openings and "
                              f"branch parameters ({exc})") from None
    return values


def valve_from_record(valve: ValveModel, values: Mapping[str, float] | None = None) -> ValveModel:
    """The valve map rebuilt from its fit record, with ``values`` in place of the record's own.

    Each path's dead zone is recomputed from its openings (:func:`opening_zero`) and nothing is
    clipped: values outside the physical bounds are refused, so that a Monte Carlo draw outside
    them is drawn again rather than repaired.

    Parameters
    ----------
    valve : the section (family, conditions, command range and its fit record's ``settings.paths``)
    values : parameter name (:func:`record_parameters`' names) -> value; the names not given keep
        the record's values (None: the record's own vector)

    Returns
    -------
    ValveModel
        Of ``valve``'s family, without a fit record.

    Raises
    ------
    BundleError
        No per-path details in the record; an unknown name in ``values``; an opening outside [0, 1]
        or not increasing with the amplitude, a dead zone outside [0, smallest amplitude), a negative
        Bernstein coefficient where the fit held them non-negative, a negative flow branch, an ISO
        parameter out of range.
    """
    vector = record_parameters(valve)
    unknown = sorted(set(values or {}) - set(vector))
    if unknown:
        raise BundleError(f"valve: {unknown[0]!r} is not a parameter of the fit record (expected one of "
                          f"{sorted(vector)[:3]}...)")
    vector.update(values or {})
    paths = {}
    for name, det in _record_paths(valve).items():
        amps = [float(u) for u in det["amplitudes_V"]]
        openings = np.array([vector[f"{name}.{opening_key(u)}"] for u in amps])
        if np.any(openings < 0.0) or np.any(openings > 1.0) or np.any(np.diff(openings) <= 0.0):
            raise BundleError(f"valve.{name}: openings {openings.tolist()} not increasing within [0, 1]")
        dz = opening_zero(amps, openings)
        if dz is None or not 0.0 <= dz < amps[0]:
            raise BundleError(f"valve.{name}: dead zone {dz} V outside [0, {amps[0]:g}) V")
        path = {"dead_zone_V": dz, "amplitudes_V": amps, "openings": openings}
        if valve.model == "perondi-guenther":
            coef = np.array([vector[f"{name}.{bernstein_key(j)}"] for j in range(len(det["bernstein_coefficients"]))])
            if det.get("nonnegative_bernstein_constraint") and np.any(coef < 0.0):
                raise BundleError(f"valve.{name}: negative Bernstein coefficient")
            path["bernstein_coefficients"] = coef
        else:
            path.update({k: vector[f"{name}.{k}"] for k in ISO_KEYS})
        paths[name] = path
    conditions = {"supply_pressure": valve.supply_pressure, "atmospheric_pressure": valve.atmospheric_pressure,
                  "supply_temperature": valve.supply_temperature}
    return valve_from_paths(valve.model, paths, conditions, valve.command_range)
