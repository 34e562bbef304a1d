"""Closing the loop for friction (issue 13): the plan's motion and presliding runs for a rig file, rehearsed
on that synthetic rig under the lab's cascade controller with its nominal compensation, recorded as ROS 2
logs and fed to identify friction with the rig file, give the rig's LuGre truth within issue 9's
tolerances — on the paper, iso-valve, sticky rigs, the rig made in plan_rigs.py and a soft-bristle truth.
Acceptance runs (a rehearsal and a friction identification per rig, 25-80 s of CPU each): the acceptance
tier (``pytest -m acceptance``); the plan's valve runs are rehearsed in the default tier (test_rehearsal.py).
(Split from test_rehearsal.py so that pytest-xdist's --dist loadfile runs the two on different workers.)"""

from __future__ import annotations

import numpy as np
import pytest
from plan_rigs import RIGS
from plan_rigs import rig_file as _rig_file

from servopneu.datasets import SensorModel, SyntheticRig, get_rig
from servopneu.identify.logs import read_log
from servopneu.identify.plan import make_plan, rehearse
from servopneu.plant import Bundle, LuGre

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.acceptance, pytest.mark.heavy]


def _rehearse_motion(root, rig: SyntheticRig) -> tuple:
    """The rig's motion and presliding plan (7 speeds 5 mm/s - 0.32 m/s, 2 s cruise, one train of 0.3 mm
    presliding steps: a lab's short session), rehearsed as ROS 2 logs under the lab's cascade controller with
    its nominal compensation."""
    rig_file = _rig_file(root, rig)
    plan = make_plan(rig_file, only="motion,presliding", motion_speeds=7, min_speed=0.005, max_ramp_speed=0.32,
                     cruise_time=2.0, presliding_amplitudes=(5e-4, 3e-3), presliding_frequencies=(0.25,),
                     presliding_step_amplitudes=(3e-4,))
    return rig, rig_file, plan, rehearse(plan, rig, root / "logs", seed=3)


@pytest.fixture(scope="module")
def paper_motion(tmp_path_factory):
    return _rehearse_motion(tmp_path_factory.mktemp("plan-motion"), get_rig("paper"))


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


FRICTION_TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}  # issue 9


def _check_friction(rig: SyntheticRig, fit, names=tuple(FRICTION_TOLERANCE)) -> None:
    truth = rig.truth.friction
    for name in names:
        value, true = getattr(fit.friction, name), getattr(truth, name)
        assert abs(value / true - 1) < FRICTION_TOLERANCE[name], f"{rig.name}: {name} = {value:g}, truth {true:g}"


def test_motion_plan_identifies_the_friction(paper_motion):
    """Closing the loop for friction (issue 13): the rehearsed motion and presliding plan, as ROS 2 logs
    with the rig file, gives the paper rig's LuGre values within issue 9's tolerances."""
    from servopneu.identify.friction import identify_friction

    rig, rig_file, plan, logs = paper_motion
    _check_friction(rig, identify_friction(logs["motion"] + logs["presliding"], rig_file))


@pytest.fixture(scope="module")
def other_rig_fits(tmp_path_factory):
    """The same plan rehearsed on the other synthetic rigs (ISO 6358 valve; drifting pressure sensors; the rig
    made here, with its own geometry, valve and friction truth) and identified, once per rig."""
    from servopneu.identify.friction import identify_friction

    fits = {}

    def fit_for(name: str):
        if name not in fits:
            rig, rig_file, _, logs = _rehearse_motion(tmp_path_factory.mktemp(f"plan-{name}"), RIGS[name][0]())
            fits[name] = (rig, identify_friction(logs["motion"] + logs["presliding"], rig_file))
        return fits[name]
    return fit_for


@pytest.mark.parametrize("name", ["iso-valve", "sticky", "made-here"])
def test_motion_plan_identifies_the_friction_of_other_rigs(name, other_rig_fits):
    """sigma0, sigma2, Fc, Fs, vs within issue 9's tolerances, and sigma1's reported stderr covers its error
    (|z| < 3) on every rig; sigma1 itself is checked against its tolerance below."""
    rig, fit = other_rig_fits(name)
    _check_friction(rig, fit, [n for n in FRICTION_TOLERANCE if n != "sigma1"])
    true = rig.truth.friction.sigma1
    assert abs(fit.friction.sigma1 - true) < 3 * fit.stderr["sigma1"], (name, fit.friction.sigma1, fit.stderr["sigma1"])


@pytest.mark.parametrize("name", ["iso-valve", "sticky", "made-here"])
def test_motion_plan_identifies_sigma1_of_other_rigs(name, other_rig_fits):
    """sigma1 within 40 %. On `sticky` (sigma2/sigma0 = 1.2 ms, bristles stiffer than 3 samples) it comes
    from the ring-downs of the plan's presliding steps (without them: +29 ... +164 %, -56 % over seeds 3-6);
    the other rigs' bristles are soft enough for the joint fit."""
    rig, fit = other_rig_fits(name)
    _check_friction(rig, fit, ["sigma1"])
    ringdown = fit.friction.fit["settings"]["ringdown"]
    if name == "sticky":
        assert ringdown["windows"] >= 8 and all("presliding-steps" in log for log in ringdown["logs"])
        assert fit.curves["ringdown"]["window"].nunique() == ringdown["windows"]
    else:
        assert ringdown is None and "ringdown" not in fit.curves


def test_the_ringdown_figure_is_written_where_sigma1_came_from_it(other_rig_fits, tmp_path):
    from servopneu.identify.friction.plots import write_plots

    names = [p.name for p in write_plots(other_rig_fits("sticky")[1], tmp_path / "sticky")]
    assert "friction_ringdown.png" in names and (tmp_path / "sticky" / "friction_ringdown.png").stat().st_size > 10_000
    assert "friction_ringdown.png" not in [p.name for p in write_plots(other_rig_fits("made-here")[1], tmp_path / "m")]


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
    _, rig_file, _, logs = _rehearse_motion(tmp_path, rig)
    fit = identify_friction(logs["motion"] + logs["presliding"], rig_file)
    _check_friction(rig, fit)
    for name in FRICTION_TOLERANCE:
        value, true = getattr(fit.friction, name), getattr(friction, name)
        assert abs(value - true) < 3 * fit.stderr[name], (name, value, fit.stderr[name])
