"""Log reading, identification pipelines and the ``identify`` command.

Log reading (:mod:`servopneu.identify.logs`): :func:`read_logs` / :func:`read_log_set` turn
MCAP rig logs into SI frames on one time base, :func:`load_rig_file` reads a rig file,
:func:`inspect_logs` says what is in logs and how their signals map, :func:`resolve_rig` gives the rig every
command uses (rig file, logged signals, existing bundle).

The public names are loaded on first use (module ``__getattr__``), so that ``import
servopneu.identify`` and ``identify --help`` stay fast: reading a log needs pandas and the
plant, which the command's help does not.
"""

from __future__ import annotations

from types import MappingProxyType

from servopneu._lazy import lazy_namespace

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "LogError": ".logs.errors", "LogWarning": ".logs.errors", "RigFileError": ".logs.errors",
    "inspect_logs": ".logs.inspection",
    "read_log": ".logs.reader", "read_log_set": ".logs.reader", "read_logs": ".logs.reader",
    "REQUIRED_SIGNALS": ".logs.rigfile", "SIGNAL_NAMES": ".logs.rigfile", "ControllerSettings": ".logs.rigfile",
    "RigFile": ".logs.rigfile", "SignalSpec": ".logs.rigfile", "load_rig_file": ".logs.rigfile",
    "ResolvedRig": ".logs.rig_resolution", "resolve_rig": ".logs.rig_resolution",
    "load_logs": ".logs.provenance",
    # the pipelines and their results (PipelineResult: summary, to_pandas, to_dict, write)
    "PipelineResult": ".results",
    "identify_valve": ".valve.pipeline", "write_valve": ".valve.pipeline", "ValveFit": ".valve.pipeline",
    "identify_friction": ".friction.pipeline", "write_friction": ".friction.result", "FrictionFit": ".friction.result",
    "validate_bundle": ".validate.core", "Validation": ".validate.core",
    "run_batch": ".batch.run", "BatchResult": ".batch.run",
    "run_demo": ".demo", "DemoResult": ".demo",
    "make_plan": ".plan", "write_plan": ".plan",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
