"""Rig geometry and gas constants of the paper's test rig.

Sources: the paper's "Experimental Results" section (A, r, R, T, L, V10, V20, M);
ISO 8778 for the reference state used by ISO 6358 (rho0, T0).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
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

_UNITS = {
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
}


@dataclass(frozen=True)
class RigGeometry:
    """Cylinder geometry, load and gas of a rig (SI units).

    piston_area : A [m^2]; stroke : L [m]; dead_volume_1/2 : V10, V20 [m^3];
    moving_mass : M [kg]; supply_pressure : ps [Pa absolute]; temperature : T [K];
    atmospheric_pressure : p_atm [Pa]; heat_capacity_ratio : r [-]; gas_constant : R [J/(kg K)].
    """

    piston_area: float = 4.19e-4
    stroke: float = 1.0
    dead_volume_1: float = 1.96e-6
    dead_volume_2: float = 4.91e-6
    moving_mass: float = 2.9
    supply_pressure: float = PAPER_SUPPLY_PRESSURE
    temperature: float = 293.15
    atmospheric_pressure: float = P_ATM
    heat_capacity_ratio: float = 1.4
    gas_constant: float = 286.9

    def __post_init__(self) -> None:
        for f in fields(self):
            value = check_number(f"rig.{f.name}", getattr(self, f.name), _UNITS[f.name], lower=0.0, lower_open=True,
                                 error=ParameterError)
            object.__setattr__(self, f.name, value)
        if self.supply_pressure <= self.atmospheric_pressure:
            raise BundleError(
                f"rig.supply_pressure: expected an absolute pressure above atmospheric "
                f"({self.atmospheric_pressure:g} Pa), found {self.supply_pressure:g} Pa"
            )
        if self.heat_capacity_ratio < 1.0:
            raise BundleError(f"rig.heat_capacity_ratio: expected >= 1, found {self.heat_capacity_ratio:g}")

    @classmethod
    def paper(cls) -> RigGeometry:
        """The DGPL-25 / MPYE rig of the paper, with the assumed 7 bar absolute supply.

        Returns
        -------
        RigGeometry : A = 4.19e-4 m^2, L = 1 m, V10 = 1.96e-6 m^3, V20 = 4.91e-6 m^3, M = 2.9 kg,
            ps = 7e5 Pa, T = 293.15 K, r = 1.4, R = 286.9 J/(kg K)
        """
        return cls()

    @property
    def units(self) -> dict[str, str]:
        """The unit of each field, by name (``{"piston_area": "m^2", ...}``)."""
        return dict(_UNITS)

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

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "rig") -> RigGeometry:
        """Build from a mapping; missing keys fall back to the paper's rig, unknown keys are an error.

        Parameters
        ----------
        data : key -> value [SI units of :attr:`units`]
        where : the key path for messages (``"rig"``)

        Returns
        -------
        RigGeometry

        Raises
        ------
        BundleError : an unknown key (the closest valid one named), a value that is not a positive
            finite number, a supply at or below atmospheric.
        """
        if not isinstance(data, Mapping):
            raise BundleError(f"{where}: expected an object, found {type(data).__name__}")
        check_keys(data, [f.name for f in fields(cls)], where, error=BundleError)
        for key, value in data.items():
            check_number(f"{where}.{key}", value, _UNITS[key], lower=0.0, lower_open=True, error=BundleError)
        try:
            return cls(**dict(data))
        except BundleError:
            raise
        except ValueError as exc:  # ParameterError from a field check
            raise BundleError(f"{where}: {exc}") from None
