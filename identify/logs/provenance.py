"""Logs as the pipelines take them (paths or frames), read with the rig, with their provenance.

Every pipeline (``identify valve``, ``identify friction``, ``identify validate``, batch) records the
logs it used as ``{path, sha256}``: the SHA-256 of the file's bytes, or for a ROS 2 bag folder the
digest over its files (metadata.yaml and the splits, by relative path:
:func:`servopneu.plant.files.sha256_file`); a DataFrame given directly has no file, so its sha256
is None and its path is its ``attrs["source"]`` (or ``frame k``).
"""

from __future__ import annotations

import os
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from servopneu.plant.errors import InputError
from servopneu.plant.files import sha256_file

from .reader import read_log
from .rigfile import REQUIRED_SIGNALS, RigFile


def log_record(path: str | os.PathLike[str], shown: str | None = None) -> dict[str, Any]:
    """The provenance record of a log on disk.

    Parameters
    ----------
    path : an MCAP or ROS 1 bag file, or a ROS 2 bag folder
    shown : the path as the user gave it (default ``str(path)``)

    Returns
    -------
    dict
        ``{"path": shown, "sha256": digest}``; digest None when nothing is there to read.
    """
    p = Path(path)
    return {"path": str(path) if shown is None else shown, "sha256": sha256_file(p) if p.exists() else None}


def file_provenance(records: Any) -> list[dict[str, Any]]:
    """The records of logs read from files (a frame given directly has no digest), as a bundle section's
    provenance lists them.

    Parameters
    ----------
    records : iterable of dict
        Log records (:func:`log_record`, or a fit's ``logs``).

    Returns
    -------
    list of dict
        ``{"path", "sha256"}`` per record with a digest.
    """
    return [{"path": e["path"], "sha256": e["sha256"]} for e in records if e.get("sha256")]


@dataclass(frozen=True)
class LoadedLog:
    """One log read for a pipeline.

    Attributes
    ----------
    name : str
        The path as given, or the frame's ``attrs["source"]`` (else ``frame k``).
    frame : pandas.DataFrame
        Its signals in SI on one time base (:func:`~.reader.read_log`).
    record : dict
        ``{path, sha256}`` (:func:`log_record`; sha256 None for a frame given directly).
    """

    name: str
    frame: pd.DataFrame
    record: dict[str, Any]


def load_logs(logs: Any, rig: RigFile | None = None, *, salvage: bool = False,
              require: Collection[str] = REQUIRED_SIGNALS, what: str = "logs") -> list[LoadedLog]:
    """Read logs (paths, bag folders or DataFrames, or one of them) with the rig file, with provenance.

    Parameters
    ----------
    logs : a path, a DataFrame, or a sequence of them
    rig : the rig file the paths are read with (None: logs that carry their rig)
    salvage, require : as for :func:`~.reader.read_log`
    what : what the logs are, for the message when there are none (``"motion logs"``)

    Returns
    -------
    list of LoadedLog
        In the order given.

    Raises
    ------
    InputError
        No logs, or an item that is neither a path nor a DataFrame (names its index).
    LogError, RigFileError
        As :func:`~.reader.read_log`.
    """
    items: Sequence[Any] = [logs] if isinstance(logs, (str, os.PathLike, pd.DataFrame)) else list(logs)
    if not items:
        raise InputError(f"logs: expected one or more {what}, found none")
    out = []
    for k, item in enumerate(items):
        if isinstance(item, pd.DataFrame):
            name = str(item.attrs.get("source", f"frame {k}"))
            out.append(LoadedLog(name, item, {"path": name, "sha256": None}))
        elif isinstance(item, (str, os.PathLike)):
            frame = read_log(item, rig, salvage=salvage, require=require)
            out.append(LoadedLog(str(item), frame, log_record(item)))
        else:
            raise InputError(f"logs[{k}]: expected a log path or a DataFrame, found {type(item).__name__}")
    return out
