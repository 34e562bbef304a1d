"""``identify valve``: the valve mass-flow maps from clamped-piston logs.

:func:`identify_valve` returns a :class:`ValveFit` (the fitted ValveModel, both families'
statistics, the fit record, the segments, ``to_pandas()`` of the points, ``summary()``);
:func:`write_valve` writes its section (``write_valve_bundle``: the same). Modules: segments (clamp, steps, noise), flow
(Savitzky-Golay dp/dt, q = V/(r R T) dp/dt), data (logs -> points), perondi / iso (per-path fits),
families (both families through the fitting adapter), separability, report, plots, command.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .data import Settings, ValveWarning  # noqa: F401
    from .pipeline import ValveFit, identify_valve, write_valve, write_valve_bundle  # noqa: F401
    from .segments import ValveDataError  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "ValveFit": ".pipeline",
    "identify_valve": ".pipeline",
    "write_valve": ".pipeline",
    "write_valve_bundle": ".pipeline",
    "Settings": ".data",
    "ValveWarning": ".data",
    "ValveDataError": ".segments",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
