"""``identify validate``: the files it writes and what bad input gives (one line, exit 2).

Uses the iso-valve rig's 8 s tracking logs (workbench format) and the paper rig's ROS 2 logs
(conftest.py); each command is run once per module.
"""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from servopneu.datasets import logformat
from servopneu.identify import cli
from servopneu.identify.logs import read_logs
from servopneu.identify.validate import CSV_COLUMNS
from servopneu.plant import Bundle, RigGeometry


def _run(args, capsys):
    status = cli.main(["validate", *map(str, args)])
    out, err = capsys.readouterr()
    return status, out, err


def _without_y_ref(src, dst):
    frame = read_logs(src, require=("y", "p1", "p2", "u"))
    logformat.write_log(dst, frame.drop(columns="y_ref"), RigGeometry.from_dict(frame.attrs["rig"]),
                        frame.attrs["experiment"])
    return dst


@pytest.fixture(scope="module")
def run_dir(iso_valve, tmp_path_factory):
    """Two tracking logs (one with a hostile name), plus a log without y_ref, validated with the
    truth into a folder that already holds a file of the user's."""
    base = tmp_path_factory.mktemp("cmd")
    logs = base / "logs"
    logs.mkdir()
    good = shutil.copy(iso_valve.directory / "tracking-paper-polynomial-comp.mcap", logs / "run <b>&amp.mcap")
    sine = shutil.copy(iso_valve.directory / "tracking-paper-sine-nocomp.mcap", logs / "sine.mcap")
    open_loop = _without_y_ref(iso_valve.directory / "tracking-paper-sine-comp.mcap", logs / "open-loop.mcap")
    out = base / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    status = cli.main(["validate", str(good), str(sine), str(open_loop), "--bundle", str(iso_valve.truth_path),
                       "--out", str(out)])
    return status, out, (good, sine, open_loop)


def test_writes_report_metrics_and_one_csv_per_log_leaving_other_files_alone(run_dir):
    status, out, _ = run_dir
    assert status == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "notes.txt", "report.html", "run <b>&amp.csv",
                                                     "sine.csv"]
    assert (out / "notes.txt").read_text() == "mine\n"
    frame = pd.read_csv(out / "sine.csv")
    assert tuple(frame.columns) == CSV_COLUMNS
    assert len(frame) == 8000 and frame.t.iloc[1] == pytest.approx(1e-3)
    # SI: metres and absolute pascals
    assert 0.0 < frame.y_log.min() < frame.y_log.max() < 1.0 and 1e5 < frame.p1_sim.mean() < 7e5


def test_metrics_json_layout(run_dir):
    _, out, (good, sine, open_loop) = run_dir
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["format"] == "servopneu.validate/1"
    assert [log["name"] for log in doc["logs"]] == ["run <b>&amp", "sine"]
    log = doc["logs"][1]
    assert set(log) >= {"path", "name", "duration_s", "dt_s", "reference", "controller", "sensors", "tracking",
                        "signals", "holds", "open_loop", "counterfactual", "warnings"}
    assert set(log["signals"]) == {"y", "p1", "p2", "u"}
    assert log["tracking"]["logged"]["rms_m"] > 0.05       # uncompensated: ~0.11 m
    assert log["counterfactual"]["logged_setting"] is False
    assert doc["skipped"] == [{"path": str(open_loop), "reason": doc["skipped"][0]["reason"]}]
    assert "no reference y_ref" in doc["skipped"][0]["reason"]


def test_report_escapes_names_from_logs(run_dir):
    _, out, _ = run_dir
    page = (out / "report.html").read_text()
    assert "run &lt;b&gt;&amp;amp" in page and "<b>&amp" not in page
    assert "open-loop.mcap" in page and "no reference y_ref" in page


