"""Closing the loop for validation (issue 13 with issue 10's numbers): the plan's tracking runs, rehearsed on
the paper rig as ROS 2 logs (each with its <run>.rig.toml: the controller as it ran), are reproduced by
identify validate with the true bundle and with the bundle whose valve section was identified from the
plan's own valve runs: tracking-error RMS within +-15 % of the logged one, p1 and p2 fit >= 95 %."""

from __future__ import annotations

import pytest
from plan_rigs import rig_file as _rig_file

from servopneu.datasets import get_rig
from servopneu.identify.plan import make_plan, rehearse
from servopneu.identify.validate import validate_bundle
from servopneu.identify.valve import identify_valve

TRACKING_TOLERANCE = 0.15   # |simulated / logged tracking RMS - 1| (issue 10)
PRESSURE_FIT = 95.0         # % (issue 10)


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory):
    root = tmp_path_factory.mktemp("plan-validate")
    rig = get_rig("paper")
    rig_file = _rig_file(root, rig)
    plan = make_plan(rig_file, only="valve,tracking", tracking_duration=8.0)
    return rig, rig_file, rehearse(plan, rig, root / "logs", seed=7)


def _assert_reproduces(validation):
    table = validation.to_pandas()
    assert len(table) == 4 and not validation.skipped
    for log, row in table.iterrows():
        assert abs(row.tracking_rms_ratio - 1) <= TRACKING_TOLERANCE, (log, row.tracking_rms_log, row.tracking_rms_sim)
        assert row.fit_p1 >= PRESSURE_FIT and row.fit_p2 >= PRESSURE_FIT, (log, row.fit_p1, row.fit_p2)


def test_true_bundle_reproduces_the_planned_tracking_runs(paper_plan):
    rig, _, logs = paper_plan
    _assert_reproduces(validate_bundle(logs["tracking"], rig.truth))


def test_bundle_with_the_plans_valve_map_reproduces_them(paper_plan):
    rig, rig_file, logs = paper_plan
    fit = identify_valve(logs["valve"], rig_file)
    _assert_reproduces(validate_bundle(logs["tracking"], rig.truth.replace(valve=fit.model)))
