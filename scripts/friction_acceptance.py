"""Acceptance check of ``identify friction``: friction truths the code has never seen,
realistic sensors, workbench and ROS 2 logs (a rig file, no workbench metadata).

    python scripts/friction_acceptance.py            # all truths, both formats (several minutes)
    python scripts/friction_acceptance.py --quick    # fewer speeds, ROS 2 only

Prints one line per parameter: value, truth, relative error against the issue's tolerance, and
(value - truth)/stderr against +-3; exit status 1 if any check fails.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from servopneu.datasets import SensorModel, SyntheticRig, motion_runs, presliding_runs, sticky_rig
from servopneu.datasets.logformat import ros2_rig_toml, write_log, write_ros2_log
from servopneu.identify.friction import identify_friction
from servopneu.plant import Bundle, LuGre, RigGeometry

#: presliding swings [m]: sub-millimetre and millimetre ones, as ``identify plan`` records (the bristle
#: regime), plus 3 cm (mostly plastic; break-away free)
PRESLIDING_AMPLITUDES = (5e-4, 3e-3, 3e-2)
#: presliding position steps [m], as ``identify plan`` records them (their ring-downs give sigma1 on stiff bristles)
STEP_AMPLITUDES = (1e-4, 3e-4)
TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}


def truths() -> dict[str, SyntheticRig]:
    paper = Bundle.paper()
    heavy = RigGeometry(**{**paper.rig.to_dict(), "moving_mass": 4.4})
    sets = {
        # sigma0 3.3 x the paper's, lower friction, slower Stribeck drop
        "stiff": (LuGre(15000.0, 120.0, 70.0, 25.0, 31.0, 0.015), paper.rig),
        # soft bristles, high viscous friction, wide Stribeck bump
        "soft": (LuGre(3000.0, 60.0, 120.0, 45.0, 52.0, 0.03), paper.rig),
        # stiff seals on a heavy carriage: stick-slips under the uncompensated loop at low speed
        "stick-slip": (LuGre(8.0e4, 80.0, 110.0, 40.0, 48.0, 0.008), heavy),
    }
    out = {}
    for name, (friction, rig) in sets.items():
        truth = paper.replace(rig=rig, friction=friction)
        out[name] = SyntheticRig(name, truth, SensorModel.typical(rig.stroke), controller_bundle=paper.replace(rig=rig),
                                 description=f"acceptance truth {name}")
    out["sticky (datasets, drifting pressure sensors)"] = sticky_rig()
    return out


def _sticks(run) -> bool:
    """Whether the true piston sticks in the lab's measuring windows (cross-check from the metadata)."""
    t, v = run.truth["t"].to_numpy(), np.abs(run.truth["v"].to_numpy())
    inside = np.zeros(t.size, bool)
    for seg in run.experiment["segments"]:
        inside |= (t >= seg["t_measure_start"]) & (t <= seg["t_cruise_end"])
    return bool(np.mean(v[inside] < 0.1 * run.experiment["speed"]) > 0.05)


def check(name: str, fit, truth: LuGre) -> bool:
    ok = True
    for n in fit.names:
        value, true, se = getattr(fit.friction, n), getattr(truth, n), fit.friction.stderr[n]
        rel, z = value / true - 1, (value - true) / se
        good = abs(rel) < TOLERANCE[n] and abs(z) < 3
        ok &= good
        print(f"  {n:7s} {value:11.5g}  truth {true:11.5g}  error {100 * rel:+7.2f} % (tol {100 * TOLERANCE[n]:.0f} %)"
              f"  z {z:+6.2f}  {'ok' if good else 'FAIL'}")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", help="one truth set by name (stiff, soft, stick-slip, sticky)")
    parser.add_argument("--max-step", type=float, default=None,
                        help="the synthetic plant's internal step [s] (default the simulator's 0.5 ms): finer "
                             "separates the method's error from the data generator's integration error")
    args = parser.parse_args(argv)
    speeds = (0.002, 0.004, 0.008, 0.016, 0.03, 0.06, 0.12, 0.25, 0.5) if not args.quick else \
        (0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32)
    formats = ("ros2",) if args.quick else ("workbench", "ros2")
    all_ok = True
    for name, rig in truths().items():
        if args.only and not name.startswith(args.only):
            continue
        step = {} if args.max_step is None else {"max_step": args.max_step}
        runs = motion_runs(rig, speeds, 7, cruise_time=10.0 if not args.quick else 4.0, **step)
        runs += presliding_runs(rig, amplitudes=PRESLIDING_AMPLITUDES, frequencies=(0.1, 0.25), seed=7,
                                step_amplitudes=STEP_AMPLITUDES, **step)
        stuck = [r.name for r in runs if r.experiment["kind"] == "motion" and _sticks(r)]
        for fmt in formats:
            with tempfile.TemporaryDirectory() as tmp:
                paths = []
                for k, r in enumerate(runs):
                    p = Path(tmp) / f"{r.name}.mcap"
                    if fmt == "workbench":
                        paths.append(write_log(p, r.frame, rig.geometry, r.experiment))
                    else:
                        paths.append(write_ros2_log(p, r.frame, seed=k))
                rig_file = None
                if fmt == "ros2":
                    rig_file = Path(tmp) / "rig.toml"
                    rig_file.write_text(ros2_rig_toml(tuple(c for c in runs[0].frame.columns if c != "t"),
                                                      rig=rig.geometry))
                t0 = time.perf_counter()
                fit = identify_friction(paths, rig_file)
                elapsed = time.perf_counter() - t0
            print(f"{name} [{fmt}]: {sum(r.duration for r in runs):.0f} s of logs, {len(fit.windows)} windows, "
                  f"{elapsed:.1f} s; stick-slip in {len(stuck)} motion logs")
            all_ok &= check(name, fit, rig.truth.friction)
            for w in fit.warnings:
                print(f"  warning: {w}")
            sys.stdout.flush()
    print("ALL OK" if all_ok else "SOME CHECKS FAILED")
    return 0 if all_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