def test_summary_names_the_skipped_log(iso_valve, tmp_path, capsys):
    log = _without_y_ref(iso_valve.directory / "tracking-paper-sine-comp.mcap", tmp_path / "a.mcap")
    good = iso_valve.directory / "tracking-paper-sine-comp.mcap"
    status, text, err = _run([good, log, "--bundle", iso_valve.truth_path, "--out", tmp_path / "o"], capsys)
    assert status == 0, err
    assert f"{log}: not validated: no reference y_ref" in text and "report: " in text


def _one_line_error(status, err, *needles):
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("identify: error: "), err
    for needle in needles:
        assert needle in err, err


def test_bundle_without_friction_names_the_command(iso_valve, tmp_path, capsys):
    bundle = Bundle.load(iso_valve.truth_path).replace(friction=None).save(tmp_path / "b.json")
    out = tmp_path / "out"
    status, _, err = _run([iso_valve.paths("tracking")[0], "--bundle", bundle, "--out", out], capsys)
    _one_line_error(status, err, "'friction'", "identify friction")
    assert not out.exists()


def test_only_logs_without_y_ref_is_bad_input(iso_valve, tmp_path, capsys):
    log = _without_y_ref(iso_valve.directory / "tracking-paper-sine-comp.mcap", tmp_path / "a.mcap")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("old report\n")
    status, _, err = _run([log, "--bundle", iso_valve.truth_path, "--out", out], capsys)
    _one_line_error(status, err, str(log), "y_ref")
    assert (out / "report.html").read_text() == "old report\n" and len(list(out.iterdir())) == 1


def test_log_without_required_signal_is_bad_input(paper_ros2, tmp_path, capsys):
    """A rig file that maps no p2: the replay needs it."""
    log = paper_ros2.paths("tracking")[0]
    text = log.with_suffix(".rig.toml").read_text()
    start = text.index("[signals.p2]")
    rig = tmp_path / "rig.toml"
    rig.write_text(text[:start] + text[text.index("[signals.ps]"):])
    status, _, err = _run([log, "--rig", rig, "--bundle", paper_ros2.truth_path, "--out", tmp_path / "o"], capsys)
    _one_line_error(status, err, "p2")


def test_unknown_controller_key_names_the_closest(paper_ros2, tmp_path, capsys):
    log = paper_ros2.paths("tracking")[0]
    rig = tmp_path / "rig.toml"
    rig.write_text(log.with_suffix(".rig.toml").read_text().replace("KD = ", "Kd = "))
    status, _, err = _run([log, "--rig", rig, "--bundle", paper_ros2.truth_path, "--out", tmp_path / "o"], capsys)
    _one_line_error(status, err, str(rig), "'Kd'", "'KD'")


def test_missing_bundle_argument_is_a_usage_error(paper_ros2, tmp_path, capsys):
    status, _, err = _run([paper_ros2.paths("tracking")[0], "--out", tmp_path], capsys)
    _one_line_error(status, err, "--bundle")


def test_too_short_log_is_reported_and_the_others_validated(iso_valve, tmp_path):
    from servopneu.identify.validate import validate_bundle

    src = iso_valve.directory / "tracking-paper-sine-comp.mcap"
    frame = read_logs(src)
    short = logformat.write_log(tmp_path / "short.mcap", frame[frame.t < 0.5], RigGeometry.from_dict(frame.attrs["rig"]),
                                frame.attrs["experiment"])
    result = validate_bundle([short, src], iso_valve.truth_path)
    assert [log.name for log in result.logs] == ["tracking-paper-sine-comp"]
    assert len(result.skipped) == 1 and result.skipped[0].path == str(short)
    assert result.skipped[0].reason.startswith("too short: 0.499 s")


def test_open_hands_the_report_to_the_browser(iso_valve, tmp_path, capsys, monkeypatch):
    import webbrowser

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url) or True)
    out = tmp_path / "o"
    status, _, err = _run([iso_valve.directory / "tracking-paper-sine-comp.mcap", "--bundle", iso_valve.truth_path,
                           "--out", out, "--open"], capsys)
    assert status == 0, err
    assert opened == [(out / "report.html").resolve().as_uri()]
