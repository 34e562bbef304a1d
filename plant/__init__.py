"""The physics of a servopneumatic rig and the parameters it needs.

Rig geometry (:class:`RigGeometry`), valve mass-flow models (:class:`PerondiGuenther`,
:class:`ISO6358Valve`), LuGre friction (:class:`LuGre`, eqs 7-9), chamber and piston
dynamics (eqs 4-6) in the simulator (:func:`simulate`, :func:`simulate_mechanics`),
and the parameter :class:`Bundle`.

The public names are loaded on first use (module ``__getattr__``, PEP 562): importing one light
part (errors, geometry, parameters) does not compile the simulator's numba kernels.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .bundle import FORMAT, Bundle  # noqa: F401
    from .bundle_section import write_bundle_section  # noqa: F401
    from .chambers import pressure_rates  # noqa: F401
    from .errors import (  # noqa: F401
        AccuracyWarning,
        BundleError,
        InputError,
        MissingSectionError,
        ParameterError,
        ServopneuError,
        StabilityWarning,
    )
    from .files import atomic_write, atomic_write_text, sha256_file  # noqa: F401
    from .fitrecord import FitRecord  # noqa: F401
    from .friction import (  # noqa: F401
        LuGre,
        bristle_rate,
        bristle_update,
        constant_velocity_transient,
        friction_force,
        steady_state_friction,
        stribeck,
    )
    from .json_values import json_ready  # noqa: F401
    from .parameters import Bounds, Parameter  # noqa: F401
    from .rig import P_ATM, RHO0, T0, RigGeometry  # noqa: F401
    from .simulator import DEFAULT_MAX_STEP, simulate, simulate_mechanics  # noqa: F401
    from .valve import ISO6358Valve, Opening, PerondiGuenther, ValveModel  # noqa: F401
    from .valve_flow import sonic_conductance_from_nominal_flow  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "FORMAT": ".bundle",
    "Bundle": ".bundle",
    "write_bundle_section": ".bundle_section",
    "atomic_write": ".files",
    "atomic_write_text": ".files",
    "sha256_file": ".files",
    "FitRecord": ".fitrecord",
    "json_ready": ".json_values",
    "pressure_rates": ".chambers",
    "AccuracyWarning": ".errors",
    "BundleError": ".errors",
    "InputError": ".errors",
    "MissingSectionError": ".errors",
    "ParameterError": ".errors",
    "ServopneuError": ".errors",
    "StabilityWarning": ".errors",
    "LuGre": ".friction",
    "bristle_rate": ".friction",
    "bristle_update": ".friction",
    "constant_velocity_transient": ".friction",
    "friction_force": ".friction",
    "steady_state_friction": ".friction",
    "stribeck": ".friction",
    "Bounds": ".parameters",
    "Parameter": ".parameters",
    "P_ATM": ".rig",
    "RHO0": ".rig",
    "T0": ".rig",
    "RigGeometry": ".rig",
    "DEFAULT_MAX_STEP": ".simulator",
    "simulate": ".simulator",
    "simulate_mechanics": ".simulator",
    "ISO6358Valve": ".valve",
    "Opening": ".valve",
    "PerondiGuenther": ".valve",
    "ValveModel": ".valve",
    "sonic_conductance_from_nominal_flow": ".valve_flow",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
