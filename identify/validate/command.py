"""``identify validate LOGS... --bundle B [--rig RIG] --out DIR [--monte-carlo N] [--covariance-scale S]
[--jobs N | --executor dask://HOST:PORT] [--open]`` (docs/reference/cli.md)."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``validate`` arguments to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    from ..arguments import add_executor_arguments, add_log_arguments

    add_log_arguments(parser)
    parser.add_argument("--bundle", required=True, metavar="B", help="the bundle to validate (needs valve and friction)")
    from ..outputs import output_folder

    parser.add_argument("--out", required=True, metavar="DIR", type=output_folder,
                        help="folder for report.html, metrics.json and one CSV per log (other files are left alone)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the replay's sensor noise (default 0)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                        help="N closed-loop replays per log with the plant drawn from the bundle's fit covariances "
                             "(default 0: none)")
    parser.add_argument("--covariance-scale", type=float, default=1.0, metavar="S",
                        help="draw from N(value, S x covariance) (default 1; 0: every run the nominal replay)")
    add_executor_arguments(parser, "the Monte Carlo runs")
    parser.add_argument("--open", action="store_true", help="open the report in the web browser")


def run(args: argparse.Namespace) -> int:
    """Validate, write the files, print the summary; 0 on success.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    int
        Exit status (errors raise and become status 2 in :func:`servopneu.identify.cli.main`).
    """
    from . import validate_bundle, write_outputs

    validation = validate_bundle(args.logs, args.bundle, args.rig, seed=args.seed, salvage=args.salvage,
                                 monte_carlo=args.monte_carlo, covariance_scale=args.covariance_scale, jobs=args.jobs,
                                 executor=args.executor)
    written = write_outputs(validation, args.out)
    print(validation.summary())
    print(f"metrics: {written['metrics']}")
    print(f"report: {written['report']}")
    if args.open:
        import webbrowser

        webbrowser.open(written["report"].resolve().as_uri())
    return 0
