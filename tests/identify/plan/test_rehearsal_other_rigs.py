"""Closing the loop for friction on the other synthetic rigs (ISO 6358 valve; drifting pressure sensors and
stiff bristles; the rig made in plan_rigs.py with its own geometry, valve and friction truth): the plan's
motion and presliding runs rehearsed under the lab's loop as ROS 2 logs, identified with the rig file,
against each rig's LuGre truth (issue 9's tolerances; test_rehearsal_friction.py for the paper rig).
Acceptance runs (a rehearsal and a friction identification per rig): the slow tier."""

from __future__ import annotations

import pytest
from plan_rigs import FRICTION_TOLERANCE, RIGS, check_friction, rehearse_motion

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.heavy]


@pytest.fixture(scope="module")
def other_rig_fits(tmp_path_factory):
    """The same plan rehearsed on the other synthetic rigs (ISO 6358 valve; drifting pressure sensors; the rig
    made here, with its own geometry, valve and friction truth) and identified, once per rig."""
    from servopneu.identify.friction import identify_friction

    fits = {}

    def fit_for(name: str):
        if name not in fits:
            rig, rig_file, _, logs = rehearse_motion(tmp_path_factory.mktemp(f"plan-{name}"), RIGS[name][0]())
            fits[name] = (rig, identify_friction(logs["motion"] + logs["presliding"], rig_file))
        return fits[name]
    return fit_for


@pytest.mark.parametrize("name", ["iso-valve", "sticky", "made-here"])
def test_motion_plan_identifies_the_friction_of_other_rigs(name, other_rig_fits):
    """sigma0, sigma2, Fc, Fs, vs within issue 9's tolerances, and sigma1's reported stderr covers its error
    (|z| < 3) on every rig; sigma1 itself is checked against its tolerance below."""
    rig, fit = other_rig_fits(name)
    check_friction(rig, fit, [n for n in FRICTION_TOLERANCE if n != "sigma1"])
    true = rig.truth.friction.sigma1
    assert abs(fit.friction.sigma1 - true) < 3 * fit.stderr["sigma1"], (name, fit.friction.sigma1, fit.stderr["sigma1"])


@pytest.mark.parametrize("name", ["iso-valve", "sticky", "made-here"])
def test_motion_plan_identifies_sigma1_of_other_rigs(name, other_rig_fits):
    """sigma1 within 40 %. On `sticky` (sigma2/sigma0 = 1.2 ms, bristles stiffer than 3 samples) it comes
    from the ring-downs of the plan's presliding steps (without them: +29 ... +164 %, -56 % over seeds 3-6);
    the other rigs' bristles are soft enough for the joint fit."""
    rig, fit = other_rig_fits(name)
    check_friction(rig, fit, ["sigma1"])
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


