"""Closing the loop (issue 13): the plan made from a rig file, run on that synthetic rig by the simulator
(valve steps open loop with the piston clamped), recorded as ROS 2 logs on the rig file's topics and fed to
identify valve with that rig file, recovers the valve within issue 8's tolerances (fit >= 97 % against the
TRUE mass flow per chamber and sign, dead zone within 0.05 V) on the three synthetic rigs and on one made
here. Closed-loop runs: the rehearsed piston stays inside the stroke and the logs read back with y_ref."""

from __future__ import annotations

import numpy as np
import pytest
from plan_rigs import RIGS
from plan_rigs import rig_file as _rig_file

from servopneu.datasets import get_rig
from servopneu.identify.logs import read_log
from servopneu.identify.metrics import fit_percent
from servopneu.identify.plan import make_plan, rehearse
from servopneu.identify.valve import identify_valve
from servopneu.plant import Opening

FIT_LIMIT = 97.0        # % against the true mass flow, per chamber and sign (issue 8)
DEAD_ZONE_TOL = 0.05    # V (issue 8)
PATH_OF = {"supply_to_chamber_1": (1, 1), "chamber_1_to_exhaust": (1, -1),
           "supply_to_chamber_2": (2, -1), "chamber_2_to_exhaust": (2, 1)}


def _true_dead_zone(opening: Opening, chamber: int, sign: int) -> float:
    u, a = np.array(opening.u), np.array(opening.chamber_1 if chamber == 1 else opening.chamber_2)
    return float(np.max(np.abs(u[((u * sign) >= 0) & (a == 0.0)])))


@pytest.mark.parametrize("name", list(RIGS))
def test_valve_plan_identifies_the_valve(name, tmp_path):
    make, guess = RIGS[name]
    rig = make()
    rig_file = _rig_file(tmp_path, rig)
    plan = make_plan(rig_file, only="valve", dead_zone_guess=guess)
    logs = rehearse(plan, rig, tmp_path / "logs", seed=5)
    assert [p.name for p in logs["valve"]] == [f"{r.name}.mcap" for r in plan.runs]
    fit = identify_valve(logs["valve"], rig_file)
    points, truth = fit.to_pandas(), rig.truth.valve
    for chamber, sign in PATH_OF.values():
        sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
        q_true = truth.mass_flow(chamber, sel["p"].to_numpy(), sel["u"].to_numpy())
        assert fit_percent(q_true, sel["q_fit"].to_numpy()) >= FIT_LIMIT, (name, chamber, sign)
    for path, dz in fit.dead_zones.items():
        assert dz == pytest.approx(_true_dead_zone(truth.opening, *PATH_OF[path]), abs=DEAD_ZONE_TOL), (name, path)
    assert sum(s["used"] for s in fit.segments) >= 0.9 * len(fit.segments)


def test_closed_loop_runs_stay_inside_and_read_back(tmp_path):
    rig = get_rig("paper")
    rig_file = _rig_file(tmp_path, rig)
    plan = make_plan(rig_file, only="presliding,tracking", presliding_amplitudes=(5e-4, 3e-3),
                     presliding_frequencies=(0.5,), tracking_duration=6.0)
    logs = rehearse(plan, rig, tmp_path / "logs", seed=2)
    # two sines and two trains of presliding position steps (0.1 and 0.3 mm)
    assert len(logs["presliding"]) == 4 and len(logs["tracking"]) == 4
    for path in logs["presliding"] + logs["tracking"]:
        frame = read_log(path, rig_file, require=("y", "p1", "p2", "u", "y_ref"))
        assert 0.0 < frame["y"].min() and frame["y"].max() < rig.geometry.stroke, path.name
        assert frame["u"].abs().max() <= 5.0 + 1e-9
    # beside each closed-loop log its rig file, with the controller as it ran
    from servopneu.identify.logs.rigfile import load_rig_file

    for path in logs["tracking"]:
        ctrl = load_rig_file(path.with_suffix(".rig.toml")).controller
        assert ctrl.friction_compensation == path.stem.endswith("-comp") and ctrl.KD == 40.0
        assert load_rig_file(path.with_suffix(".rig.toml")).signals == load_rig_file(rig_file).signals
    # the compensated paper polynomial tracks within 5 mm RMS after the first rise on the paper rig
    frame = read_log(logs["tracking"][1], rig_file, require=("y", "y_ref"))
    late = frame[frame["t"] > 2.0]
    assert np.sqrt(np.mean((late["y"] - late["y_ref"]) ** 2)) < 5e-3
