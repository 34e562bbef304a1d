"""``identify demo``: the embedded default end to end (issue 10) — the identified bundle against the data
set's truth, with the tolerances of issues 8 and 9, and the report written."""

from __future__ import annotations

import json

import pytest

from servopneu.identify.demo import parameter_table
from servopneu.plant import Bundle

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.heavy]

# issue 9's tolerances on the LuGre parameters (relative)
FRICTION_TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}


@pytest.fixture(scope="module")
def demo(shared_data):
    """The session's one ``identify demo --out DIR`` run (a folder with a file of the user's in it):
    DIR and the result as :func:`~servopneu.identify.demo.run_demo` returns it (bundle, truth, table)."""
    out = shared_data.demo()
    bundle, truth = out / "bundle.json", shared_data.default_dataset().truth_path
    return out, {"bundle": bundle, "truth": truth, "table": parameter_table(Bundle.load(truth), Bundle.load(bundle))}


def test_identified_friction_within_the_issue_tolerances_and_3_stderr(demo):
    out, result = demo
    friction = Bundle.load(result["bundle"]).friction
    truth = Bundle.load(result["truth"]).friction
    for name, tol in FRICTION_TOLERANCE.items():
        value, true, se = getattr(friction, name), getattr(truth, name), friction.stderr[name]
        assert abs(value / true - 1) < tol, f"{name} = {value:g}, truth {true:g}"
        assert abs(value - true) < 3 * se, f"{name} = {value:g} +- {se:g}, truth {true:g}"


def test_valve_map_predicts_the_true_flow_within_2_percent(demo):
    _, result = demo
    flows = [row for row in result["table"] if row[0].startswith("q")]
    assert len(flows) == 6
    for name, true, found, error, _, unit in flows:
        assert abs(error) < 2.0, f"{name}: {found:.4g} {unit}, truth {true:.4g}"


def test_validation_reproduces_the_logged_tracking(demo):
    out, result = demo
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["logs"]) == 4 and not metrics["skipped"]
    for log in metrics["logs"]:
        assert abs(log["tracking"]["rms_ratio"] - 1) < 0.15, log["name"]
        assert log["signals"]["p1"]["fit_percent"] >= 95 and log["signals"]["p2"]["fit_percent"] >= 95
    assert (out / "report.html").stat().st_size > 10_000
    assert (out / "notes.txt").read_text() == "the user's own file"   # other files left alone
    assert not list(out.glob(".bundle.json.*"))


def test_command_prints_the_table_and_the_report(demo):
    out, result = demo
    status, printed = (out / "stdout.txt").read_text().split("\n", 1)
    assert status == "exit status 0"
    assert "parameter" in printed and "sigma0" in printed and f"report: {out / 'report.html'}" in printed
    assert f"bundle: {result['bundle']}" in printed
    # the printed table is the bundle's against the truth: one line per parameter with its identified value
    for name, _, found, _, _, _ in result["table"]:
        line = next(x for x in printed.splitlines() if x.startswith(f"{name} "))
        assert f"{found:11.4g}".strip() in line.split(), line
