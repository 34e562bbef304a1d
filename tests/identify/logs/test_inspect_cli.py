"""``identify inspect`` and the command's exit-status contract (0 / 2 one line / 1 traceback)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from log_fixtures import SIGNALS, frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify import cli, inspect_logs


def run(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return status, out, err


def test_inspect_ros2_log(capsys, ros2_log):
    log, rig_file = ros2_log
    status, out, err = run(capsys, "inspect", log, "--rig", rig_file)
    assert status == 0 and err == ""
    assert f"log {log}:" in out and "profile 'ros2'" in out
    assert "18000 messages on 6 topics" in out and "from the summary index" in out
    for topic, schema in [("/rig/cylinder/joint_states", "sensor_msgs/msg/JointState (ros2msg)"),
                          ("/rig/valve/command", "std_msgs/msg/Float64 (ros2msg)")]:
        line = next(l for l in out.splitlines() if l.strip().startswith(topic))
        assert schema in line and " cdr " in line and " 3000 " in line and "0.000-2.99" in line
    assert f"signals (mapped by rig file {rig_file})" in out
    y_line = next(l for l in out.splitlines() if l.strip().startswith("y "))
    assert "/rig/cylinder/joint_states" in y_line and "position[0]" in y_line and "ok (3000 messages, 1000 Hz)" in y_line
    assert "T      -" in out and "not mapped (optional" in out
    assert "missing: nothing required" in out


def test_inspect_workbench_log_without_rig(capsys, workbench_log):
    status, out, _ = run(capsys, "inspect", workbench_log)
    assert status == 0
    assert "experiment: kind=tracking" in out and "rig: embedded (stroke 1 m" in out
    assert "servopneu.Pressures (jsonschema)" in out
    assert "signals (mapped by the embedded servopneu.log layout)" in out


def test_inspect_reports_what_is_missing(capsys, tmp_path, ros2_log):
    log, _ = ros2_log
    text = ros2_rig_toml(SIGNALS, topics={"p2": "/rig/p2"}).replace('field = "data"', 'field = "value"', 1)
    status, out, err = run(capsys, "inspect", log, "--rig", rig_toml(tmp_path, text))
    assert status == 2  # the report is printed, and scripts can stop on an unusable log
    assert err.count("\n") == 1 and "required signals not readable: p2 (missing), u (missing field)" in err
    p2 = next(l for l in out.splitlines() if l.strip().startswith("p2 "))
    assert "MISSING: topic not in the file" in p2
    u = next(l for l in out.splitlines() if l.strip().startswith("u "))
    assert "MISSING FIELD" in u and "value does not exist" in u and "fields: data" in u
    assert "missing: p2 (missing), u (missing field)" in out
    assert "topics not mapped to a signal: /rig/chamber2/pressure" in out


def test_inspect_without_any_mapping(capsys, ros2_log):
    status, out, _ = run(capsys, "inspect", ros2_log[0])
    assert status == 0 and "signals: no mapping" in out and "--rig RIG.toml" in out


def test_inspect_check_failure_exits_2(capsys, tmp_path, frame):
    """A log whose full read fails (--check) gives the report and exit status 2."""
    log = write_json_streams(tmp_path / "ok.mcap", frame_streams(frame))
    data = bytearray(log.read_bytes())
    # damage the middle of a chunk (damage to a message index alone is walked around: the
    # chunk's CRC shows its records intact)
    pos, middle = 8, len(data) // 2
    while not (data[pos] == 0x06 and pos + 9 + int.from_bytes(data[pos + 1:pos + 9], "little") > middle):
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], "little")
    at = pos + 9 + int.from_bytes(data[pos + 1:pos + 9], "little") // 2
    data[at:at + 64] = bytes(64)
    log.write_bytes(bytes(data))
    status, out, err = run(capsys, "inspect", log, "--rig", rig_toml(tmp_path, json_rig_text()), "--check")
    assert status == 2, (out, err)
    assert err.count("\n") == 1 and "check: FAILED" in err and "is corrupt" in err, err


def test_inspect_check_reads_in_full(capsys, tmp_path, frame):
    log = write_json_streams(tmp_path / "gap.mcap", frame_streams(frame, drop={"p1": (1.0, 1.2)}))
    status, out, err = run(capsys, "inspect", log, "--rig", rig_toml(tmp_path, json_rig_text()), "--check")
    assert status == 0
    assert "check: ok: 2801 rows at 933.6 Hz (base y, median period 1 ms)" in out and "warning:" in out and "199 rows dropped" in out


def test_inspect_several_logs(workbench_log, ros2_log):
    text = inspect_logs([workbench_log, ros2_log[0]], ros2_log[1])
    assert text.count("\n\nlog ") == 1 and str(workbench_log) in text


def test_bad_file_is_exit_2_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_text("hello")
    status, out, err = run(capsys, "inspect", bad)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"identify: error: log {bad}: not an MCAP file")
    assert "Traceback" not in err


def test_truncated_needs_salvage(capsys, tmp_path, ros2_log):
    log, rig_file = ros2_log
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[:200_000])
    status, _, err = run(capsys, "inspect", cut, "--rig", rig_file)
    assert status == 2 and "truncated" in err and "--salvage" in err and err.count("\n") == 1
    status, out, err = run(capsys, "inspect", cut, "--rig", rig_file, "--salvage", "--check")
    assert status == 0
    assert "read by a full scan" in out and "DAMAGED: the file is truncated" in out
    assert "check: ok:" in out and "salvaging" in out


def test_bad_rig_file_is_exit_2(capsys, tmp_path, workbench_log):
    status, _, err = run(capsys, "inspect", workbench_log, "--rig", rig_toml(tmp_path, "[rigs]\n"))
    assert status == 2 and err.startswith("identify: error: rig file") and "unknown section [rigs]" in err


@pytest.mark.parametrize("argv, text", [([], "required: COMMAND"), (["inspect"], "required: LOGS"),
                                        (["frobnicate"], "invalid choice: 'frobnicate'"),
                                        (["inspect", "x.mcap", "--fast"], "unrecognized arguments: --fast")])
def test_usage_errors_are_exit_2_one_line(capsys, argv, text):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("identify: error: ") and text in err and "--help" in err


def test_help_is_exit_0(capsys):
    status, out, _ = run(capsys, "inspect", "--help")
    assert status == 0 and "--salvage" in out and "--rig" in out and "--check" in out


def test_a_bug_is_exit_1_with_traceback(capsys, monkeypatch, workbench_log):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("oops")

    monkeypatch.setattr("servopneu.identify.logs.inspection.inspect_logs", broken)
    status, _, err = run(capsys, "inspect", workbench_log)
    assert status == 1 and "Traceback" in err and "ZeroDivisionError: oops" in err


def test_subcommand_table_is_extensible():
    parser = cli.build_parser()
    assert {"inspect", "simulate"} <= set(cli.SUBCOMMANDS)
    assert parser.parse_args(["inspect", "a.mcap", "--salvage"]).salvage is True


def test_python_dash_m_exit_status_2_without_traceback(tmp_path):
    missing = tmp_path / "missing.mcap"
    result = subprocess.run([sys.executable, "-m", "servopneu.identify", "inspect", str(missing)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr == f"identify: error: log {missing}: no such file\n"


def test_experiment_summary_is_one_readable_line():
    """Scalars are shown, tables and long lists only by their size."""
    from servopneu.identify.logs.inspection import _experiment_summary

    text = _experiment_summary({"kind": "valve-step", "clamp_position": 0.25, "amplitudes": [0.7, 5.0],
                                "steps": [{"u": 1.0}] * 12, "sensors": {"a": 1, "b": 2}})
    assert text == "kind=valve-step, clamp_position=0.25, amplitudes=[0.7, 5.0], steps: [12 entries], sensors: {2 keys}"
