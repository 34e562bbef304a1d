"""``identify inspect --json`` (issue 11 item 3): one document, format servopneu.inspect/1,
as docs/reference/inspect-json.md gives it; exit 2 when any log has a problem."""

from __future__ import annotations

import json

from log_fixtures import frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.identify import cli

# docs/reference/inspect-json.md's keys, then the extensions: what a bag reader warns about (counts that differ from
# metadata.yaml), and why a topic's messages cannot be decoded (null: nothing known against them)
KEYS = ["path", "size", "messages", "topics", "signals", "problems", "warnings"]
TOPIC_KEYS = ["topic", "schema", "schema_encoding", "message_encoding", "messages", "first_log_time", "last_log_time",
              "undecodable"]


def test_inspect_json_document(capsys, ros2_log, tmp_path, frame):
    log, rig_file = ros2_log
    assert cli.main(["inspect", str(log), "--rig", str(rig_file), "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    doc = json.loads(captured.out)
    assert list(doc) == ["format", "logs"] and doc["format"] == "servopneu.inspect/1"
    entry = doc["logs"][0]
    assert list(entry) == KEYS and entry["path"] == str(log) and entry["size"] == log.stat().st_size
    assert entry["messages"] == 18000 and entry["problems"] == []
    assert all(list(t) == TOPIC_KEYS for t in entry["topics"])
    joint = next(t for t in entry["topics"] if t["topic"] == "/rig/cylinder/joint_states")
    assert joint["schema"] == "sensor_msgs/msg/JointState" and joint["schema_encoding"] == "ros2msg"
    assert joint["message_encoding"] == "cdr" and joint["messages"] == 3000
    assert isinstance(joint["first_log_time"], int) and joint["first_log_time"] < joint["last_log_time"]
    y = entry["signals"]["y"]
    assert y["topic"] == "/rig/cylinder/joint_states" and y["field"] == "position[0]" and y["ok"] and y["required"]
    assert y["status"].startswith("ok (3000 messages")


def test_inspect_json_problems_exit_2(capsys, tmp_path, frame):
    """A log lacking a required signal and a damaged one: both have entries with their
    problems; the stderr line is the first problem; exit 2."""
    streams = frame_streams(frame)
    good = write_json_streams(tmp_path / "good.mcap", streams)
    partial = write_json_streams(tmp_path / "partial.mcap", {k: v for k, v in streams.items() if k != "/x/p2"})
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[:good.stat().st_size // 2])
    rig = rig_toml(tmp_path, json_rig_text())
    status = cli.main(["inspect", str(good), str(partial), str(cut), "--rig", str(rig), "--json"])
    captured = capsys.readouterr()
    assert status == 2 and captured.err.count("\n") == 1 and "partial.mcap" in captured.err
    logs = json.loads(captured.out)["logs"]
    assert [e["path"] for e in logs] == [str(good), str(partial), str(cut)]
    assert logs[0]["problems"] == []
    assert logs[1]["problems"] == [f"log {partial}: required signals not readable: p2 (missing)"]
    assert not logs[1]["signals"]["p2"]["ok"] and logs[1]["signals"]["y_ref"]["ok"]
    assert len(logs[2]["problems"]) == 1 and "truncated" in logs[2]["problems"][0] and logs[2]["messages"] is None
    # --salvage: the readable part of the cut log is inventoried, no problem
    assert cli.main(["inspect", str(cut), "--rig", str(rig), "--json", "--salvage"]) == 0
    entry = json.loads(capsys.readouterr().out)["logs"][0]
    assert 0 < entry["messages"] < logs[0]["messages"] and entry["problems"] == []
