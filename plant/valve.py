"""Valve mass-flow models behind one interface.

``PerondiGuenther`` — the separable map q_mi = f_pi(p_i, sign u) f_ui(u) with polynomial pressure
branches (the paper's "Perondi and Guenther (2003)" method; docs/explanation/models.md#valve-mass-flow). ``ISO6358Valve`` — sonic
conductance C(u) = C_path a(u) and critical ratio b per path (ISO 6358; docs/explanation/models.md#valve-mass-flow). Both share
:class:`Opening`, the dead zone and saturation of the spool. The compiled model functions are in
``valve_flow``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from . import valve_flow as vf
from .errors import BundleError, InputError
from .fitrecord import fit_section
from .parameters import Parameter, check_keys, check_number
from .rig import P_ATM, PAPER_SUPPLY_PRESSURE, RHO0
from .valve_flow import sonic_conductance_from_nominal_flow
from .valve_paper import PAPER_BRANCHES, paper_fit

#: Measured nominal flow of the paper's MPYE-5-1/8 [m^3/s (ANR)] (paper, "The Pneumatic Positioning System").
PAPER_NOMINAL_FLOW = 7.10e-3
#: Half-width of the paper's 4 % dead zone on the +-5 V command range [V].
PAPER_DEAD_ZONE = 0.2
PAPER_COMMAND_RANGE = (-5.0, 5.0)
PATHS = ("supply_to_chamber_1", "chamber_1_to_exhaust", "supply_to_chamber_2", "chamber_2_to_exhaust")


class ValveKernel(NamedTuple):
    """Arrays a compiled kernel needs to evaluate a valve (layout in ``valve_flow``)."""

    kind: int
    knots: np.ndarray
    opening: np.ndarray
    coef: np.ndarray
    cond: np.ndarray
    u_min: float
    u_max: float


def _finite_list(name: str, values: Any) -> tuple[float, ...]:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise BundleError(f"{name}: expected a list of numbers, found {values!r}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise BundleError(f"{name}: expected a non-empty list of numbers, found {values!r}")
    if not np.all(np.isfinite(arr)):
        raise BundleError(f"{name}: expected finite numbers, found {values!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Opening:
    """Normalised opening a_i(u) [-] of each chamber's path, piecewise linear in u [V].

    u : strictly ascending knots [V]; chamber_1, chamber_2 : opening at the knots in [0, 1], zero at the null
    (u = 0), non-decreasing in ``|u|`` (monotone away from the null). Flat beyond the outer knots (saturation).
    """

    u: tuple[float, ...]
    chamber_1: tuple[float, ...]
    chamber_2: tuple[float, ...]

    def __post_init__(self) -> None:
        u = np.array(_finite_list("valve.opening.u", self.u))
        if np.any(np.diff(u) <= 0):
            raise BundleError(f"valve.opening.u: expected strictly ascending knots [V], found {list(u)}")
        for name in ("chamber_1", "chamber_2"):
            a = np.array(_finite_list(f"valve.opening.{name}", getattr(self, name)))
            if a.size != u.size:
                raise BundleError(
                    f"valve.opening.{name}: expected {u.size} values (one per knot), found {a.size}"
                )
            if np.any(a < 0) or np.any(a > 1):
                raise BundleError(f"valve.opening.{name}: expected normalised openings in [0, 1], found {list(a)}")
            if np.interp(0.0, u, a) != 0.0:
                raise BundleError(f"valve.opening.{name}: expected a closed valve (0) at u = 0 V")
            pos, neg = a[u >= 0], a[u <= 0]
            if np.any(np.diff(pos) < 0) or np.any(np.diff(neg) > 0):
                raise BundleError(f"valve.opening.{name}: expected an opening that grows with |u|, found {list(a)}")
            object.__setattr__(self, name, tuple(float(v) for v in a))
        object.__setattr__(self, "u", tuple(float(v) for v in u))

    @classmethod
    def linear(cls, dead_zone: float = PAPER_DEAD_ZONE, u_max: float = 5.0) -> Opening:
        """Closed for ``|u| <= dead_zone`` [V], linear to fully open at ``|u| = u_max`` [V], both chambers.

        Parameters
        ----------
        dead_zone : half-width of the dead zone [V]; u_max : command of full opening [V]

        Returns
        -------
        Opening
        """
        knots = (-u_max, -dead_zone, dead_zone, u_max)
        values = (1.0, 0.0, 0.0, 1.0)
        return cls(knots, values, values)

    def __call__(self, chamber: int, u: Any) -> np.ndarray:
        """Opening a_i(u) [-] of chamber 1 or 2 at command u [V] (array-like).

        Raises
        ------
        InputError : chamber not 1 or 2.
        """
        return np.interp(u, self.u, self.chamber_1 if check_chamber(chamber) == 1 else self.chamber_2)

    def to_dict(self) -> dict[str, Any]:
        """The ``valve.opening`` object.

        Returns
        -------
        dict : ``{"unit": "V", "u", "chamber_1", "chamber_2"}``
        """
        return {"unit": "V", "u": list(self.u), "chamber_1": list(self.chamber_1), "chamber_2": list(self.chamber_2)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "valve.opening") -> Opening:
        """Read a ``valve.opening`` object.

        Parameters
        ----------
        data : the object; where : its key path, for messages

        Returns
        -------
        Opening

        Raises
        ------
        BundleError : an unknown or missing key, another unit, knots not ascending, openings outside
            [0, 1], not closed at u = 0 or not growing with ``|u|`` (named by key).
        """
        if not isinstance(data, Mapping):
            raise BundleError(f"{where}: expected an object with u, chamber_1, chamber_2, found {data!r}")
        check_keys(data, ("unit", "u", "chamber_1", "chamber_2"), where)
        if data.get("unit", "V") != "V":
            raise BundleError(f"{where}.unit: expected 'V', found {data.get('unit')!r}")
        for key in ("u", "chamber_1", "chamber_2"):
            if key not in data:
                raise BundleError(f"{where}.{key}: missing")
        return cls(tuple(data["u"]), tuple(data["chamber_1"]), tuple(data["chamber_2"]))


def check_chamber(chamber: Any) -> int:
    """A chamber number, 1 or 2 (an integer, not a bool); else an InputError naming it.

    Raises
    ------
    InputError : "chamber: expected 1 or 2, found ...".
    """
    if isinstance(chamber, (bool, np.bool_)) or not isinstance(chamber, (int, np.integer)) or chamber not in (1, 2):
        raise InputError(f"chamber: expected 1 or 2, found {chamber!r}")
    return int(chamber)


@dataclass(frozen=True)
class ValveModel:
    """Common interface of the valve models: flow, u_hat and its inverse, kernel arrays."""

    opening: Opening
    supply_pressure: float
    atmospheric_pressure: float
    supply_temperature: float
    command_range: tuple[float, float]
    fit: Mapping[str, Any] = field(default_factory=dict, compare=False)

    model = "abstract"

    def _check_conditions(self) -> None:
        for name, unit in (("supply_pressure", "Pa"), ("atmospheric_pressure", "Pa"), ("supply_temperature", "K")):
            object.__setattr__(self, name, check_number(f"valve.conditions.{name}", getattr(self, name), unit,
                                                        lower=0.0, lower_open=True, error=BundleError))
        if self.supply_pressure <= self.atmospheric_pressure:
            raise BundleError(
                f"valve.conditions.supply_pressure: expected above atmospheric ({self.atmospheric_pressure:g} Pa), "
                f"found {self.supply_pressure:g} Pa"
            )
        lo, hi = (float(v) for v in self.command_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
            raise BundleError(f"valve.command_range: expected [u_min < 0, u_max > 0] V, found {list(self.command_range)}")
        object.__setattr__(self, "command_range", (lo, hi))

    @cached_property
    def kernel(self) -> ValveKernel:
        """The model as read-only arrays for the compiled kernels (computed once per instance).

        Returns
        -------
        ValveKernel : kind, knots, opening, coef, cond, u_min, u_max (layout in ``valve_flow``)
        """
        k = self._kernel_arrays()
        for a in (k.knots, k.opening, k.coef, k.cond):
            a.setflags(write=False)
        return k

    def _kernel_arrays(self) -> ValveKernel:
        raise TypeError(f"{type(self).__name__} does not define its kernel arrays")

    def to_dict(self) -> dict[str, Any]:
        """The bundle's ``valve`` section.

        Returns
        -------
        dict : the section of this model (SI units)
        """
        raise TypeError(f"{type(self).__name__} does not define its bundle section")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "valve") -> ValveModel:
        """Read the bundle's ``valve`` section of this model.

        Parameters
        ----------
        data : the section; where : its key path, for messages

        Returns
        -------
        ValveModel : of this class

        Raises
        ------
        BundleError : an unknown or missing key or a bad value (named by key).
        """
        raise TypeError(f"{cls.__name__} does not define how to read its bundle section")

    def _kernel_with(self, kind: int, coef: np.ndarray) -> ValveKernel:
        """The kernel arrays shared by all models (opening, conditions, range) around a model's coefficients."""
        return ValveKernel(
            kind,
            np.array(self.opening.u),
            np.array([self.opening.chamber_1, self.opening.chamber_2]),
            coef,
            np.array([self.supply_pressure, self.atmospheric_pressure, self.supply_temperature,
                      1.0 / (self.supply_pressure - self.atmospheric_pressure)]),
            self.command_range[0],
            self.command_range[1],
        )

    def mass_flow(self, chamber: int, p: Any, u: Any) -> np.ndarray:
        """Net mass flow into chamber 1 or 2 [kg/s] for pressure p [Pa absolute] and command u [V].

        Broadcasts p and u like NumPy; positive u fills chamber 1 and empties chamber 2.

        Parameters
        ----------
        chamber : 1 or 2; p : chamber pressure [Pa absolute]
        u : valve command [V] relative to the null

        Returns
        -------
        numpy.ndarray or float : q_mi [kg/s], positive into the chamber (paper eqs 4-5)

        Raises
        ------
        InputError : chamber not 1 or 2.
        """
        chamber = check_chamber(chamber)
        p_b, u_b = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(u, dtype=float))
        k = self.kernel
        out = vf.mass_flow_array(chamber, p_b.ravel(), u_b.ravel(), k.kind, k.knots, k.opening, k.coef, k.cond)
        return out.reshape(p_b.shape) if p_b.ndim else out[0]

    def u_hat(self, p1: Any, p2: Any, V1: Any, V2: Any, u: Any, rRT: float) -> np.ndarray:
        """u_hat = r R T (q_m1/V1 - q_m2/V2) [Pa/s] (paper eq. 14).

        Parameters
        ----------
        p1, p2 : chamber pressures [Pa absolute]; V1, V2 : chamber volumes [m^3]
        u : valve command [V]; rRT : r R T [J/kg]

        Returns
        -------
        numpy.ndarray : u_hat [Pa/s], broadcast like the inputs
        """
        q1 = self.mass_flow(1, p1, u)
        q2 = self.mass_flow(2, p2, u)
        return rRT * (q1 / np.asarray(V1) - q2 / np.asarray(V2))

    def inverse(self, p1: Any, p2: Any, V1: Any, V2: Any, u_hat: Any, rRT: float) -> np.ndarray:
        """The command u [V] that produces u_hat [Pa/s] (paper eq. 38), saturated at the command range.

        Parameters
        ----------
        p1, p2 : chamber pressures [Pa absolute]; V1, V2 : chamber volumes [m^3]
        u_hat : the wanted u_hat [Pa/s]; rRT : r R T [J/kg]

        Returns
        -------
        numpy.ndarray or float : u [V] in the command range, broadcast like the inputs
        """
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (p1, p2, V1, V2, u_hat)))
        flat = [a.ravel() for a in arrays]
        k = self.kernel
        out = vf.valve_inverse_array(*flat, float(rRT), k.u_min, k.u_max, k.kind, k.knots, k.opening, k.coef, k.cond)
        return out.reshape(arrays[0].shape) if arrays[0].ndim else out[0]

    def _common_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "command_range": list(self.command_range),
            "conditions": {
                "supply_pressure": self.supply_pressure,
                "atmospheric_pressure": self.atmospheric_pressure,
                "supply_temperature": self.supply_temperature,
            },
            "opening": self.opening.to_dict(),
        }


