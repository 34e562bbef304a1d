"""One rig file serves every log of its rig (issue 7 item 12, docs/reference/rig-file.md): a signal
the rig file maps but a log lacks is absent from that log's frame unless a caller requires it."""

from __future__ import annotations

import pytest
from log_fixtures import SIGNALS, frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.identify import REQUIRED_SIGNALS, LogError, cli, read_logs


@pytest.fixture()
def valve_test(tmp_path, frame):
    """A log without /x/y_ref (a valve test) and an empty /x/ps topic, and the rig file of the
    rig's closed-loop runs, which maps both."""
    streams = frame_streams(frame)
    del streams["/x/y_ref"]
    streams["/x/ps"] = ([], [])
    return write_json_streams(tmp_path / "valve.mcap", streams), rig_toml(tmp_path, json_rig_text(SIGNALS))


def test_mapped_optional_signal_absent_from_the_log_is_left_out(valve_test, frame):
    log, rig = valve_test
    df = read_logs(log, rig)
    assert list(df.columns) == ["t", "y", "p1", "p2", "u"]
    assert len(df) == len(frame)
    assert df.attrs["absent"] == {"ps": "topic '/x/ps' has no messages", "y_ref": "topic '/x/y_ref' is not in the file"}


def test_a_caller_that_needs_it_says_so(valve_test):
    log, rig = valve_test
    with pytest.raises(LogError, match=r"signal y_ref: topic '/x/y_ref' is not in the file; topics in the file: "):
        read_logs(log, rig, require=(*REQUIRED_SIGNALS, "y_ref"))
    with pytest.raises(LogError, match=r"ps on /x/ps: the topic has no messages"):
        read_logs(log, rig, require=(*REQUIRED_SIGNALS, "ps"))


def test_require_names_known_signals(valve_test):
    log, rig = valve_test
    with pytest.raises(ValueError, match=r"require: unknown signal 'yref' \(did you mean 'y_ref'\?\); expected any of y, p1, p2, ps, u, y_ref, T"):
        read_logs(log, rig, require=("y", "yref"))


def test_a_required_signal_absent_from_the_log_is_still_an_error(tmp_path, frame):
    streams = frame_streams(frame)
    del streams["/x/u"]
    log = write_json_streams(tmp_path / "no-u.mcap", streams)
    with pytest.raises(LogError, match=r"signal u: topic '/x/u' is not in the file"):
        read_logs(log, rig_toml(tmp_path, json_rig_text(SIGNALS)))


def test_inspect_notes_it_and_exits_0(capsys, valve_test):
    log, rig = valve_test
    status = cli.main(["inspect", str(log), "--rig", str(rig), "--check"])
    out, err = capsys.readouterr()
    assert status == 0 and err == ""
    y_ref = next(line for line in out.splitlines() if line.strip().startswith("y_ref "))
    assert "not in this log (topic not in the file; optional)" in y_ref
    ps = next(line for line in out.splitlines() if line.strip().startswith("ps "))
    assert "not in this log (the topic has no messages; optional)" in ps
    assert "missing: nothing required" in out and "check: ok: 3000 rows" in out
