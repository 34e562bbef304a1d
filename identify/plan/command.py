"""``identify plan --rig RIG [--out DIR] [--only valve,motion,presliding,tracking] [--quick]``."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``identify plan``.

    Parameters
    ----------
    parser : the subcommand's parser

    Returns
    -------
    None
    """
    parser.add_argument("--rig", metavar="RIG", required=True, help="rig file (TOML) of the rig to plan for")
    from ..outputs import output_folder

    parser.add_argument("--out", default="plan", metavar="DIR", type=output_folder, help="output directory (default plan)")
    parser.add_argument("--force", action="store_true",
                        help="remove an older plan's runs in DIR that this plan does not have (without it: refused)")
    parser.add_argument("--only", metavar="LIST", help="comma-separated subset of valve,motion,presliding,tracking")
    parser.add_argument("--quick", action="store_true",
                        help="a short session: 7 ramp speeds from 5 mm/s, 2 s windows, fewer presliding runs, "
                             "8 s tracking runs (default: the full plan)")
    parser.add_argument("--dead-zone", type=float, metavar="V", help="the valve's dead zone as known [V] (default 0.2)")
    parser.add_argument("--max-speed", type=float, metavar="M_S", help="no reference faster [m/s] (default 1)")
    parser.add_argument("--u-max", type=float, metavar="V", help="command range +-V about the null (default 5)")
    parser.add_argument("--nominal-flow", type=float, metavar="L_MIN",
                        help="the valve's rated flow [standard L/min] (default 420)")
    parser.add_argument("--stroke-margin", type=float, metavar="M", help="distance kept from each end [m] (default 5 %% of the stroke)")


def run(args: argparse.Namespace) -> int:
    """Plan, write the files, print the summary.

    Parameters
    ----------
    args : the parsed arguments (rig, out, only, quick, dead_zone, max_speed, u_max, nominal_flow, stroke_margin)

    Returns
    -------
    int : 0 on success

    Raises
    ------
    InputError : a bad rig file or setting, or a rig that cannot fit a plan (exit 2)
    """
    from ..outputs import plan_replacement
    from .plan import make_plan
    from .write import write_plan

    plan = make_plan(args.rig, only=args.only, dead_zone_guess=args.dead_zone, max_speed=args.max_speed,
                     u_max=args.u_max, nominal_flow=args.nominal_flow, stroke_margin=args.stroke_margin,
                     quick=args.quick)
    lines, remove = plan_replacement(args.out, [r.name for r in plan.runs], force=args.force)
    for path in remove:
        path.unlink()
    for line in lines:
        print(line)
    paths = write_plan(plan, args.out)
    print(plan.summary())
    print(f"wrote {len(paths)} files to {args.out} (read {paths[-1]} first)")
    return 0
