"""``identify simulate``: write a synthetic data set and say what its runs achieved.

The data set comes from ``servopneu.datasets`` (synthetic rig with a known truth, the
experiments a lab runs, MCAP logs like a recorder's). The summary reads the tracking logs
back through the same reader users point at their own logs, so it exercises the whole
log path: simulate -> write MCAP -> read -> metrics.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from servopneu.datasets import EXPERIMENTS, FORMATS, RIGS, generate

from .logs import read_log


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rig", default="paper", choices=sorted(RIGS), help="synthetic rig (default paper)")
    parser.add_argument("--out", default="servopneu-data", metavar="DIR", help="output directory (default servopneu-data)")
    parser.add_argument("--experiments", default=",".join(EXPERIMENTS), metavar="LIST",
                        help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    parser.add_argument("--format", dest="fmt", default="workbench", choices=FORMATS,
                        help="workbench (default: MCAP with embedded rig) or ros2 (CDR logs + rig files)")
    parser.add_argument("--full", action="store_true",
                        help="full settings (more speeds, longer holds) instead of the quick default data set")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0)")


def _experiment_beside(path: Path) -> dict:
    """A ROS 2 data set keeps each run's experiment description in ``<run>.experiment.json``."""
    beside = path.with_suffix(".experiment.json")
    try:
        return json.loads(beside.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def tracking_summary(paths: list[Path], rig_files: list[Path | None]) -> list[str]:
    """One line per tracking log: RMS and max of y - y_ref over the log's second half [mm]."""
    lines = []
    for path, rig in zip(paths, rig_files):
        frame = read_log(path, rig)
        if "y_ref" not in frame:
            continue
        t = frame["t"].to_numpy()
        err = frame["y"].to_numpy() - frame["y_ref"].to_numpy()
        late = t >= t[0] + 0.5 * (t[-1] - t[0])
        rms = math.sqrt(float(np.mean(err[late] ** 2)))
        experiment = frame.attrs.get("experiment") or _experiment_beside(path)
        comp = (experiment.get("controller") or {}).get("friction_compensation")
        label = "" if comp is None else (" with friction compensation" if comp else " without compensation")
        lines.append(f"  {path.name}: tracking error RMS {1e3 * rms:.2f} mm, max {1e3 * np.max(np.abs(err[late])):.2f} mm "
                     f"(second half, logged y){label}")
    return lines


def run(args: argparse.Namespace) -> int:
    manifest = generate(args.rig, args.out, args.experiments, seed=args.seed, fmt=args.fmt, quick=not args.full,
                        progress=lambda line: print(f"  wrote {line}"))
    print(f"{manifest.directory}: {len(manifest.files)} logs, {manifest.total_duration:.1f} s of rig data, "
          f"{manifest.total_bytes / 1e6:.1f} MB, synthetic rig '{manifest.rig}' (truth in {manifest.truth}), "
          f"seed {manifest.seed}, {manifest.elapsed:.1f} s")
    tracking = [f for f in manifest.files if f.kind == "tracking"]
    paths = [manifest.directory / f.path for f in tracking]
    rigs = [manifest.directory / f.rig_file if f.rig_file else None for f in tracking]
    for line in tracking_summary(paths, rigs):
        print(line)
    return 0
