"""The ``identify`` command (docs/reference/cli.md).

Subcommands live in :data:`SUBCOMMANDS`: name -> (help, configure(parser), run(args) -> exit
status). To add one, write its two functions and add an entry; :func:`add_log_arguments`
gives the usual ``LOGS... [--rig RIG] [--salvage]``. A subcommand parses its arguments and
calls one library function that does the work (and is usable from Python).

Only the chosen subcommand is configured, and what a subcommand needs is imported when it
runs: ``identify --help`` imports neither pandas nor the plant (numba).

Exit status: 0 success; 2 bad input or usage, with one line ``identify: error: ...`` on
stderr and no traceback; 1 anything else (a bug), with the traceback; 130 interrupted (Ctrl-C),
with one line saying what was left (``identify: interrupted; bundle.json unchanged``). The program
is installed as ``identify`` and as ``servopneu`` (ImageMagick also has an ``identify``); messages
name the one the user typed.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from types import MappingProxyType
from typing import Any, NamedTuple

PROG = "identify"
#: the names the program is installed under (pyproject [project.scripts])
PROGRAM_NAMES = ("identify", "servopneu")
#: exit status of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
INTERRUPTED = 130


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


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        from .errors import UsageError

        # one line, no usage block: the contract is "one clear line"
        raise UsageError(f"{message} (see '{self.prog} --help')")


class Subcommand(NamedTuple):
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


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


def _configure_inspect(parser: argparse.ArgumentParser) -> None:
    add_log_arguments(parser)
    parser.add_argument("--check", action="store_true",
                        help="also read every log in full and report rows, rate, gaps or the error")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON document (format servopneu.inspect/1) instead of the report")


def _run_inspect(args: argparse.Namespace) -> int:
    import json

    from .logs.inspection import inspect_logs

    # --json: every log gets an entry, a log that cannot be read one with its error as problem
    report = inspect_logs(args.logs, args.rig, salvage=args.salvage, check=args.check, keep_going=args.json)
    print(json.dumps(report.document(), indent=2, allow_nan=False) if args.json else report)
    if report.problems:
        # the report is on stdout; the exit status lets scripts stop on an unusable log
        from .logs.errors import escape_control

        print(f"{program_name()}: error: {escape_control(report.problems[0])}"
              + (f" (and {len(report.problems) - 1} more)" if len(report.problems) > 1 else ""), file=sys.stderr)
        return 2
    return 0


def _configure_simulate(parser: argparse.ArgumentParser) -> None:
    from servopneu.datasets import EXPERIMENTS, FORMATS, RIGS

    parser.add_argument("--synthetic-rig", default="paper", choices=sorted(RIGS), metavar="NAME",
                        help=f"synthetic rig: {', '.join(sorted(RIGS))} (default paper)")
    from .outputs import output_folder

    parser.add_argument("--out", default="servopneu-data", type=output_folder, metavar="DIR",
                        help="output directory (default servopneu-data)")
    parser.add_argument("--force", action="store_true",
                        help="replace another data set in DIR (its truth, manifest and logs); without it that is refused")
    parser.add_argument("--experiments", default=",".join(EXPERIMENTS), metavar="LIST",
                        help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    parser.add_argument("--format", dest="fmt", default="workbench", choices=FORMATS,
                        help="workbench (default: MCAP with embedded rig) or ros2 (CDR logs + rig files)")
    parser.add_argument("--full", action="store_true",
                        help="full settings (more speeds, longer holds) instead of the quick default data set")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0)")


def _run_simulate(args: argparse.Namespace) -> int:
    from servopneu.datasets import EXPERIMENTS

    from .outputs import dataset_replacement
    from .simulate import format_simulation, simulate_dataset

    names = tuple(e.strip() for e in args.experiments.split(",") if e.strip())
    if all(n in EXPERIMENTS for n in names):   # (unknown names: the generator's own error)
        lines, remove = dataset_replacement(args.out, rig=args.synthetic_rig, seed=args.seed, experiments=names,
                                            fmt=args.fmt, quick=not args.full, force=args.force)
        for path in remove:
            path.unlink()
        for line in lines:
            print(line)
    simulation = simulate_dataset(args.synthetic_rig, args.out, args.experiments, seed=args.seed, fmt=args.fmt,
                                  quick=not args.full, progress=lambda line: print(f"  wrote {line}"))
    for line in format_simulation(simulation):
        print(line)
    return 0


def _pipeline(name: str, path: str | None = None
              ) -> tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]:
    """configure and run of a pipeline's ``command`` module (or of ``path``), imported when the
    subcommand is used (keeps ``identify --help`` fast)."""
    def module() -> Any:
        return importlib.import_module(path or f"servopneu.identify.{name}.command")

    return (lambda parser: module().configure(parser)), (lambda args: module().run(args))


SUBCOMMANDS: Mapping[str, Subcommand] = MappingProxyType({
    "inspect": Subcommand("what is in the logs, and which signals map", _configure_inspect, _run_inspect),
    "simulate": Subcommand("write a synthetic data set (known truth) and summarise its runs",
                           _configure_simulate, _run_simulate),
    "valve": Subcommand("fit the valve maps from clamped-piston logs", *_pipeline("valve")),
    "friction": Subcommand("fit the six LuGre parameters (with stderr) from motion logs", *_pipeline("friction")),
    "plan": Subcommand("the experiments to run on a rig, sized from its rig file (CSV, MCAP, plan.md)",
                       *_pipeline("plan")),
    "validate": Subcommand("replay logged closed-loop runs with a bundle: report.html, metrics.json, CSVs",
                           *_pipeline("validate")),
    "batch": Subcommand("calibrate many rigs from a manifest (RIGS.toml), one task per rig: valve, friction, validate",
                        *_pipeline("batch")),
    "export": Subcommand("the calibrated controller as C99 for the rig's real-time target (--check: against the workbench)",
                         *_pipeline("export")),
    "demo": Subcommand("the whole pipeline on the embedded default: valve, friction, validate, true vs identified",
                       *_pipeline("demo", "servopneu.identify.demo")),
})


def build_parser(only: Collection[str] | None = None, prog: str = PROG) -> argparse.ArgumentParser:
    """The ``identify`` argument parser.

    Parameters
    ----------
    only : configure the arguments of these subcommands only (None: all). The others are
        still listed by ``--help``; configuring one may import what it needs (``simulate``
        imports the data-set generator for its choices).
    prog : the program name in usage and messages (``identify`` or ``servopneu``)

    Returns
    -------
    argparse.ArgumentParser
        Usage errors raise :class:`~.errors.UsageError` instead of exiting.
    """
    parser = _Parser(prog=prog, description="servopneu calibration workbench: rig logs to a calibrated bundle")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    for name, sub in SUBCOMMANDS.items():
        sub_parser = commands.add_parser(name, help=sub.help, description=sub.help)
        if only is None or name in only:
            sub.configure(sub_parser)
        sub_parser.set_defaults(run=sub.run)
    return parser


def _print_warning(message: warnings.WarningMessage) -> None:
    from .logs.errors import LogWarning, escape_control

    if issubclass(message.category, LogWarning):
        print(f"{program_name()}: warning: {escape_control(str(message.message))}", file=sys.stderr)
    else:
        print(warnings.formatwarning(message.message, message.category, message.filename, message.lineno),
              end="", file=sys.stderr)


def _one_line(exc: BaseException) -> str:
    from .logs.errors import escape_control

    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return escape_control(f"{where}{exc.strerror or exc}")
    return escape_control(str(exc).replace("\n", " "))  # names from a log (topics) may hold control characters


def _failed(exc: Exception, caught: list[warnings.WarningMessage]) -> int:
    """Exit status 2 and one line for bad input (InputError, or an OSError on a path the user
    gave); 1 and the traceback for anything else (a bug)."""
    from servopneu.plant.errors import InputError

    if not isinstance(exc, (InputError, OSError)):
        traceback.print_exception(exc)
        return 1
    for message in caught:
        _print_warning(message)
    caught.clear()
    print(f"{program_name()}: error: {_one_line(exc)}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``identify``.

    Parameters
    ----------
    argv : the arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0 success, 2 bad input or usage, 1 a bug, 130 interrupted (Ctrl-C).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = program_name()
    # the subcommand is the first argument that is not an option (the top level has only -h)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    try:
        args = build_parser(only=() if chosen is None else (chosen,), prog=prog).parse_args(argv)
    except SystemExit as exc:  # --help and friends
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; nothing written", file=sys.stderr)
        return INTERRUPTED
    except Exception as exc:
        return _failed(exc, [])
    try:
        from .executor import check_scheduler

        check_scheduler(getattr(args, "executor", None))
    except Exception as exc:
        return _failed(exc, [])
    from .logs.errors import LogWarning
    from .outputs import interrupted_state, snapshot

    # what the command may write, as it is now: after Ctrl-C the one line says whether it changed
    outputs = {path: snapshot(path) for path in (getattr(args, "output", None), getattr(args, "out", None)) if path}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        try:
            if isinstance(getattr(args, "logs", None), list):  # a folder of logs that is no bag: its logs
                from .logs.sources import log_sources

                args.logs = [str(p) for p in log_sources(args.logs)]
            return int(args.run(args))
        except KeyboardInterrupt:
            caught.clear()
            print(f"{prog}: interrupted; {interrupted_state(outputs)}", file=sys.stderr)
            return INTERRUPTED
        except Exception as exc:
            return _failed(exc, caught)
        finally:
            for message in caught:
                _print_warning(message)


if __name__ == "__main__":
    sys.exit(main())
