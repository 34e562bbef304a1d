"""The physics of a servopneumatic rig and the parameters it needs.

Rig geometry (:class:`RigGeometry`), valve mass-flow models (:class:`PerondiGuenther`,
:class:`ISO6358Valve`), LuGre friction (:class:`LuGre`, eqs 7-9), chamber and piston
dynamics (eqs 4-6) in the simulator (:func:`simulate`, :func:`simulate_mechanics`),
and the parameter :class:`Bundle`.
"""

from .bundle import FORMAT, Bundle
from .bundle_section import write_bundle_section
from .files import atomic_write, atomic_write_text, sha256_file
from .fitrecord import FitRecord
from .chambers import pressure_rates
from .errors import (
    AccuracyWarning,
    BundleError,
    InputError,
    MissingSectionError,
    ParameterError,
    ServopneuError,
    StabilityWarning,
)
from .friction import (
    LuGre,
    bristle_rate,
    bristle_update,
    constant_velocity_transient,
    friction_force,
    steady_state_friction,
    stribeck,
)
from .parameters import Bounds, Parameter
from .rig import P_ATM, RHO0, T0, RigGeometry
from .simulate import DEFAULT_MAX_STEP, simulate, simulate_mechanics
from .valve import ISO6358Valve, Opening, PerondiGuenther, ValveModel, sonic_conductance_from_nominal_flow

__all__ = [
    "FORMAT", "Bundle", "write_bundle_section", "atomic_write", "atomic_write_text", "sha256_file", "FitRecord",
    "pressure_rates", "AccuracyWarning", "BundleError", "InputError", "MissingSectionError", "ParameterError",
    "ServopneuError", "StabilityWarning",
    "LuGre", "bristle_rate", "bristle_update", "constant_velocity_transient", "friction_force",
    "steady_state_friction", "stribeck", "Bounds", "Parameter", "P_ATM", "RHO0", "T0", "RigGeometry",
    "DEFAULT_MAX_STEP", "simulate", "simulate_mechanics",
    "ISO6358Valve", "Opening", "PerondiGuenther", "ValveModel", "sonic_conductance_from_nominal_flow",
]
