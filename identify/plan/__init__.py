"""``identify plan``: the experiments to run on a real rig, sized from its rig file.

:func:`make_plan` (rig file -> :class:`Plan`: valve steps, motion ramps, presliding sines, the paper's
tracking references, each a :class:`PlannedRun`), :func:`write_plan` (CSV + MCAP per run and
``plan.md``). Modules: settings, valve (holds from chamber time constants), motion (references), plan,
write, float64mcap (the command files' writer), command.

:func:`rehearse` (run a plan on a synthetic rig and record it as ROS 2 logs, to check that the plan
identifies the rig) runs on synthetic data and lives in :mod:`servopneu.datasets.rehearsal`; it is
importable here too, and loads from there on first use.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .plan import Plan, PlannedRun, make_plan  # noqa: F401
    from .settings import PlanError, PlanSettings  # noqa: F401
    from .write import write_plan  # noqa: F401

# public name -> module (relative to this package, or absolute) that defines it
_LAZY = MappingProxyType({
    "Plan": ".plan",
    "PlannedRun": ".plan",
    "make_plan": ".plan",
    "PlanError": ".settings",
    "PlanSettings": ".settings",
    "write_plan": ".write",
    "rehearse": "servopneu.datasets.rehearsal",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
