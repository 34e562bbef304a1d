"""The ``identify`` command (DESIGN.md, "The command").

Subcommands live in :data:`SUBCOMMANDS`: name -> (help, configure(parser), run(args) -> exit
status). To add one, write its two functions and add an entry; :func:`add_log_arguments`
gives the usual ``LOGS... [--rig RIG] [--salvage]``.

Exit status: 0 success; 2 bad input or usage, with one line ``identify: error: ...`` on
stderr and no traceback; 1 anything else (a bug), with the traceback.
"""

from __future__ import annotations

import argparse
import sys
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import NamedTuple

from servopneu.plant.errors import InputError

from .errors import LogWarning

PROG = "identify"


class UsageError(InputError):
    """Bad command-line usage (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        # one line, no usage block: the contract is "one clear line"
        raise UsageError(f"{message} (see '{self.prog} --help')")


class Subcommand(NamedTuple):
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def add_log_arguments(parser: argparse.ArgumentParser, *, rig_required: bool = False) -> None:
    """``LOGS...``, ``--rig RIG`` and ``--salvage``, shared by the subcommands that read logs."""
    parser.add_argument("logs", nargs="+", metavar="LOGS", help="MCAP log files")
    parser.add_argument("--rig", metavar="RIG", required=rig_required,
                        help="rig file (TOML): rig geometry and where each signal lives in the logs")
    parser.add_argument("--salvage", action="store_true",
                        help="use the readable part of damaged logs (with a warning) instead of failing")


def _configure_inspect(parser: argparse.ArgumentParser) -> None:
    add_log_arguments(parser)
    parser.add_argument("--check", action="store_true",
                        help="also read every log in full and report rows, rate, gaps or the error")


def _run_inspect(args: argparse.Namespace) -> int:
    from .inspect import inspect_logs

    report = inspect_logs(args.logs, args.rig, salvage=args.salvage, check=args.check)
    print(report)
    if report.problems:
        # the report is on stdout; the exit status lets scripts stop on an unusable log
        print(f"{PROG}: error: {report.problems[0]}"
              + (f" (and {len(report.problems) - 1} more)" if len(report.problems) > 1 else ""), file=sys.stderr)
        return 2
    return 0


def _configure_simulate(parser: argparse.ArgumentParser) -> None:
    from .simulate_cmd import configure

    configure(parser)


def _run_simulate(args: argparse.Namespace) -> int:
    from .simulate_cmd import run

    return run(args)


def _friction_command():
    from .friction import command  # lazy: keeps `identify --help` fast

    return command


SUBCOMMANDS: Mapping[str, Subcommand] = MappingProxyType({
    "inspect": Subcommand("what is in the logs, and which signals map", _configure_inspect, _run_inspect),
    "simulate": Subcommand("write a synthetic data set (known truth) and summarise its runs",
                           _configure_simulate, _run_simulate),
    "friction": Subcommand("fit the six LuGre parameters (with stderr) from motion logs",
                           lambda p: _friction_command().configure(p), lambda a: _friction_command().run(a)),
})


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="servopneu calibration workbench: rig logs to a calibrated bundle")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    for name, sub in SUBCOMMANDS.items():
        sub_parser = commands.add_parser(name, help=sub.help, description=sub.help)
        sub.configure(sub_parser)
        sub_parser.set_defaults(run=sub.run)
    return parser


def _print_warning(message: warnings.WarningMessage) -> None:
    if issubclass(message.category, LogWarning):
        print(f"{PROG}: warning: {message.message}", file=sys.stderr)
    else:
        print(warnings.formatwarning(message.message, message.category, message.filename, message.lineno),
              end="", file=sys.stderr)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, InputError):
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}"
    return str(exc).replace("\n", " ")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``identify`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        try:
            try:
                args = build_parser().parse_args(argv)
            except SystemExit as exc:  # --help and friends
                return int(exc.code or 0) if not isinstance(exc.code, str) else 2
            return int(args.run(args))
        except (InputError, OSError) as exc:
            # OSError: a path the user gave that cannot be read or written (bad input, not a bug)
            for message in caught:
                _print_warning(message)
            caught.clear()
            print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except Exception:
            traceback.print_exc()
            return 1
        finally:
            for message in caught:
                _print_warning(message)


if __name__ == "__main__":
    sys.exit(main())
