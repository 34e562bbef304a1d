"""Log I/O: MCAP rig logs in, SI frames on one time base out.

The data flow, one module per step:

- :mod:`.container` reads an MCAP file's records and messages in bulk (collecting damage;
  :mod:`.compression` decodes its chunks);
  :mod:`.summary` reads what is in a file from its summary section, :mod:`.summary_check`
  checks that summary against itself before it is trusted;
- :mod:`.rigfile` reads the rig file (geometry, where each signal lives, the controller);
  :mod:`.fieldpath` resolves field paths such as ``position.data`` in decoded messages;
- :mod:`.decode` decodes a signal's field of every message (fast paths for known layouts);
- :mod:`.signal_checks` checks time stamps, finiteness and the plausibility of units;
- :mod:`.align` puts every signal on one time base;
- :mod:`.sources` names what a LOGS argument is: an MCAP file, a ROS 1 bag (:mod:`.rosbag1`),
  a ROS 2 bag folder (its splits joined into one log: :mod:`.bagfiles` reads its metadata.yaml,
  :mod:`.rosbag_sqlite` its SQLite3 splits), or a folder of such logs;
- :mod:`.reader` does all of it for a log (:func:`read_logs`); :mod:`.inspection` reports
  what is in logs and how their signals map (``identify inspect``).

Errors are :class:`LogError` / :class:`RigFileError` (bad input: exit status 2 in the command).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .errors import LogError, LogWarning, RigFileError  # noqa: F401
    from .inspection import Report, inspect_log, inspect_logs  # noqa: F401
    from .reader import read_log, read_log_set, read_logs  # noqa: F401
    from .rigfile import REQUIRED_SIGNALS, SIGNAL_NAMES, ControllerSettings, RigFile, SignalSpec, load_rig_file  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "LogError": ".errors",
    "LogWarning": ".errors",
    "RigFileError": ".errors",
    "Report": ".inspection",
    "inspect_log": ".inspection",
    "inspect_logs": ".inspection",
    "read_log": ".reader",
    "read_log_set": ".reader",
    "read_logs": ".reader",
    "REQUIRED_SIGNALS": ".rigfile",
    "SIGNAL_NAMES": ".rigfile",
    "ControllerSettings": ".rigfile",
    "RigFile": ".rigfile",
    "SignalSpec": ".rigfile",
    "load_rig_file": ".rigfile",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
