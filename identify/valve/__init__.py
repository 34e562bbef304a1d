"""``identify valve``: the valve mass-flow maps from clamped-piston logs.

:func:`identify_valve` returns a :class:`ValveFit` (the fitted ValveModel, both families'
statistics, the fit record, the segments, ``to_pandas()`` of the points, ``summary()``);
:func:`write_valve` writes its section (``write_valve_bundle``: the same). Modules: segments (clamp, steps, noise), flow
(Savitzky-Golay dp/dt, q = V/(r R T) dp/dt), data (logs -> points), perondi / iso (per-path fits),
families (both families through the fitting adapter), separability, report, plots, command.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

__all__ = ["Settings", "ValveDataError", "ValveFit", "ValveWarning", "identify_valve", "write_valve",
           "write_valve_bundle"]

_WHERE = MappingProxyType({"identify_valve": "pipeline", "write_valve": "pipeline", "write_valve_bundle": "pipeline",
          "ValveFit": "pipeline",
          "Settings": "data", "ValveWarning": "data", "ValveDataError": "segments"})


def __getattr__(name: str) -> Any:
    # lazy: the ``identify`` command imports this package to build its parser; numpy/scipy/pandas
    # load only when a valve fit runs
    if name in _WHERE:
        from importlib import import_module

        return getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