def _conditions(data: Mapping[str, Any], where: str) -> dict[str, float]:
    cond = data.get("conditions")
    if not isinstance(cond, Mapping):
        raise BundleError(f"{where}.conditions: missing (supply_pressure, atmospheric_pressure, supply_temperature)")
    check_keys(cond, ("supply_pressure", "atmospheric_pressure", "supply_temperature"), f"{where}.conditions")
    out = {}
    for key in ("supply_pressure", "atmospheric_pressure", "supply_temperature"):
        if key not in cond:
            raise BundleError(f"{where}.conditions.{key}: missing")
        out[key] = cond[key]
    return out


def _command_range(data: Mapping[str, Any], where: str) -> tuple[float, float]:
    cr = data.get("command_range")
    values = _finite_list(f"{where}.command_range", cr)
    if len(values) != 2:
        raise BundleError(f"{where}.command_range: expected [u_min, u_max] V, found {cr!r}")
    return values[0], values[1]


@dataclass(frozen=True)
class PerondiGuenther(ValveModel):
    """Separable valve map q_mi = f_pi(p_i, sign u) f_ui(u) (Perondi and Guenther 2003; docs/explanation/models.md#valve-mass-flow).

    branches : for each path of ``PATHS``, polynomial coefficients c_k [kg/s] of P(x), x = (p - p_atm)/(ps - p_atm);
    the charging branch is (1 - x) P(x), the discharging branch x P(x), so each vanishes at its physical end.
    """

    branches: tuple[tuple[float, ...], ...] = ()

    model = "perondi-guenther"

    def __post_init__(self) -> None:
        self._check_conditions()
        if len(self.branches) != 4:
            raise BundleError(f"valve.pressure_branches: expected the 4 paths {list(PATHS)}, found {len(self.branches)}")
        cleaned = []
        for name, coefs in zip(PATHS, self.branches):
            c = _finite_list(f"valve.pressure_branches.{name}", coefs)
            x = np.linspace(0.0, 1.0, 201)
            charging = name.startswith("supply")
            poly = np.polynomial.polynomial.polyval(x, c)
            shape = (1 - x) * poly if charging else x * poly
            if np.any(shape[1:-1] < 0):
                raise BundleError(f"valve.pressure_branches.{name}: expected a non-negative flow on [p_atm, ps], "
                                  f"found negative values")
            cleaned.append(c)
        object.__setattr__(self, "branches", tuple(cleaned))

    def _kernel_arrays(self) -> ValveKernel:
        order = max(len(c) for c in self.branches)
        coef = np.zeros((4, order))
        for i, c in enumerate(self.branches):
            coef[i, : len(c)] = c
        return self._kernel_with(vf.PERONDI_GUENTHER, coef)

    @classmethod
    def from_iso6358(cls, iso: ISO6358Valve, order: int = 4, samples: int = 400,
                     anchor_pressure: float | None = None) -> PerondiGuenther:
        """Least-squares Perondi-Guenther branches (P of degree ``order``) matching an ISO 6358 valve
        at full opening over [p_atm, ps]; same opening, conditions and command range.

        Parameters
        ----------
        iso : the ISO 6358 valve to match
        order : degree of each branch polynomial P; samples : pressure samples on [p_atm, ps]
        anchor_pressure : chamber pressure [Pa] where the charging branches must reproduce the ISO flow (weighted
            1000x), e.g. the nominal-flow point ps - 1 bar, so the map keeps the rated nominal flow; None for none

        Returns
        -------
        PerondiGuenther : with ``fit`` = method, anchor_pressure and the RMS deviation per chamber and
            sign of u as a fraction of the choked flow
        """
        ps, pa = iso.supply_pressure, iso.atmospheric_pressure
        x = np.linspace(0.0, 1.0, samples)
        k = iso.kernel
        branches = []
        for path, name in enumerate(PATHS):
            charging = name.startswith("supply")
            xs, weights = x, np.ones_like(x)
            if charging and anchor_pressure is not None:
                xs = np.append(x, (anchor_pressure - pa) / (ps - pa))
                weights = np.append(weights, 1000.0)
            p = pa + xs * (ps - pa)
            q = np.array([abs(vf.path_flow(k.kind, path, pi, k.coef, k.cond)) for pi in p])
            factor = (1 - xs) if charging else xs
            design = factor[:, None] * xs[:, None] ** np.arange(order + 1)
            coefs, *_ = np.linalg.lstsq(design * weights[:, None], q * weights, rcond=None)
            branches.append(tuple(coefs))
        fitted = cls(iso.opening, ps, pa, iso.supply_temperature, iso.command_range, branches=tuple(branches))
        grid = pa + x * (ps - pa)
        q_choked = max(abs(vf.path_flow(k.kind, path, pa, k.coef, k.cond)) for path in range(4))
        rms = {}
        for chamber, u in ((1, 5.0), (1, -5.0), (2, 5.0), (2, -5.0)):
            d = fitted.mass_flow(chamber, grid, u) - iso.mass_flow(chamber, grid, u)
            rms[f"chamber_{chamber}_{'positive' if u > 0 else 'negative'}_u"] = float(np.sqrt(np.mean(d**2)) / q_choked)
        fit = {"method": f"least squares to an ISO 6358 valve at full opening, P of degree {order}",
               "anchor_pressure": anchor_pressure, "rms_deviation_fraction_of_choked_flow": rms}
        return replace(fitted, fit=fit)

    @classmethod
    def paper(cls) -> PerondiGuenther:
        """A map consistent with the paper's valve: 420 L/min nominal flow, 4 % dead zone, 7 bar supply.

        The pressure branches are least-squares fits (P of degree 5) to ``ISO6358Valve.paper()``, held
        to its flow at the nominal-flow point (7 bar abs supply, 6 bar abs chamber), so the map
        passes 420 L/min there; stored, so that the map is the same on every machine.

        Returns
        -------
        PerondiGuenther
        """
        iso = ISO6358Valve.paper()
        return cls(iso.opening, iso.supply_pressure, iso.atmospheric_pressure, iso.supply_temperature,
                   iso.command_range, branches=PAPER_BRANCHES, fit=paper_fit())

    def to_dict(self) -> dict[str, Any]:
        d = self._common_dict()
        d["pressure_branches"] = {
            "unit": "kg/s",
            "variable": "x = (p - p_atm) / (p_supply - p_atm); charging (1 - x) P(x), discharging x P(x)",
            **{name: list(c) for name, c in zip(PATHS, self.branches)},
        }
        d["fit"] = dict(self.fit)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "valve") -> PerondiGuenther:
        check_keys(data, ("model", "command_range", "conditions", "opening", "pressure_branches", "fit"), where)
        pb = data.get("pressure_branches")
        if not isinstance(pb, Mapping):
            raise BundleError(f"{where}.pressure_branches: missing (expected {list(PATHS)})")
        check_keys(pb, ("unit", "variable", *PATHS), f"{where}.pressure_branches")
        if pb.get("unit", "kg/s") != "kg/s":
            raise BundleError(f"{where}.pressure_branches.unit: expected 'kg/s', found {pb.get('unit')!r}")
        for name in PATHS:
            if name not in pb:
                raise BundleError(f"{where}.pressure_branches.{name}: missing")
        return cls(
            Opening.from_dict(data.get("opening"), f"{where}.opening"),
            **_conditions(data, where),
            command_range=_command_range(data, where),
            branches=tuple(tuple(pb[name]) if isinstance(pb[name], Sequence) else pb[name] for name in PATHS),
            fit=fit_section(data, where),
        )


