"""Honest where the data cannot decide (issue 9: "an honest statement where a parameter is not
identifiable"): the `sticky` rig's quick data set (four speeds from 1.5 vs up, one 1-cm presliding
sine; ROS 2 logs with rig files, no workbench metadata) leaves vs and Fs free in the map. Before, its
8 steady points fitted 4 map parameters and 4 per-log offsets exactly; the joint stage then reported
Fs -13 % +- 0.1 % and vs +448 % +- 0.1 %.

A pipeline acceptance run (a friction identification, about 40 s of CPU): the slow tier. The map's
statement itself is tested on map points in test_map_uncertainty.py."""

from __future__ import annotations

import pytest

from servopneu.datasets import generate
from servopneu.identify.friction import identify_friction
from servopneu.plant import Bundle

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.heavy]

NAMES = ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs")


@pytest.fixture(scope="module")
def quick_sticky(tmp_path_factory):
    out = tmp_path_factory.mktemp("sticky-quick")
    manifest = generate("sticky", out, ("motion", "presliding"), seed=9, fmt="ros2", quick=True)
    logs = manifest.paths("motion") + manifest.paths("presliding")
    rig_file = out / f"{manifest.paths('motion')[0].stem}.rig.toml"
    return identify_friction(logs, rig_file), Bundle.load(manifest.truth_path).friction


def test_every_true_value_is_inside_three_stderr(quick_sticky):
    fit, truth = quick_sticky
    for name in NAMES:
        value, true, se = getattr(fit.friction, name), getattr(truth, name), fit.stderr[name]
        assert abs(value - true) < 3 * se, f"{name} = {value:g} +- {se:g}, truth {true:g}"


def test_the_command_says_what_is_free_and_which_runs_fix_it(quick_sticky):
    fit, truth = quick_sticky
    said = [w for w in fit.warnings if w.startswith("vs and Fs are not determined by the map")]
    assert len(said) == 1 and "record constant-velocity runs below the slowest" in said[0]
    assert any("one offset common to all logs" in w for w in fit.warnings)
    for name in ("Fs", "vs"):
        assert fit.stderr[name] > 0.3 * getattr(fit.friction, name)
        assert any(w.startswith(f"{name} is poorly identifiable") for w in fit.warnings), name
    # what the data do fix stays sharp: Fc and sigma2 within the tolerances, and their stderr
    # inside that tolerance (vs and Fs above: > 30 %)
    for name, tol in (("Fc", 0.03), ("sigma2", 0.05)):
        assert getattr(fit.friction, name) == pytest.approx(getattr(truth, name), rel=tol)
        assert fit.stderr[name] < tol * getattr(fit.friction, name)
