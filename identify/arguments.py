"""What the ``identify`` subcommands share: the program's name and the usual arguments.

Kept apart from :mod:`.cli` (which imports every subcommand's module when it is used) so that a
subcommand's module imports these without importing the command that dispatches to it.
"""

from __future__ import annotations

import argparse
import os
import sys

PROG = "identify"
#: the names the program is installed under (pyproject [project.scripts])
PROGRAM_NAMES = ("identify", "servopneu")


def program_name() -> str:
    """The name the user ran the program by: ``identify`` or ``servopneu`` (``identify`` otherwise,
    e.g. for ``python -m servopneu.identify``).

    Returns
    -------
    str
    """
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else PROG
    name = name.removesuffix(".exe").removesuffix("-script.py")
    return name if name in PROGRAM_NAMES else PROG


def add_log_arguments(parser: argparse.ArgumentParser, *, rig_required: bool = False) -> None:
    """Add ``LOGS...``, ``--rig RIG`` and ``--salvage``, shared by the subcommands that read logs.

    Parameters
    ----------
    parser : the subcommand's parser.
    rig_required : whether ``--rig`` must be given.
    """
    parser.add_argument("logs", nargs="+", metavar="LOGS",
                        help="MCAP log files, ROS 2 bag folders (metadata.yaml + .mcap or .db3 splits), ROS 1 .bag files, "
                             "or folders of them")
    parser.add_argument("--rig", metavar="RIG", required=rig_required,
                        help="rig file (TOML): rig geometry and where each signal lives in the logs")
    parser.add_argument("--salvage", action="store_true",
                        help="use the readable part of damaged logs (with a warning) instead of failing")


def add_executor_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--jobs N | --executor dask://HOST:PORT``, shared by the subcommands with batch work.

    Parameters
    ----------
    parser : the subcommand's parser.
    what : what runs in parallel, for the help ("the Monte Carlo runs").
    """
    from .executor import executor_argument, jobs_argument

    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=jobs_argument, default=1, metavar="N",
                       help=f"local processes for {what} (default 1: this process)")
    where.add_argument("--executor", type=executor_argument, default=None, metavar="dask://HOST:PORT",
                       help=f"run {what} on a Dask scheduler (pip install -e '.[dask]'); checked to answer "
                            f"before the work starts")
