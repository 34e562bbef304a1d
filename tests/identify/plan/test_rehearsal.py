"""Closing the loop (issue 13): the plan made from a rig file, run on that synthetic rig by the simulator
(valve steps open loop with the piston clamped), recorded as ROS 2 logs on the rig file's topics and fed to
identify valve with that rig file, recovers the valve within issue 8's tolerances (fit >= 97 % against the
TRUE mass flow per chamber and sign, dead zone within 0.05 V) on the three synthetic rigs and on one made
here. Closed-loop runs: the rehearsed piston stays inside the stroke and the logs read back with y_ref."""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.datasets import SensorModel, SyntheticRig, get_rig
from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify.logs import read_log
from servopneu.identify.plan import make_plan, rehearse
from servopneu.identify.metrics import fit_percent
from servopneu.identify.valve import identify_valve
from servopneu.plant import Bundle, Opening, PerondiGuenther, RigGeometry

FIT_LIMIT = 97.0        # % against the true mass flow, per chamber and sign (issue 8)
DEAD_ZONE_TOL = 0.05    # V (issue 8)
PATH_OF = {"supply_to_chamber_1": (1, 1), "chamber_1_to_exhaust": (1, -1),
           "supply_to_chamber_2": (2, -1), "chamber_2_to_exhaust": (2, 1)}
TOPICS = {"y": "/lab/axis/joint_states", "u": "/lab/mpye/command"}  # not the writer's defaults


def made_here() -> SyntheticRig:
    """A rig no plan code saw: 0.6 m stroke, smaller piston, 5.5 bar supply, 0.3 V dead zone, own flows."""
    rig = RigGeometry(piston_area=3.0e-4, stroke=0.6, dead_volume_1=2.5e-6, dead_volume_2=3.5e-6, moving_mass=2.0,
                      supply_pressure=5.5e5)
    branches = ((8.0e-3, 5.0e-3, 3.0e-3), (3.6e-3, 4.4e-3, 1.8e-3), (7.0e-3, 5.0e-3, 2.6e-3), (3.2e-3, 4.2e-3, 2.2e-3))
    valve = PerondiGuenther(Opening.linear(0.3), rig.supply_pressure, rig.atmospheric_pressure, rig.temperature,
                            (-5.0, 5.0), branches=branches)
    return SyntheticRig("made-here", Bundle.paper().replace(rig=rig, valve=valve), SensorModel.typical(rig.stroke))


RIGS = {"paper": (lambda: get_rig("paper"), 0.2), "iso-valve": (lambda: get_rig("iso-valve"), 0.2),
        "sticky": (lambda: get_rig("sticky"), 0.2), "made-here": (made_here, 0.25)}


def _rig_file(tmp_path, rig: SyntheticRig):
    path = tmp_path / f"{rig.name}.rig.toml"
    path.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=rig.geometry, topics=TOPICS,
                                  units={"u": (1.0, -5.0)}, controller={"KD": 40.0, "lambda": 20.0}))
    return path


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
    assert len(logs["presliding"]) == 2 and len(logs["tracking"]) == 4
    for path in logs["presliding"] + logs["tracking"]:
        frame = read_log(path, rig_file, require=("y", "p1", "p2", "u", "y_ref"))
        assert 0.0 < frame["y"].min() and frame["y"].max() < rig.geometry.stroke, path.name
        assert frame["u"].abs().max() <= 5.0 + 1e-9
    # the compensated paper polynomial tracks within 5 mm RMS after the first rise on the paper rig
    frame = read_log(logs["tracking"][1], rig_file, require=("y", "y_ref"))
    late = frame[frame["t"] > 2.0]
    assert np.sqrt(np.mean((late["y"] - late["y_ref"]) ** 2)) < 5e-3
