"""``identify batch RIGS.toml [--jobs N | --executor dask://HOST:PORT] [--only STEPS] [--out DIR] [--quiet]``."""

from __future__ import annotations

import argparse
import sys

from ..arguments import add_executor_arguments, program_name
from ..outputs import output_folder


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``identify batch``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    parser.add_argument("manifest", metavar="RIGS.toml", help="the batch manifest: one [[rig]] table per rig")
    add_executor_arguments(parser, "the rigs (one task per rig)")
    parser.add_argument("--only", metavar="STEPS", help="comma-separated subset of valve,friction,validate (default all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the validation replay's sensor noise (default 0)")
    parser.add_argument("--out", metavar="DIR", type=output_folder, help="folder for batch.json and batch.csv (default: the manifest's)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the batch, print the table, write batch.json and batch.csv.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    int
        0 when every rig succeeded, 2 when a rig had bad input, 1 when a rig hit a bug.
    """
    from .run import run_batch

    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    result = run_batch(args.manifest, args.jobs, args.executor, only=args.only, seed=args.seed, progress=progress)
    print(result.summary())
    written = result.write(args.out)
    print(f"results: {written['json']}, {written['csv']}")
    status = result.exit_status
    if status:
        failed = [r.name for r in result.rigs if r.status != "ok"]
        print(f"{program_name()}: error: {len(failed)} of {len(result.rigs)} rigs failed: {', '.join(failed)}", file=sys.stderr)
    return status
