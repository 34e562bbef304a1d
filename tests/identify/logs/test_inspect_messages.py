"""What ``identify inspect`` says: one log prefix per line, control characters from a file's
names escaped, a header-stamp mapping that the reader would refuse reported without --check."""

from __future__ import annotations

import json

from log_fixtures import SIGNALS, frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.identify import cli
from servopneu.identify.logs.errors import escape_control


def run(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_check_failure_names_the_log_once(capsys, tmp_path, frame):
    """A --check that fails: "log X: check: FAILED: y on ...", not "log X: check: FAILED: log X: ..."."""
    streams = frame_streams(frame)
    times, messages = streams["/x/y"]
    streams["/x/y"] = (times, [{"v": v * 1e3} for v in (m["v"] for m in messages)])  # mm logged, m mapped
    log = write_json_streams(tmp_path / "mm.mcap", streams)
    status, out, err = run(capsys, "inspect", log, "--rig", rig_toml(tmp_path, json_rig_text()), "--check")
    assert status == 2 and err.count("\n") == 1
    line = next(x for x in out.splitlines() if "check: FAILED" in x)
    assert line.strip().startswith("check: FAILED: y on /x/y: values from") and str(log) not in line
    assert err.count(str(log)) == 1 and err.startswith(f"identify: error: log {log}: check: FAILED: y on /x/y")


def test_control_characters_in_topic_names_are_escaped(capsys, tmp_path, frame):
    """A topic named with an ANSI escape (clear screen) and a right-to-left override is shown
    escaped in the report and in the error line; --json keeps the name (JSON escapes it)."""
    streams = frame_streams(frame.iloc[:200])
    nasty = "/x/\x1b[2J\u202eyes"
    streams[nasty] = streams.pop("/x/y")
    log = write_json_streams(tmp_path / "nasty.mcap", streams)
    status, out, err = run(capsys, "inspect", log)
    assert status == 0 and "\x1b" not in out and "\u202e" not in out
    assert "/x/\\x1b[2J\\u202eyes" in out
    rig = rig_toml(tmp_path, json_rig_text(tuple(s for s in SIGNALS if s != "y")) +
                   '[signals.y]\ntopic = "/x/y"\nfield = "v"\n')
    status, out, err = run(capsys, "inspect", log, "--rig", rig, "--check")
    assert status == 2 and "\x1b" not in out + err and "\u202e" not in out + err
    assert "/x/\\x1b[2J\\u202eyes" in out
    status, out, _ = run(capsys, "inspect", log, "--json")
    assert nasty in {t["topic"] for t in json.loads(out)["logs"][0]["topics"]}
    assert escape_control(escape_control(nasty)) == escape_control(nasty) == "/x/\\x1b[2J\\u202eyes"


def test_a_float_stamp_mapped_as_header_time_is_unusable_without_check(capsys, tmp_path, frame):
    """time = "stamp" on a plain float of seconds: the reader refuses it (no sec/nanosec), so
    plain inspect says so too, naming the signal; a {sec, nanosec} stamp is ok."""
    streams = frame_streams(frame.iloc[:300])
    for topic, stamp in (("/x/y", lambda t: t / 1e9), ("/x/p1", lambda t: {"sec": t // 10**9, "nanosec": t % 10**9})):
        times, messages = streams[topic]
        streams[topic] = (times, [dict(m, stamp=stamp(t)) for t, m in zip(times, messages)])
    log = write_json_streams(tmp_path / "stamps.mcap", streams)
    rig = rig_toml(tmp_path, json_rig_text(y='time = "stamp"', p1='time = "stamp"'))
    status, out, err = run(capsys, "inspect", log, "--rig", rig)
    assert status == 2 and err.count("\n") == 1 and "required signals not readable: y (unusable time)" in err
    y = next(x for x in out.splitlines() if x.strip().startswith("y "))
    assert "UNUSABLE TIME: time 'stamp': expected a stamp with sec and nanosec" in y and "found 1700000000" in y
    p1 = next(x for x in out.splitlines() if x.strip().startswith("p1 "))
    assert "ok (300 messages" in p1
