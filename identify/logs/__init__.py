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

from .errors import LogError, LogWarning, RigFileError
from .inspection import Report, inspect_log, inspect_logs
from .reader import read_log, read_log_set, read_logs
from .rigfile import REQUIRED_SIGNALS, SIGNAL_NAMES, ControllerSettings, RigFile, SignalSpec, load_rig_file

__all__ = [
    "REQUIRED_SIGNALS",
    "SIGNAL_NAMES",
    "ControllerSettings",
    "LogError",
    "LogWarning",
    "Report",
    "RigFile",
    "RigFileError",
    "SignalSpec",
    "inspect_log",
    "inspect_logs",
    "load_rig_file",
    "read_log",
    "read_log_set",
    "read_logs",
]
