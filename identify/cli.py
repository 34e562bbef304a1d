"""The ``identify`` command (docs/reference/cli.md).

Subcommands live in :data:`SUBCOMMANDS`: name -> (help, configure(parser), run(args) -> exit
status), most of them a module with those two functions named by its full name (``simulate`` and
``demo`` run on synthetic data and live in ``servopneu.datasets``: this table is the one place
that names both sides). To add one, write its two functions and add an entry;
:func:`~.arguments.add_log_arguments` gives the usual ``LOGS... [--rig RIG] [--salvage]``. A
subcommand parses its arguments and calls one library function that does the work (and is usable
from Python).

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
import sys
import traceback
import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from types import MappingProxyType
from typing import NamedTuple

# the shared arguments and the program's name, importable from here as well
from .arguments import PROG, PROGRAM_NAMES, add_executor_arguments, add_log_arguments, program_name  # noqa: F401

#: exit status of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        from .errors import UsageError

        # one line, no usage block: the contract is "one clear line"
        raise UsageError(f"{message} (see '{self.prog} --help')")


class Subcommand(NamedTuple):
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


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


def _pipeline(module: str) -> tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]:
    """configure and run of the subcommand module ``module`` (its ``configure(parser)`` and ``run(args)``),
    imported when the subcommand is used (keeps ``identify --help`` fast)."""
    return ((lambda parser: importlib.import_module(module).configure(parser)),
            (lambda args: importlib.import_module(module).run(args)))


SUBCOMMANDS: Mapping[str, Subcommand] = MappingProxyType({
    "inspect": Subcommand("what is in the logs, and which signals map", _configure_inspect, _run_inspect),
    "simulate": Subcommand("write a synthetic data set (known truth) and summarise its runs",
                           *_pipeline("servopneu.datasets.simulate")),
    "valve": Subcommand("fit the valve maps from clamped-piston logs", *_pipeline("servopneu.identify.valve.command")),
    "friction": Subcommand("fit the six LuGre parameters (with stderr) from motion logs", *_pipeline("servopneu.identify.friction.command")),
    "plan": Subcommand("the experiments to run on a rig, sized from its rig file (CSV, MCAP, plan.md)",
                       *_pipeline("servopneu.identify.plan.command")),
    "validate": Subcommand("replay logged closed-loop runs with a bundle: report.html, metrics.json, CSVs",
                           *_pipeline("servopneu.identify.validate.command")),
    "batch": Subcommand("calibrate many rigs from a manifest (RIGS.toml), one task per rig: valve, friction, validate",
                        *_pipeline("servopneu.identify.batch.command")),
    "export": Subcommand("the calibrated controller as C99 for the rig's real-time target (--check: against the workbench)",
                         *_pipeline("servopneu.identify.export.command")),
    "demo": Subcommand("the whole pipeline on the embedded default: valve, friction, validate, true vs identified",
                       *_pipeline("servopneu.datasets.demo")),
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
