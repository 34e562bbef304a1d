"""Closing the loop for friction (issue 13): the plan's motion and presliding runs for a rig file, rehearsed
on that synthetic rig under the lab's cascade controller with its nominal compensation, recorded as ROS 2
logs and fed to identify friction with the rig file, give the rig's LuGre truth within issue 9's
tolerances — here on the paper rig and a soft-bristle truth; on the iso-valve, sticky and made-here rigs in
test_rehearsal_other_rigs.py (a module of its own: pytest-xdist runs the two on different workers).
Acceptance runs (a rehearsal and a friction identification per rig, 25-80 s of CPU each): the slow tier
(``pytest -m slow``); the plan's valve runs are rehearsed in the default tier (test_rehearsal.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from plan_rigs import FRICTION_TOLERANCE, check_friction, rehearse_motion

from servopneu.datasets import SensorModel, SyntheticRig, get_rig
from servopneu.identify.logs import read_log
from servopneu.plant import Bundle, LuGre

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.heavy]


@pytest.fixture(scope="module")
def paper_motion(tmp_path_factory):
    return rehearse_motion(tmp_path_factory.mktemp("plan-motion"), get_rig("paper"))


def test_motion_windows_are_steady_and_inside(paper_motion):
    """In every planned measuring window the rehearsed piston moves at the nominal speed (within 1 %: the
    catch-up planned from the nominal model is long enough), and it never leaves the stroke margins."""
    rig, rig_file, plan, logs = paper_motion
    runs = [r for r in plan.runs if r.experiment == "motion"]
    assert [r.record["speed"] for r in runs] == pytest.approx([0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32])
    for run, path in zip(runs, logs["motion"]):
        frame = read_log(path, rig_file, require=("y", "y_ref"))
        t, y = frame["t"].to_numpy(), frame["y"].to_numpy()
        assert plan.limits["y_min"] - 2e-3 <= y.min() and y.max() <= plan.limits["y_max"] + 2e-3, run.name
        for seg in run.record["segments"]:
            window = (t >= seg["t_measure_start"]) & (t <= seg["t_cruise_end"])
            v = np.polyfit(t[window], y[window], 1)[0]
            assert v / (seg["direction"] * seg["speed"]) == pytest.approx(1.0, abs=0.01), (run.name, seg["direction"])


def test_motion_plan_identifies_the_friction(paper_motion):
    """Closing the loop for friction (issue 13): the rehearsed motion and presliding plan, as ROS 2 logs
    with the rig file, gives the paper rig's LuGre values within issue 9's tolerances."""
    from servopneu.identify.friction import identify_friction

    rig, rig_file, plan, logs = paper_motion
    check_friction(rig, identify_friction(logs["motion"] + logs["presliding"], rig_file))


def test_motion_plan_identifies_a_soft_friction_truth(tmp_path):
    """The plan's motion and presliding runs on the paper rig with soft bristles and high friction (a truth of
    scripts/friction_acceptance.py: sigma0 3000 N/m, Fc 45 N, Fs 52 N, vs 30 mm/s, sigma2 120 N s/m): all six
    within issue 9's tolerances and +-3 stderr. Its return ramps start with the piston stuck while the force
    still pushes the other way; a "break-away" peak of that friction (not opposing the move) once entered
    the map and took Fc to 1e-5 N."""
    from servopneu.identify.friction import identify_friction

    paper = Bundle.paper()
    friction = LuGre(3000.0, 60.0, 120.0, 45.0, 52.0, 0.03)
    rig = SyntheticRig("soft", paper.replace(friction=friction), SensorModel.typical(paper.rig.stroke))
    _, rig_file, _, logs = rehearse_motion(tmp_path, rig)
    fit = identify_friction(logs["motion"] + logs["presliding"], rig_file)
    check_friction(rig, fit)
    for name in FRICTION_TOLERANCE:
        value, true = getattr(fit.friction, name), getattr(friction, name)
        assert abs(value - true) < 3 * fit.stderr[name], (name, value, fit.stderr[name])
