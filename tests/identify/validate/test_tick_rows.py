"""Validation compares the simulated pressures with the logged pressures of the same control tick,
on a ROS 2 log whose pressure topics arrive 0.25 ms after the position topic.

Held on the position's times (the reader's alignment before tick pairing), every logged pressure
was tick k-1's. Measured with ``identify validate`` and the true bundle on the paper rig's four 8 s
tracking runs (the quick data set's), ROS 2 logs with p1, p2, ps 0.25 ms after y and every topic's
log time jittered by 0-0.3 ms (the writer's default); pressure fit % p1 / p2, held -> paired:

- polynomial, no compensation: replay 99.28 / 99.34 -> 99.29 / 99.42; 50 ms k-step 99.04 / 99.34 -> 99.16 / 99.35
- polynomial, compensation:    replay 98.65 / 98.24 -> 99.15 / 99.14; k-step 99.14 / 99.27 -> 99.20 / 99.33
- sine, no compensation:       replay 99.47 / 99.51 -> 99.49 / 99.56; k-step 99.12 / 99.32 -> 99.42 / 99.47
- sine, compensation:          replay 99.52 / 99.56 -> 99.60 / 99.63; k-step 99.34 / 99.26 -> 99.33 / 99.30

(the reference spline is fitted on the replay grid since, where the position's log time jitters,
so does every paired row's time). With the offset alone (no jitter) the replay's fit moves by
-0.04 to +0.16 points, dominated by the replay's own drift, and the k-step predictions, which
start from the logged state, gain 0.04-0.37 points on every run. Paired, the late log validates
exactly as a log with one time stamp per tick does (below).
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.datasets import get_rig, tracking_runs
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify.validate import validate_bundle
from servopneu.plant.files import atomic_write_text


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """One tracking run as two ROS 2 logs: every topic at the sample time, and the pressures 0.25 ms late."""
    rig = get_rig("paper")
    run = tracking_runs(rig, references=("paper-sine",), compensation=(True,), duration=3.0, seed=0)[0]
    out = {}
    for name, offsets in (("on-tick", {}), ("late", {"p1": 2.5e-4, "p2": 2.5e-4, "ps": 2.5e-4})):
        d = tmp_path_factory.mktemp(name)
        path = write_ros2_log(d / f"{run.name}.mcap", run.frame, jitter_s=0.0, offsets_s=offsets, seed=1)
        signals = tuple(c for c in run.frame.columns if c != "t")
        atomic_write_text(d / f"{run.name}.rig.toml",
                          ros2_rig_toml(signals, rig=rig.truth.rig, controller=run.experiment["controller"]))
        out[name] = path
    return run, rig.truth, out


def test_late_pressures_validate_as_one_stamp_per_tick(logs):
    run, truth, paths = logs
    on_tick, late = (validate_bundle([paths[n]], truth).logs[0] for n in ("on-tick", "late"))
    for signal in ("p1", "p2"):
        assert late.metrics["signals"][signal]["fit_percent"] == pytest.approx(
            on_tick.metrics["signals"][signal]["fit_percent"], abs=1e-9)
        assert late.metrics["open_loop"]["signals"][signal]["fit_percent"] == pytest.approx(
            on_tick.metrics["open_loop"]["signals"][signal]["fit_percent"], abs=1e-9)
        assert late.metrics["signals"][signal]["fit_percent"] > 95.0
        # the logged pressures validation compares with are the simulator's samples of each tick
        logged = late.series[f"{signal}_log"].to_numpy()
        np.testing.assert_allclose(logged, run.frame[signal].to_numpy()[:len(logged)], rtol=1e-12)
