"""``identify demo``: the embedded default end to end (issue 10) — the identified bundle against the data
set's truth, with the tolerances of issues 8 and 9, and the report written."""

from __future__ import annotations

import json

import pytest

from servopneu.datasets.demo import run_demo
from servopneu.identify.cli import main
from servopneu.plant import Bundle

# issue 9's tolerances on the LuGre parameters (relative)
FRICTION_TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    (out / "notes.txt").write_text("the user's own file")
    return out, run_demo(out, progress=lambda line: None)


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


def test_command_prints_the_table_and_the_report(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "d")]) == 0
    out = capsys.readouterr().out
    assert "parameter" in out and "sigma0" in out and f"report: {tmp_path / 'd' / 'report.html'}" in out
