"""``identify export B --rig RIG --out DIR [--period S] [--check LOGS...] [--compiler CC]``
(docs/reference/cli.md)."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``export`` arguments to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    parser.add_argument("bundle", metavar="B", help="the calibrated bundle (valve and friction sections)")
    parser.add_argument("--rig", required=True, metavar="RIG",
                        help="rig file: its [controller] gains (and model_bundle), [signals.u] scale and offset")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="folder for servopneu_controller.h, servopneu_controller.c and README.md")
    parser.add_argument("--period", type=float, default=1e-3, metavar="S",
                        help="control period the controller runs at [s] (default 0.001: 1 kHz)")
    parser.add_argument("--check", nargs="+", default=None, metavar="LOGS",
                        help="compile the export and replay these closed-loop logs through it and the workbench's "
                             "controller; exit status 2 if any command differs by more than 1e-9 V")
    parser.add_argument("--compiler", default=None, metavar="CC",
                        help="C compiler for --check: auto (the system's cc, gcc or clang, else the ziglang "
                             "package's), system, zig, or a command (default: $SERVOPNEU_CC, else auto)")


def run(args: argparse.Namespace) -> int:
    """Export, optionally check, print what was written and found; 0 on success.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    int
        Exit status (errors raise and become status 2 in :func:`servopneu.identify.cli.main`).
    """
    from .errors import ExportError
    from .generate import export_controller

    export = export_controller(args.bundle, args.rig, args.out, period=args.period)
    c = export.controller
    for source in export.sources:
        print(source.line())
    print(f"controller: {c.bundle.valve.model} valve inverse, friction compensation "
          f"{'on' if c.friction_compensation else 'off'}, complementary_tau {c.complementary_tau:g} s, "
          f"period {export.period:g} s")
    for path in export.files:
        print(f"wrote {path}")
    if args.check:
        from .check import CHECK_TOLERANCE, check_export

        results = check_export(export, args.check, args.compiler)
        for result in results:
            print(f"check {result.line()}")
        bad = [r for r in results if not r.ok]
        if bad:
            raise ExportError(f"{bad[0].path}: the exported controller's command differs from the workbench's by "
                              f"{bad[0].max_abs_du:.3g} V (above {CHECK_TOLERANCE:g} V)"
                              + (f" (and {len(bad) - 1} more logs)" if len(bad) > 1 else ""))
    return 0
