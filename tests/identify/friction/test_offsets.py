"""Pressure-sensor offsets (the ``sticky`` rig's fault): a force offset per log is estimated with the
symmetric map, removed, reported, and the six parameters stay within the issue's tolerances.

A pipeline acceptance run (a friction identification, about 40 s of CPU): the slow tier. The map's
offset estimate itself is tested on map points in test_components.py and test_map_uncertainty.py."""

from __future__ import annotations

import numpy as np
import pytest
from friction_data import STIFF, TOLERANCE, stiff_rig, stiff_runs  # noqa: F401  (fixtures)

from servopneu.identify.friction import identify_friction

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.heavy]


@pytest.fixture(scope="session")
def offset_fit(stiff_rig, stiff_runs: list):
    rng = np.random.default_rng(21)
    frames, added = [], {}
    for run in stiff_runs:
        frame = run.frame.copy()
        frame.attrs["source"] = run.name
        if run.experiment["kind"] == "motion":
            # a p1 sensor offset of ~1.5 kPa (the sticky rig's drift is 1 kPa std per sensor)
            dp = float(rng.normal(0.0, 1500.0))
            frame["p1"] = frame["p1"] + dp
            added[run.name] = dp
        frames.append(frame)
    return identify_friction(frames, stiff_rig.truth.rig), added


def test_offsets_are_found_per_log_and_reported(offset_fit, stiff_rig) -> None:
    fit, added = offset_fit
    area = stiff_rig.truth.rig.piston_area
    logs_with_both_directions = [log for log in added if log in fit.offsets]
    assert len(logs_with_both_directions) >= 5
    for log in logs_with_both_directions:
        found, true = fit.offsets[log], area * added[log]
        # the typical sensors' own offsets are ~1 mN; 0.05 N = 120 Pa of p1 - p2
        assert abs(found["N"] - true) < max(3 * found["stderr_N"], 0.05), (log, found, true)
        assert found["Pa"] == pytest.approx(found["N"] / area)
    assert any(w.startswith("force offsets above") for w in fit.warnings)
    assert fit.friction.fit["settings"]["force_offsets"].keys() == fit.offsets.keys()


def test_offsets_removed_leave_the_parameters_within_the_issue_tolerances(offset_fit) -> None:
    fit, _ = offset_fit
    for name in TOLERANCE:
        value, true, se = getattr(fit.friction, name), getattr(STIFF, name), fit.friction.stderr[name]
        assert abs(value / true - 1) < TOLERANCE[name], f"{name} = {value:g}, truth {true:g}"
        assert abs(value - true) < 3 * se, f"{name} = {value:g} +- {se:g}, truth {true:g}"
