"""``identify plan``: the experiments to run on a real rig, sized from its rig file.

:func:`make_plan` (rig file -> :class:`Plan`: valve steps, motion ramps, presliding sines, the paper's
tracking references, each a :class:`PlannedRun`), :func:`write_plan` (CSV + MCAP per run and
``plan.md``), :func:`rehearse` (run a plan on a synthetic rig and record it as ROS 2 logs, to check
that the plan identifies the rig). Modules: settings, valve (holds from chamber time constants),
motion (references), plan, write, rehearsal, command.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

__all__ = ["Plan", "PlanError", "PlanSettings", "PlannedRun", "make_plan", "rehearse", "write_plan"]

_WHERE = MappingProxyType({"make_plan": "plan", "Plan": "plan", "PlannedRun": "plan", "write_plan": "write",
                           "rehearse": "rehearsal", "PlanSettings": "settings", "PlanError": "settings"})


def __getattr__(name: str) -> Any:
    # lazy, like identify.valve: the ``identify`` command imports this package to build its parser
    if name in _WHERE:
        from importlib import import_module

        return getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