@dataclass(frozen=True)
class ISO6358Valve(ValveModel):
    """ISO 6358 valve: per path sonic conductance C [m^3/(s Pa)], critical ratio b, index m;
    C(u) = C_path a_i(u) with the opening of :class:`Opening`."""

    paths: Mapping[str, Mapping[str, Parameter]] = field(default_factory=dict)

    model = "iso6358"

    def __post_init__(self) -> None:
        self._check_conditions()
        missing = [p for p in PATHS if p not in self.paths]
        if missing:
            raise BundleError(f"valve.paths.{missing[0]}: missing")
        unknown = sorted(set(self.paths) - set(PATHS))
        if unknown:
            raise BundleError(f"valve.paths: unknown path {unknown[0]!r}; expected {list(PATHS)}")
        clean: dict[str, dict[str, Parameter]] = {}
        for name in PATHS:
            entry = self.paths[name]
            clean[name] = {}
            if isinstance(entry, Mapping):
                check_keys(entry, ("C", "b", "m"), f"valve.paths.{name}")
            for key, unit, lo, hi in (("C", "m^3/(s Pa)", 0.0, math.inf), ("b", "1", 0.0, 0.999), ("m", "1", 0.0, 5.0)):
                value = entry.get(key) if isinstance(entry, Mapping) else None
                if value is None:
                    raise BundleError(f"valve.paths.{name}.{key}: missing")
                if not isinstance(value, Parameter):
                    value = Parameter.from_dict(f"valve.paths.{name}.{key}", value, unit) if isinstance(value, Mapping) \
                        else Parameter(f"valve.paths.{name}.{key}", value, unit)
                # b = 0 is a valid critical ratio (no choking), the other ends are excluded
                check_number(f"valve.paths.{name}.{key}", value.value, unit, lower=lo, upper=hi,
                             lower_open=key != "b", upper_open=True, error=BundleError)
                clean[name][key] = value
        object.__setattr__(self, "paths", clean)

    @classmethod
    def paper(cls, b: float = 0.3, m: float = 0.5) -> ISO6358Valve:
        """ISO 6358 valve with the paper's 420 L/min nominal flow (at 6 bar gauge, 1 bar drop) on every
        path, critical ratio b (assumed 0.3), 4 % dead zone, 7 bar absolute supply.

        Parameters
        ----------
        b : critical pressure ratio [-] (default 0.3); m : subsonic index [-] (default 0.5)

        Returns
        -------
        ISO6358Valve
        """
        C = sonic_conductance_from_nominal_flow(PAPER_NOMINAL_FLOW, b, m)
        path = {"C": C, "b": b, "m": m}
        return cls(Opening.linear(), PAPER_SUPPLY_PRESSURE, P_ATM, 293.15, PAPER_COMMAND_RANGE,
                   paths={name: dict(path) for name in PATHS})

    def _kernel_arrays(self) -> ValveKernel:
        coef = np.array([[self.paths[n][k].value for k in ("C", "b", "m")] for n in PATHS])
        return self._kernel_with(vf.ISO6358, coef)

    def choked_flow(self, path: str = PATHS[0]) -> float:
        """Choked mass flow at full opening from supply, C rho0 ps [kg/s].

        Parameters
        ----------
        path : one of ``PATHS``

        Returns
        -------
        float : [kg/s]
        """
        return self.paths[path]["C"].value * RHO0 * self.supply_pressure

    def to_dict(self) -> dict[str, Any]:
        d = self._common_dict()
        d["paths"] = {n: {k: p.to_dict() for k, p in self.paths[n].items()} for n in PATHS}
        d["fit"] = dict(self.fit)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "valve") -> ISO6358Valve:
        check_keys(data, ("model", "command_range", "conditions", "opening", "paths", "fit"), where)
        paths = data.get("paths")
        if not isinstance(paths, Mapping):
            raise BundleError(f"{where}.paths: missing (expected {list(PATHS)})")
        return cls(
            Opening.from_dict(data.get("opening"), f"{where}.opening"),
            **_conditions(data, where),
            command_range=_command_range(data, where),
            paths=paths,
            fit=fit_section(data, where),
        )


VALVE_MODELS: Mapping[str, type[ValveModel]] = {"perondi-guenther": PerondiGuenther, "iso6358": ISO6358Valve}


def valve_from_dict(data: Mapping[str, Any], where: str = "valve") -> ValveModel:
    """Read a bundle's ``valve`` section; the ``model`` key selects the class.

    Parameters
    ----------
    data : the section; where : its key path, for messages

    Returns
    -------
    ValveModel : a :class:`PerondiGuenther` or :class:`ISO6358Valve`

    Raises
    ------
    BundleError : not an object, an unknown model, or a defect of the section (named by key).
    """
    if not isinstance(data, Mapping):
        raise BundleError(f"{where}: expected an object, found {type(data).__name__}")
    model = data.get("model")
    if model not in VALVE_MODELS:
        raise BundleError(f"{where}.model: expected one of {list(VALVE_MODELS)}, found {model!r}")
    return VALVE_MODELS[model].from_dict(data, where)
