"""Rig geometry, load, operating point and gas constants (SI units), with plausible ranges.

Sources: the paper's "Experimental Results" section (A, r, R, T, L, V10, V20, M);
ISO 8778 for the reference state used by ISO 6358 (rho0, T0).

What a user must give has no default here: the geometry, the moving mass, the supply pressure
and the temperature (``RigGeometry.paper()`` is the paper's rig, by name). Only the physical
constants that are not the user's to give — atmospheric pressure, the heat capacity ratio and
the gas constant of air — have documented defaults (:data:`PHYSICAL_DEFAULTS`). Every value is
checked against a range wide enough for any real pneumatic rig (:data:`PLAUSIBLE`); a value
outside it is refused with the unit it was probably written in ("4.19 m^2 — is it in cm^2?").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from types import MappingProxyType
from typing import Any

from .errors import BundleError, ParameterError
from .parameters import check_keys, check_number

#: standard atmosphere [Pa]
P_ATM = 101_325.0
#: ISO 8778 reference density of air [kg/m^3]
RHO0 = 1.185
#: ISO 8778 reference temperature [K]
T0 = 293.15

#: Assumed supply pressure of the paper's rig [Pa absolute]: the paper gives none;
#: 6 bar gauge (7 bar absolute) is the FESTO rating condition of the MPYE's nominal flow.
PAPER_SUPPLY_PRESSURE = 7.0e5

#: every key of a rig, in the order of the bundle's ``rig`` section
RIG_KEYS = ("piston_area", "stroke", "dead_volume_1", "dead_volume_2", "moving_mass", "supply_pressure",
            "temperature", "atmospheric_pressure", "heat_capacity_ratio", "gas_constant")
#: the rig's identity: what one physical rig is, whatever it is run at (a bundle describes one)
IDENTITY_KEYS = ("piston_area", "stroke", "dead_volume_1", "dead_volume_2", "moving_mass",
                 "atmospheric_pressure", "heat_capacity_ratio", "gas_constant")
#: the rig's operating point: measured from the logs where logged (ps, T), else stated
CONDITION_KEYS = ("supply_pressure", "temperature")
#: physical constants that are not the user's to give: dry air (ISO 8778) at the standard atmosphere
PHYSICAL_DEFAULTS: Mapping[str, float] = MappingProxyType(
    {"atmospheric_pressure": P_ATM, "heat_capacity_ratio": 1.4, "gas_constant": 286.9})

UNITS: Mapping[str, str] = MappingProxyType({
    "piston_area": "m^2",
    "stroke": "m",
    "dead_volume_1": "m^3",
    "dead_volume_2": "m^3",
    "moving_mass": "kg",
    "supply_pressure": "Pa",
    "temperature": "K",
    "atmospheric_pressure": "Pa",
    "heat_capacity_ratio": "1",
    "gas_constant": "J/(kg K)",
})

#: what each key is, for messages that ask for it
DESCRIPTIONS: Mapping[str, str] = MappingProxyType({
    "piston_area": "the piston area A [m^2] (pi d^2 / 4 of the bore d; a 25 mm bore: 4.91e-4 m^2)",
    "stroke": "the stroke L [m] (the piston's travel between its end stops)",
    "dead_volume_1": "the dead volume V10 of chamber 1 [m^3] (its volume at y = 0, ports and tubing included)",
    "dead_volume_2": "the dead volume V20 of chamber 2 [m^3] (its volume at y = L, ports and tubing included)",
    "moving_mass": "the moving mass M [kg] (piston, carriage and payload: weigh them)",
    "supply_pressure": "the supply pressure ps [Pa absolute] (the regulator's setting + 1.013e5)",
    "temperature": "the air temperature T [K]",
    "atmospheric_pressure": "the atmospheric pressure p_atm [Pa]",
    "heat_capacity_ratio": "the heat capacity ratio r of the gas [-]",
    "gas_constant": "the specific gas constant R of the gas [J/(kg K)]",
})


@dataclass(frozen=True)
class PlausibleRange:
    """The range of one rig key that any real pneumatic rig falls in, and the units a value outside
    it was probably written in.

    lower, upper : the range [SI unit]; typical : a typical value [SI unit] (the unit hint names the
    conversion that comes closest to it); what : what the range is of, for the message;
    other_units : (unit name, factor, offset) with SI = value * factor + offset.
    """

    lower: float
    upper: float
    typical: float
    what: str
    other_units: tuple[tuple[str, float, float], ...] = ()

    def problem(self, value: float, unit: str) -> str | None:
        """Why ``value`` [unit] is not plausible, with the unit it was probably meant in; None if it is.

        Parameters
        ----------
        value : the value as given [SI unit]; unit : its SI unit, for the message

        Returns
        -------
        str or None : e.g. "4.19 m^2 is not plausible (a cylinder bore's area is 1e-06 ... 0.2 m^2); is it in
            cm^2? (4.19 cm^2 = 0.000419 m^2)"
        """
        if self.lower <= value <= self.upper:
            return None
        text = f"{value:g} {unit} is not plausible ({self.what} is {self.lower:g} ... {self.upper:g} {unit})"
        return f"{text}; {self.unit_hint(value, unit) or f'rig values are in SI units ({unit})'}"

    def unit_hint(self, value: float, unit: str) -> str | None:
        """The unit ``value`` was probably written in: of the conversions that land in the range, the one
        closest to :attr:`typical`.

        Parameters
        ----------
        value : the value as given; unit : its SI unit

        Returns
        -------
        str or None : "is it in cm^2? (4.19 cm^2 = 0.000419 m^2)", or None when no conversion fits
        """
        meant = [(abs(math.log(si / self.typical)), name, si) for name, factor, offset in self.other_units
                 if self.lower <= (si := value * factor + offset) <= self.upper]
        if not meant:
            return None
        _, name, si = min(meant)
        return f"is it in {name}? ({value:g} {name} = {si:.6g} {unit})"


_PRESSURE_UNITS = (("bar", 1e5, 0.0), ("kPa", 1e3, 0.0), ("MPa", 1e6, 0.0), ("hPa (mbar)", 1e2, 0.0),
                   ("psi", 6894.757, 0.0), ("mPa", 1e-3, 0.0))
_VOLUME_UNITS = (("cm^3", 1e-6, 0.0), ("mm^3", 1e-9, 0.0), ("L", 1e-3, 0.0))

#: plausible range of every rig key [SI units of :data:`UNITS`]: wide enough for any real pneumatic
#: rig (bores 1.1-500 mm, strokes 1 mm-10 m, carriages 10 g-2 t, supplies up to 25 bar absolute as the
#: log reader accepts, -50 to 100 degC)
PLAUSIBLE: Mapping[str, PlausibleRange] = MappingProxyType({
    "piston_area": PlausibleRange(1e-6, 0.2, 4.9e-4, "a cylinder bore's area",
                                  (("cm^2", 1e-4, 0.0), ("mm^2", 1e-6, 0.0), ("in^2", 6.4516e-4, 0.0))),
    "stroke": PlausibleRange(1e-3, 10.0, 0.5, "a pneumatic cylinder's stroke",
                             (("mm", 1e-3, 0.0), ("cm", 1e-2, 0.0), ("in", 0.0254, 0.0))),
    "dead_volume_1": PlausibleRange(1e-9, 1e-2, 3e-6, "a chamber's dead volume", _VOLUME_UNITS),
    "dead_volume_2": PlausibleRange(1e-9, 1e-2, 3e-6, "a chamber's dead volume", _VOLUME_UNITS),
    "moving_mass": PlausibleRange(0.01, 2000.0, 3.0, "a pneumatic axis' moving mass",
                                  (("g", 1e-3, 0.0), ("mg", 1e-6, 0.0), ("lb", 0.45359237, 0.0))),
    "supply_pressure": PlausibleRange(1.1e5, 2.5e6, 7e5, "an absolute supply pressure", _PRESSURE_UNITS),
    "temperature": PlausibleRange(223.15, 373.15, 293.15, "the air temperature of a rig",
                                  (("degC", 1.0, 273.15), ("degF", 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0))),
    "atmospheric_pressure": PlausibleRange(5e4, 1.1e5, P_ATM, "the atmospheric pressure from sea level to 5500 m",
                                           _PRESSURE_UNITS),
    "heat_capacity_ratio": PlausibleRange(1.0, 1.7, 1.4, "a gas's heat capacity ratio (air: 1.4)"),
    "gas_constant": PlausibleRange(100.0, 5000.0, 286.9, "a gas's specific gas constant (air: 286.9)",
                                   (("kJ/(kg K)", 1e3, 0.0),)),
})


def check_rig_value(key: str, value: Any, where: str, error: type[Exception] = ParameterError) -> float:
    """One rig value: a positive finite number [SI unit] in its plausible range (:data:`PLAUSIBLE`).

    Parameters
    ----------
    key : the rig key (one of :data:`RIG_KEYS`); value : the value found
    where : the key path for messages (``"rig file rig.toml: [rig] piston_area"``)
    error : the exception class (an InputError subclass)

    Returns
    -------
    float : the value

    Raises
    ------
    ParameterError (or ``error``) : not a positive finite number, or implausible (the unit it was
        probably written in named).
    """
    x = check_number(where, value, UNITS[key], lower=0.0, lower_open=True, error=error)
    problem = PLAUSIBLE[key].problem(x, UNITS[key])
    if problem:
        raise error(f"{where}: {problem}")
    return x


def check_rig_values(data: Mapping[str, Any], where: str, error: type[Exception] = BundleError,
                     *, prefix: str | None = None) -> dict[str, float]:
    """Check a (possibly partial) rig mapping: known keys only, each value plausible.

    Parameters
    ----------
    data : key -> value [SI units of :data:`UNITS`]
    where : the object's key path for messages (``"rig"``, ``"rig file rig.toml: [rig]"``)
    error : the exception class
    prefix : how a key is named after ``where`` (default ``"{where}.{key}"``; ``"{where} {key}"``
        for a TOML table)

    Returns
    -------
    dict : the values as floats, in :data:`RIG_KEYS` order

    Raises
    ------
    BundleError (or ``error``) : an unknown key (the closest valid one named), a bad or implausible
        value, a supply at or below the atmospheric pressure, a heat capacity ratio below 1.
    """
    if not isinstance(data, Mapping):
        raise error(f"{where}: expected a table of rig values, found {type(data).__name__}")
    check_keys(data, RIG_KEYS, where, error=error)
    name = prefix or "{where}.{key}"
    pa = check_rig_value("atmospheric_pressure", data["atmospheric_pressure"],
                         name.format(where=where, key="atmospheric_pressure"), error) \
        if "atmospheric_pressure" in data else P_ATM
    if "supply_pressure" in data:
        ps = check_number(name.format(where=where, key="supply_pressure"), data["supply_pressure"], "Pa", lower=0.0,
                          lower_open=True, error=error)
        if ps <= pa:  # a gauge pressure, or one in bar: say so before the range
            hint = PLAUSIBLE["supply_pressure"].unit_hint(ps, "Pa")
            raise error(f"{name.format(where=where, key='supply_pressure')}: expected an absolute pressure above "
                        f"atmospheric ({pa:g} Pa), found {ps:g} Pa" + (f"; {hint}" if hint else ""))
    return {key: check_rig_value(key, data[key], name.format(where=where, key=key), error)
            for key in RIG_KEYS if key in data}


def complete_rig_values(values: Mapping[str, float], where: str,
                        error: type[Exception] = BundleError) -> dict[str, float]:
    """Every key of a rig: ``values`` and the :data:`PHYSICAL_DEFAULTS` for constants it lacks.

    Parameters
    ----------
    values : checked rig values (:func:`check_rig_values`)
    where : what they came from, for the message (``"rig"``)
    error : the exception class

    Returns
    -------
    dict : every key of :data:`RIG_KEYS`

    Raises
    ------
    BundleError (or ``error``) : the first missing key a user must give, named with what it is (and
        the other missing keys).
    """
    missing = [key for key in RIG_KEYS if key not in values and key not in PHYSICAL_DEFAULTS]
    if missing:
        more = f" (and {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise error(f"{where}: missing key {missing[0]!r}{more}: {DESCRIPTIONS[missing[0]]}; a rig states every "
                    f"value but the gas constants (none is filled in)")
    return {key: values[key] if key in values else PHYSICAL_DEFAULTS[key] for key in RIG_KEYS}


@dataclass(frozen=True)
class RigGeometry:
    """Cylinder geometry, load, operating point and gas of a rig (SI units).

    piston_area : A [m^2]; stroke : L [m]; dead_volume_1/2 : V10, V20 [m^3];
    moving_mass : M [kg]; supply_pressure : ps [Pa absolute]; temperature : T [K];
    atmospheric_pressure : p_atm [Pa]; heat_capacity_ratio : r [-]; gas_constant : R [J/(kg K)].

    The first seven are the user's to give (no defaults; :meth:`paper` is the paper's rig); the
    three constants default to dry air at the standard atmosphere (:data:`PHYSICAL_DEFAULTS`).
    Every value must be plausible (:data:`PLAUSIBLE`) and the supply above atmospheric.
    """

    piston_area: float
    stroke: float
    dead_volume_1: float
    dead_volume_2: float
    moving_mass: float
    supply_pressure: float
    temperature: float
    atmospheric_pressure: float = PHYSICAL_DEFAULTS["atmospheric_pressure"]
    heat_capacity_ratio: float = PHYSICAL_DEFAULTS["heat_capacity_ratio"]
    gas_constant: float = PHYSICAL_DEFAULTS["gas_constant"]

    def __post_init__(self) -> None:
        values = check_rig_values({f.name: getattr(self, f.name) for f in fields(self)}, "rig", ParameterError)
        for key, value in values.items():
            object.__setattr__(self, key, value)

    @classmethod
    def paper(cls) -> RigGeometry:
        """The DGPL-25 / MPYE rig of the paper, with the assumed 7 bar absolute supply.

        Returns
        -------
        RigGeometry : A = 4.19e-4 m^2, L = 1 m, V10 = 1.96e-6 m^3, V20 = 4.91e-6 m^3, M = 2.9 kg,
            ps = 7e5 Pa, T = 293.15 K, r = 1.4, R = 286.9 J/(kg K)
        """
        return cls(piston_area=4.19e-4, stroke=1.0, dead_volume_1=1.96e-6, dead_volume_2=4.91e-6, moving_mass=2.9,
                   supply_pressure=PAPER_SUPPLY_PRESSURE, temperature=T0)

    def replace(self, **changes: Any) -> RigGeometry:
        """A copy with some values changed (checked like a new one).

        Parameters
        ----------
        **changes : field -> new value [SI units of :attr:`units`]

        Returns
        -------
        RigGeometry
        """
        return replace(self, **changes)

    @property
    def units(self) -> dict[str, str]:
        """The unit of each field, by name (``{"piston_area": "m^2", ...}``)."""
        return dict(UNITS)

    def volumes(self, y: Any) -> tuple[Any, Any]:
        """Chamber volumes V1 = A y + V10, V2 = A (L - y) + V20 [m^3] (paper, below eq. 1 and eq. 3).

        Parameters
        ----------
        y : piston position [m], 0 at the chamber-1 end (scalar or array)

        Returns
        -------
        tuple : (V1, V2) [m^3]
        """
        return (
            self.piston_area * y + self.dead_volume_1,
            self.piston_area * (self.stroke - y) + self.dead_volume_2,
        )

    def to_dict(self) -> dict[str, float]:
        """The bundle's ``rig`` section.

        Returns
        -------
        dict : every field by name [SI units of :attr:`units`]
        """
        return asdict(self)

    def identity_difference(self, other: RigGeometry, rel_tol: float = 1e-9) -> tuple[str, float, float] | None:
        """The first identity key (:data:`IDENTITY_KEYS`: geometry, mass, gas constants) in which two
        rigs differ; the operating point (supply, temperature) is not compared.

        Parameters
        ----------
        other : the other rig; rel_tol : relative tolerance (JSON round trips are exact)

        Returns
        -------
        (key, this value, other value) or None when they are one rig
        """
        for key in IDENTITY_KEYS:
            a, b = getattr(self, key), getattr(other, key)
            if not math.isclose(a, b, rel_tol=rel_tol, abs_tol=0.0):
                return key, a, b
        return None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "rig") -> RigGeometry:
        """Build from a mapping that gives every key a user must give (the constants may be absent).

        Parameters
        ----------
        data : key -> value [SI units of :attr:`units`]
        where : the key path for messages (``"rig"``)

        Returns
        -------
        RigGeometry

        Raises
        ------
        BundleError : an unknown key (the closest valid one named), a missing key (named, with what it
            is), a value that is not a positive finite number or not plausible (the unit it was probably
            written in named), a supply at or below atmospheric.
        """
        values = check_rig_values(data, where, BundleError)
        return cls(**complete_rig_values(values, where, BundleError))
