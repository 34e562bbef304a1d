"""``identify valve LOGS... [--rig RIG] [-o BUNDLE] [--model ...] [--plots DIR]``."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``identify valve``.

    Parameters
    ----------
    parser : the subcommand's parser

    Returns
    -------
    None
    """
    from servopneu.identify.arguments import add_log_arguments
    from servopneu.identify.outputs import bundle_output

    add_log_arguments(parser)
    parser.add_argument("-o", "--output", metavar="BUNDLE", type=bundle_output,
                        help="bundle to write the valve section into (created, or only its valve section replaced)")
    parser.add_argument("--model", default="auto", choices=("auto", "perondi-guenther", "iso6358"),
                        help="model family (default auto: the one of lower BIC; both are fitted and recorded)")
    parser.add_argument("--plots", metavar="DIR", help="write figures (PNG) to DIR")
    parser.add_argument("--polytropic-exponent", type=float, default=None, metavar="R",
                        help="r in q = V/(r R T) dp/dt (default: the rig's heat capacity ratio, 1.4; 1 = isothermal)")


def run(args: argparse.Namespace) -> int:
    """Fit, print the summary, write the figures and the bundle section.

    Parameters
    ----------
    args : the parsed arguments (logs, rig, output, model, plots, polytropic_exponent, salvage)

    Returns
    -------
    int : 0 on success

    Raises
    ------
    InputError : bad logs, a bundle that cannot be written or whose rig differs (exit 2)
    """
    import warnings

    from servopneu.plant.errors import InputError

    from .data import ValveWarning
    from .pipeline import identify_valve, write_valve

    with warnings.catch_warnings():
        # the summary lists them; do not print them twice
        warnings.simplefilter("ignore", ValveWarning)
        fit = identify_valve(args.logs, args.rig, model=args.model, polytropic_exponent=args.polytropic_exponent,
                             salvage=args.salvage, bundle=args.output)
    print(fit.summary())
    if args.plots:
        from .plots import write_plots

        for path in write_plots(fit, args.plots):
            print(f"figure: {path}")
    if args.output:
        try:
            path = write_valve(fit, args.output)
        except OSError as exc:
            raise InputError(f"{args.output}: cannot write the bundle ({exc.strerror or exc})") from None
        print(f"valve section written to {path}")
    return 0
