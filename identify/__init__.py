"""Log reading, signal processing, identification pipelines and the ``identify`` command.

Log reading (this part): :func:`read_logs` / :func:`read_log_set` turn MCAP rig logs into
SI frames on one time base, :func:`load_rig_file` reads a rig file, :func:`inspect_logs`
says what is in logs and how their signals map.
"""

from .errors import LogError, LogWarning, RigFileError
from .inspect import inspect_logs
from .logs import read_log, read_log_set, read_logs
from .rigfile import (
    REQUIRED_SIGNALS,
    SIGNAL_NAMES,
    ControllerSettings,
    RigFile,
    SignalSpec,
    load_rig_file,
)

__all__ = [
    "LogError", "LogWarning", "RigFileError", "inspect_logs", "read_log", "read_log_set", "read_logs",
    "REQUIRED_SIGNALS", "SIGNAL_NAMES", "ControllerSettings", "RigFile", "SignalSpec", "load_rig_file",
]
