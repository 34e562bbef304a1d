"""Segment detection on synthetic closed-loop motion runs over several noise realisations (issue 9):
every planned move whose true velocity is steady gives one steady segment at its speed; a move whose
true velocity oscillates (the stiff truth slip-oscillates in its Stribeck region) gives none."""

from __future__ import annotations

import numpy as np
import pytest
from friction_data import STIFF, synthetic_rig

from servopneu.datasets import motion_runs
from servopneu.identify.friction.segments import cruise_level, find_segments, signals_from_frame

#: the speeds [m/s] where detection lost moves on some seeds: a long catch-up after the reversal
#: (0.02) and ramps that are a large share of a short move (0.32); 0.01 slip-oscillates on STIFF
SPEEDS = (0.01, 0.02, 0.32)
#: a move is steady in truth if its true velocity scatter over the lab's measuring window is below this [-]
TRUE_STEADY = 0.1


def _true_scatter(run, plan: dict) -> float:
    t, v = run.truth["t"].to_numpy(), run.truth["v"].to_numpy()
    inside = (t >= plan["t_measure_start"]) & (t <= plan["t_cruise_end"])
    return float(np.std(v[inside]) / abs(np.mean(v[inside])))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_steady_segment_in_each_direction_at_each_steady_planned_speed(seed: int) -> None:
    rig = synthetic_rig("stiff", STIFF)
    for run in motion_runs(rig, SPEEDS, seed, cruise_time=2.0, hold=0.5, lead=0.3):
        segments = find_segments(signals_from_frame(run.frame, rig.truth.rig, run.name))
        for plan in run.experiment["segments"]:
            mine = [s for s in segments if s.kind == "steady" and np.sign(s.v_mean) == plan["direction"]
                    and plan["t_start"] <= s.t0 and s.t1 <= plan["t_end"] + 0.5]
            where = f"seed {seed}, {run.name}, direction {plan['direction']:+g}: {segments}"
            if _true_scatter(run, plan) < TRUE_STEADY:
                assert len(mine) == 1, where
                # the closed loop holds the mean speed within 1.5 % of nominal (tests/datasets)
                assert abs(mine[0].v_mean) == pytest.approx(plan["speed"], rel=0.02), where
                assert mine[0].t1 - mine[0].t0 >= 0.3, where
            else:
                assert not mine, where   # an oscillating move is no point of the steady map


def test_cruise_level_is_the_held_velocity_not_the_median_of_the_move() -> None:
    # 1 s ramp 0 -> 0.3, 0.8 s cruise at 0.3, 1 s ramp down: the median (0.225) is 25 % off the cruise
    ramp = np.linspace(0.0, 0.3, 1000)
    v = np.concatenate([ramp, np.full(800, 0.3), ramp[::-1]])
    assert np.median(v) < 0.8 * 0.3
    assert cruise_level(v, 0.1) == pytest.approx(0.3, rel=0.01)
    assert cruise_level(-v, 0.1) == pytest.approx(-0.3, rel=0.01)
