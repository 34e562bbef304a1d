"""LuGre friction (paper eqs 7-9; Canudas de Wit et al. 1995).

The model functions are plain array expressions, so the same source serves
NumPy callers and is compiled by numba for the simulator's hot loop
(``plant/_kernels.py``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import BundleError, StabilityWarning
from .fitrecord import fit_section
from .parameters import Parameter, check_keys, check_number


def stribeck(v, Fc, Fs, vs):
    """Steady-state bristle function g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2) [N] (paper eq. 9).

    Parameters
    ----------
    v : sliding velocity [m/s] (scalar or array)
    Fc : Coulomb force [N]
    Fs : static force [N]
    vs : Stribeck velocity [m/s]

    Returns
    -------
    g(v) [N], shaped like v
    """
    return Fc + (Fs - Fc) * np.exp(-((v / vs) ** 2))


def bristle_rate(z, v, sigma0, g):
    """``dz/dt = v - sigma0 |v| z / g(v)`` [m/s] (paper eq. 8).

    Parameters
    ----------
    z : bristle deflection [m]
    v : velocity [m/s]
    sigma0 : bristle stiffness [N/m]
    g : g(v) [N] (:func:`stribeck`)

    Returns
    -------
    dz/dt [m/s]
    """
    return v - sigma0 * np.abs(v) * z / g


def bristle_update(z, v, h, sigma0, g):
    """Exact z after time h at constant velocity v [m] (docs/explanation/models.md#lugre-friction-eqs-79).

    ``z(h) = z_ss + (z - z_ss) exp(-sigma0 |v| h / g)``, ``z_ss = sign(v) g / sigma0``.
    Written with expm1 so that v -> 0 reduces smoothly to z + v h without a branch.

    Parameters
    ----------
    z : deflection at the start [m]
    v : velocity [m/s], held over the step
    h : time step [s]
    sigma0 : bristle stiffness [N/m]
    g : g(v) [N]

    Returns
    -------
    z(h) [m]
    """
    z_ss = np.sign(v) * g / sigma0
    return z + (z_ss - z) * (-np.expm1(-sigma0 * np.abs(v) * h / g))


def friction_force(z, dz, v, sigma0, sigma1, sigma2):
    """F_a = sigma0 z + sigma1 dz/dt + sigma2 v [N] (paper eq. 7).

    Parameters
    ----------
    z : bristle deflection [m]
    dz : dz/dt [m/s] (:func:`bristle_rate`)
    v : velocity [m/s]
    sigma0 : bristle stiffness [N/m]
    sigma1 : bristle damping [N s/m]
    sigma2 : viscous coefficient [N s/m]

    Returns
    -------
    F_a [N]
    """
    return sigma0 * z + sigma1 * dz + sigma2 * v


def steady_state_friction(v, Fc, Fs, vs, sigma2):
    """F_ss(v) = g(v) sign(v) + sigma2 v [N], the constant-velocity friction map (docs/explanation/models.md#lugre-friction-eqs-79).

    Parameters
    ----------
    v : velocity [m/s]
    Fc, Fs : Coulomb and static force [N]
    vs : Stribeck velocity [m/s]
    sigma2 : viscous coefficient [N s/m]

    Returns
    -------
    F_ss [N], shaped like v (0 at v = 0)
    """
    return stribeck(v, Fc, Fs, vs) * np.sign(v) + sigma2 * v


def constant_velocity_transient(t, v, z0, sigma0, Fc, Fs, vs):
    """Closed-form z(t) [m] at constant velocity v from z(0) = z0 (docs/explanation/models.md#lugre-friction-eqs-79).

    Parameters
    ----------
    t : time [s] (scalar or array)
    v : constant velocity [m/s]
    z0 : initial deflection [m]
    sigma0 : bristle stiffness [N/m]
    Fc, Fs : Coulomb and static force [N]
    vs : Stribeck velocity [m/s]

    Returns
    -------
    z(t) [m]
    """
    g = stribeck(v, Fc, Fs, vs)
    z_ss = np.sign(v) * g / sigma0
    return z_ss + (z0 - z_ss) * np.exp(-sigma0 * np.abs(v) * np.asarray(t) / g)


#: the six LuGre parameters (eqs 7-9) in their bundle order, with their SI units
UNITS: Mapping[str, str] = MappingProxyType(
    {"sigma0": "N/m", "sigma1": "N s/m", "sigma2": "N s/m", "Fc": "N", "Fs": "N", "vs": "m/s"})


@dataclass(frozen=True)
class LuGre:
    """LuGre friction parameters (paper eqs 7-9), validated on construction.

    sigma0 : bristle stiffness [N/m]; sigma1 : bristle damping [N s/m];
    sigma2 : viscous coefficient [N s/m]; Fc : Coulomb force [N]; Fs : static force [N];
    vs : Stribeck velocity [m/s]; stderr : standard errors of fitted values, by name.
    """

    sigma0: float
    sigma1: float
    sigma2: float
    Fc: float
    Fs: float
    vs: float
    stderr: Mapping[str, float] = field(default_factory=dict, compare=False)
    fit: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in UNITS:
            # damping may be zero (a model without it); stiffness, forces and vs must be positive
            value = check_number(f"friction.parameters.{name}", getattr(self, name), UNITS[name], lower=0.0,
                                 lower_open=name not in ("sigma1", "sigma2"), error=BundleError)
            object.__setattr__(self, name, value)
        if self.Fs < self.Fc:
            raise BundleError(
                f"friction.parameters.Fs: expected Fs >= Fc ({self.Fc:g} N), found {self.Fs:g} N"
            )
        unknown = set(self.stderr) - set(UNITS)
        if unknown:
            raise BundleError(f"friction stderr: unknown parameter {sorted(unknown)[0]!r}")

    @classmethod
    def paper(cls) -> LuGre:
        """The DGPL-25 values of the paper's Experimental Results.

        Returns
        -------
        LuGre : sigma0 = 4500 N/m, sigma1 = 93.13 N s/m, sigma2 = 89.86 N s/m, Fc = 32.9 N,
            Fs = 38.5 N, vs = 0.02 m/s
        """
        return cls(sigma0=4500.0, sigma1=93.13, sigma2=89.86, Fc=32.9, Fs=38.5, vs=0.02)

    @classmethod
    def canudas1995(cls) -> LuGre:
        """The benchmark set of Canudas de Wit et al. (1995), IEEE TAC 40(3) (unit mass).

        Returns
        -------
        LuGre : sigma0 = 1e5 N/m, sigma1 = sqrt(1e5) N s/m, sigma2 = 0.4 N s/m, Fc = 1 N,
            Fs = 1.5 N, vs = 1e-3 m/s
        """
        return cls(sigma0=1e5, sigma1=math.sqrt(1e5), sigma2=0.4, Fc=1.0, Fs=1.5, vs=1e-3)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names in the kernels' order: sigma0, sigma1, sigma2, Fc, Fs, vs."""
        return tuple(UNITS)

    def as_array(self) -> np.ndarray:
        """The parameters as the simulator kernels take them.

        Returns
        -------
        numpy.ndarray : [sigma0, sigma1, sigma2, Fc, Fs, vs] (float64; N/m, N s/m, N s/m, N, N, m/s)
        """
        return np.array([self.sigma0, self.sigma1, self.sigma2, self.Fc, self.Fs, self.vs])

    def g(self, v):
        """g(v) [N] (eq. 9) at velocity v [m/s]; see :func:`stribeck`.

        Parameters
        ----------
        v : velocity [m/s]

        Returns
        -------
        g(v) [N], shaped like v
        """
        return stribeck(v, self.Fc, self.Fs, self.vs)

    def steady_state(self, v):
        """F_ss(v) [N] at constant velocity v [m/s]; see :func:`steady_state_friction`.

        Parameters
        ----------
        v : velocity [m/s]

        Returns
        -------
        F_ss [N], shaped like v (0 at v = 0)
        """
        return steady_state_friction(v, self.Fc, self.Fs, self.vs, self.sigma2)

    def is_passive(self) -> bool:
        """Whether the model is passive with constant sigma1: sigma2 > sigma1 (Fs - Fc) / Fc
        (Astrom & Canudas de Wit 2008).

        Returns
        -------
        bool
        """
        return self.sigma2 > self.sigma1 * (self.Fs - self.Fc) / self.Fc

    def warn_if_not_passive(self) -> None:
        """Warn when :meth:`is_passive` is False.

        Warns
        -----
        StabilityWarning : naming sigma2 and the bound sigma1 (Fs - Fc)/Fc it should exceed.
        """
        if not self.is_passive():
            warnings.warn(
                f"LuGre parameters are not passive: sigma2 = {self.sigma2:g} N s/m, expected > "
                f"sigma1 (Fs - Fc)/Fc = {self.sigma1 * (self.Fs - self.Fc) / self.Fc:g} N s/m "
                "(Astrom & Canudas de Wit 2008)",
                StabilityWarning,
                stacklevel=2,
            )

    def parameters(self) -> dict[str, Parameter]:
        """The parameters as :class:`Parameter` objects (value, unit, stderr), by name.

        Returns
        -------
        dict : name -> :class:`Parameter`
        """
        return {
            name: Parameter(name, getattr(self, name), UNITS[name], stderr=self.stderr.get(name))
            for name in UNITS
        }

    def to_dict(self) -> dict[str, Any]:
        """The bundle's ``friction`` section.

        Returns
        -------
        dict : ``{"model": "lugre", "parameters": {name: {value, stderr, unit}}, "fit": {...}}`` (``fit`` a
            :class:`~servopneu.plant.FitRecord` dict or a free-form note)
        """
        return {
            "model": "lugre",
            "parameters": {name: p.to_dict() for name, p in self.parameters().items()},
            "fit": dict(self.fit),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "friction") -> LuGre:
        """Read the bundle's ``friction`` section.

        Parameters
        ----------
        data : the section
        where : its key path, for messages

        Returns
        -------
        LuGre

        Raises
        ------
        BundleError : an unknown or missing key, a unit that differs, an inadmissible value (named),
            an invalid fit record.
        """
        if not isinstance(data, Mapping):
            raise BundleError(f"{where}: expected an object, found {type(data).__name__}")
        check_keys(data, ("model", "parameters", "fit"), where)
        model = data.get("model")
        if model != "lugre":
            raise BundleError(f"{where}.model: expected 'lugre', found {model!r}")
        params = data.get("parameters")
        if not isinstance(params, Mapping):
            raise BundleError(f"{where}.parameters: expected an object with {list(UNITS)}, found {params!r}")
        check_keys(params, UNITS, f"{where}.parameters", error=BundleError)
        values: dict[str, float] = {}
        stderr: dict[str, float] = {}
        for name, unit in UNITS.items():
            if name not in params:
                raise BundleError(f"{where}.parameters.{name}: missing")
            try:
                p = Parameter.from_dict(f"{where}.parameters.{name}", params[name], unit)
            except ValueError as exc:
                raise BundleError(str(exc)) from None
            values[name] = p.value
            if p.stderr is not None:
                stderr[name] = p.stderr
        return cls(**values, stderr=stderr, fit=fit_section(data, where))

