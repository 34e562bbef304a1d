"""Issue 10's numbers: the bundle of the true parameters predicts the logged tracking runs of a
rig it was not tuned on (tracking-error RMS within ±15 % of the logged one, p1 and p2 fit >= 95 %),
on two rigs, one of them ROS 2 logs read through their rig files; the paper's bundle on a rig
that is not the paper's does measurably worse.

The identified-bundle version (issue 10: "a bundle identified from their valve and friction
logs") is :func:`test_identified_bundle_reproduces_the_logged_runs`: it runs once the ``valve``
and ``friction`` pipelines are merged (``servopneu.identify.valve`` / ``.friction`` importable).
"""

from __future__ import annotations

import importlib.util

import pytest

from servopneu.identify.validate import validate_bundle
from servopneu.plant import Bundle

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = pytest.mark.heavy

TRACKING_TOLERANCE = 0.15   # |simulated / logged tracking RMS - 1|
PRESSURE_FIT = 95.0         # % (100 (1 - NRMSE))


def _validate(manifest, bundle):
    return validate_bundle(manifest.paths("tracking"), bundle)


@pytest.fixture(scope="module")
def true_results(paper_ros2, iso_valve):
    return {name: _validate(m, Bundle.load(m.truth_path)) for name, m in (("paper-ros2", paper_ros2), ("iso-valve", iso_valve))}


def _assert_reproduces(validation):
    table = validation.to_pandas()
    assert len(table) == 4 and not validation.skipped
    for log, row in table.iterrows():
        assert abs(row.tracking_rms_ratio - 1) <= TRACKING_TOLERANCE, (log, row.tracking_rms_log, row.tracking_rms_sim)
        assert row.fit_p1 >= PRESSURE_FIT and row.fit_p2 >= PRESSURE_FIT, (log, row.fit_p1, row.fit_p2)


@pytest.mark.parametrize("rig", ["paper-ros2", "iso-valve"])
def test_true_bundle_reproduces_the_logged_runs(true_results, rig):
    _assert_reproduces(true_results[rig])


def test_ros2_logs_replay_the_rig_files_controller(true_results):
    """The ROS 2 logs carry no controller record: the gains come from each log's rig file."""
    for log in true_results["paper-ros2"].logs:
        source = log.metrics["controller"]["source"]
        assert source.startswith("rig file") and source.endswith(f"{log.name}.rig.toml")


def test_counterfactual_shows_what_compensation_buys(true_results):
    """Paper, Figs 4-11: compensation cuts the tracking error several-fold on the paper's rig; the
    replay's prediction for the setting that was not logged matches the log that has it (±15 %)."""
    table = true_results["paper-ros2"].to_pandas()
    for ref in ("paper-polynomial", "paper-sine"):
        comp, nocomp = table.loc[f"tracking-{ref}-comp"], table.loc[f"tracking-{ref}-nocomp"]
        assert comp.compensation_benefit > 10
        assert comp.rms_without_compensation == pytest.approx(nocomp.tracking_rms_log, rel=TRACKING_TOLERANCE)
        assert nocomp.rms_with_compensation == pytest.approx(comp.tracking_rms_log, rel=TRACKING_TOLERANCE)


def _worst_pressure_fit(validation):
    table = validation.to_pandas()
    return float(min(table.fit_p1.min(), table.fit_p2.min()))


@pytest.mark.parametrize("rig", ["iso-valve", "sticky"])
def test_paper_bundle_on_another_rig_does_measurably_worse(rig, iso_valve, sticky):
    manifest = {"iso-valve": iso_valve, "sticky": sticky}[rig]
    truth = _validate(manifest, Bundle.load(manifest.truth_path))
    paper = Bundle.paper()
    if rig == "sticky":   # the lab knows its geometry (and mass); the valve and friction are the paper's
        paper = paper.replace(rig=Bundle.load(manifest.truth_path).rig)
    wrong = _validate(manifest, paper)
    assert _worst_pressure_fit(truth) >= PRESSURE_FIT
    assert _worst_pressure_fit(wrong) < PRESSURE_FIT - 5     # iso-valve ~80 %, sticky ~55 %
    t_true, t_wrong = truth.to_pandas(), wrong.to_pandas()
    if rig == "iso-valve":
        # the open-loop check blames the valve: pressure predictions degrade, position hardly
        assert (t_wrong.kstep_rms_p1 > 3 * t_true.kstep_rms_p1).all()
        assert (t_wrong.kstep_rms_y < 5 * t_true.kstep_rms_y).all()
    else:
        # ... and on the sticky rig the friction: the position prediction degrades most
        assert (t_wrong.kstep_rms_y > 10 * t_true.kstep_rms_y).all()
        assert (abs(t_wrong.tracking_rms_ratio - 1) > TRACKING_TOLERANCE).any()
    assert any("fit" in w and "below 90 %" in w for w in wrong.warnings)
    # the k-step end errors are independent with the truth and repeat with the operating point otherwise
    for name in ("p1", "p2"):
        assert t_wrong[f"kstep_whiteness_{name}"].mean() > t_true[f"kstep_whiteness_{name}"].mean() + 0.4


_VALVE = importlib.util.find_spec("servopneu.identify.valve") is not None


@pytest.mark.skipif(not _VALVE, reason="identify valve not merged (branch valve)")
@pytest.mark.slow
def test_identified_valve_with_true_friction_reproduces_the_logged_runs(iso_valve, shared_data):
    """Half of issue 10's identified-bundle test: the valve map identified from the ISO 6358 rig's
    clamped-piston logs (a family the paper's bundle does not use), with the true friction, predicts
    the rig's tracking runs."""
    truth = Bundle.load(iso_valve.truth_path)
    valve = Bundle.load(shared_data.identified(iso_valve)).valve
    _assert_reproduces(validate_bundle(iso_valve.paths("tracking"), Bundle(truth.rig, valve, truth.friction)))


_PIPELINES = all(importlib.util.find_spec(f"servopneu.identify.{m}") for m in ("valve", "friction"))


@pytest.mark.skipif(not _PIPELINES, reason="identify friction not merged yet (branch friction)")
# the ROS 2 one identifies a data set of its own (about 40 s of CPU): the slow tier
@pytest.mark.parametrize("rig, fmt, seed", [("iso-valve", "workbench", 0),
                                            pytest.param("paper", "ros2", 1, marks=pytest.mark.slow)])
def test_identified_bundle_reproduces_the_logged_runs(shared_data, rig, fmt, seed):
    """Issue 10: a bundle identified from the rig's valve and motion logs (truth never seen), as
    ``identify valve`` + ``identify friction`` write it (the iso-valve one is test_montecarlo.py's)."""
    m = shared_data.dataset(rig, seed=seed, fmt=fmt, quick=True)
    # a ROS 2 data set's rig files share [rig] and [signals]; one of them maps every log
    rig_file = m.paths("valve-step")[0].with_suffix(".rig.toml") if fmt == "ros2" else None
    identified = Bundle.load(shared_data.identified(m, rig_file))
    _assert_reproduces(validate_bundle(m.paths("tracking"), identified))
