"""``identify friction LOGS... [--rig RIG] [-o BUNDLE] [--asymmetric] [--plots DIR] [--jobs N | --executor dask://HOST:PORT]``
(docs/reference/cli.md).

Prints the fit summary on stdout and the progress of the simulation-error fit on stderr; with
``-o`` writes (or replaces) only the bundle's ``friction`` section, atomically, after everything
else has succeeded — bad input leaves an existing bundle untouched.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from ..arguments import add_executor_arguments, add_log_arguments
from ..outputs import bundle_output


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``identify friction``."""
    add_log_arguments(parser)
    parser.add_argument("-o", "--output", metavar="BUNDLE", type=bundle_output,
                        help="bundle file: created, or only its friction section replaced")
    parser.add_argument("--asymmetric", action="store_true",
                        help="also fit the friction-velocity map per direction (reported; the bundle stays symmetric); "
                             "no per-log force offsets (pressure-sensor offsets) are estimated then: they are found as "
                             "the part of the friction that does not change sign with v, which a per-direction map "
                             "absorbs as asymmetry")
    parser.add_argument("--plots", metavar="DIR", help="write figures (friction-velocity map, presliding, "
                        "simulated vs measured position) into DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_executor_arguments(parser, "the sigma1 starts (same results)")


def run(args: argparse.Namespace) -> int:
    """Run ``identify friction``; returns the exit status (InputError propagates: exit 2)."""
    from .pipeline import identify_friction
    from .result import write_friction

    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    fit = identify_friction(list(args.logs), args.rig, asymmetric=args.asymmetric, salvage=args.salvage,
                            progress=progress, jobs=args.jobs, executor=args.executor, bundle=args.output)
    print(fit.summary())
    if args.plots:
        from .plots import write_plots

        for path in write_plots(fit, Path(args.plots)):
            print(f"figure: {path}")
    if args.output:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # passivity is in the summary already
            write_friction(fit, args.output)
        print(f"bundle: {args.output} (friction section)")
    return 0
