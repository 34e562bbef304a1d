"""Bad logs: each gives one clear LogError line naming file, signal/topic, expected, found."""

from __future__ import annotations

import math

import numpy as np
import pytest
from log_fixtures import SIGNALS, frame_streams, json_rig_text, rig_toml, write_json_streams, write_ros2_streams
from mcap.writer import Writer

from servopneu.datasets.logformat import DEFAULT_START_NS, MSGDEFS, ros2_rig_toml, write_log, write_ros2_log
from servopneu.identify import LogError, LogWarning, RigFileError, read_logs
from servopneu.identify.logs import signal_checks as checks
from servopneu.identify.logs.summary import read_overview
from servopneu.plant.errors import InputError
from servopneu.plant.rig import RigGeometry


def error_of(*args, **kwargs) -> str:
    with pytest.raises(LogError) as info:
        read_logs(*args, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_log_error_is_input_error():
    assert issubclass(LogError, InputError) and issubclass(LogWarning, UserWarning)


def test_truncated_file(tmp_path, ros2_log):
    log, rig_file = ros2_log
    full = read_logs(log, rig_file)
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    message = error_of(cut, rig_file)
    assert f"log {cut}" in message and "truncated" in message and "damaged after byte" in message
    readable = int(message.split(" messages are readable")[0].rsplit(" ", 1)[1])
    assert 0 < readable < 6 * len(full)
    assert "salvage" in message
    with pytest.warns(LogWarning, match="salvaging"):
        part = read_logs(cut, rig_file, salvage=True)
    assert 0.3 * len(full) < len(part) < 0.7 * len(full)
    assert part.attrs["damage"] and "cut at byte" in part.attrs["damage"][0]
    # the salvaged rows are the full read's rows
    np.testing.assert_array_equal(part["p1"].to_numpy(), full["p1"].to_numpy()[: len(part)])


def test_truncated_inside_the_index_keeps_every_message(tmp_path, ros2_log):
    log, rig_file = ros2_log
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[:-100])
    message = error_of(cut, rig_file)
    assert "in its index at the end; all 18000 messages are readable" in message
    with pytest.warns(LogWarning):
        assert len(read_logs(cut, rig_file, salvage=True)) == len(read_logs(log, rig_file))


def test_truncated_to_the_magic(tmp_path, ros2_log):
    log, rig_file = ros2_log
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[:5])
    assert "only 5 bytes, cut inside the 8-byte MCAP magic" in error_of(cut, rig_file)
    cut.write_bytes(log.read_bytes()[:300])
    assert "nothing to salvage" in error_of(cut, rig_file, salvage=True)


def test_corrupt_chunk(tmp_path, ros2_log):
    log, rig_file = ros2_log
    chunks = read_overview(log).chunks
    assert len(chunks) >= 3
    start, length = chunks[1].offset, chunks[1].length
    data = bytearray(log.read_bytes())
    middle = start + length // 2
    data[middle:middle + 16] = bytes(b ^ 0x5A for b in data[middle:middle + 16])
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    message = error_of(bad, rig_file)
    assert f"chunk at byte {start}" in message and "is corrupt" in message
    assert "messages lost" in message and "readable in intact chunks" in message
    with pytest.warns(LogWarning) as caught:
        df = read_logs(bad, rig_file, salvage=True)
    texts = [str(w.message) for w in caught]
    assert any("salvaging" in t for t in texts) and any("gap" in t for t in texts)
    assert any(g["kind"] == "gap" and g["signal"] == "y" for g in df.attrs["gaps"])


def test_empty_and_not_mcap(tmp_path, rig):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert error_of(empty) == f"log {empty}: the file is empty (0 bytes); expected an MCAP log"
    text = tmp_path / "notes.mcap"
    text.write_text("t,y\n0,0.1\n")
    assert "not an MCAP file: expected the MCAP magic" in error_of(text) and "b't,y\\n0,0." in error_of(text)
    nothing = tmp_path / "nothing.mcap"
    with open(nothing, "wb") as fh:
        writer = Writer(fh)
        writer.start()
        writer.register_channel("/y", "json", 0)
        writer.finish()
    assert error_of(nothing) == f"log {nothing}: the log contains no messages (channels: /y (json, 0 messages)); expected a recorded log"
    assert "no such file" in error_of(tmp_path / "absent.mcap")


def test_missing_topic_lists_the_topics(tmp_path, ros2_log):
    log, _ = ros2_log
    text = ros2_rig_toml(SIGNALS, topics={"p2": "/rig/chamber_2/pressure"})
    message = error_of(log, rig_toml(tmp_path, text))
    assert "signal p2: topic '/rig/chamber_2/pressure' is not in the file" in message
    assert "/rig/chamber2/pressure (sensor_msgs/msg/FluidPressure, 3000 messages)" in message


@pytest.mark.parametrize(
    "field, expected",
    [("position[3]", "position has 1 element(s), so [3] does not exist"),
     ("positon[0]", "positon does not exist"),
     ("position", "is list"),
     ("name[0]", "is str")],
)
def test_missing_field_lists_the_fields(tmp_path, ros2_log, field, expected):
    log, _ = ros2_log
    text = ros2_rig_toml(SIGNALS).replace('field = "position[0]"', f'field = "{field}"')
    message = error_of(log, rig_toml(tmp_path, text))
    assert "y on /rig/cylinder/joint_states (sensor_msgs/msg/JointState)" in message
    assert expected in message
    if "does not exist" in expected:
        assert "header.stamp.sec, header.stamp.nanosec, header.frame_id, name[0], position[0], velocity[], effort[]" in message


def test_nan_values(tmp_path, frame):
    bad = frame.copy()
    bad.loc[[1500, 1700, 2000], "p2"] = [math.nan, math.inf, math.nan]
    log = write_ros2_log(tmp_path / "nan.mcap", bad, allow_nan=True)
    message = error_of(log, rig_toml(tmp_path, ros2_rig_toml(SIGNALS)))
    assert "p2 on /rig/chamber2/pressure: 3 NaN or infinite values, first at t = 1.5" in message
    assert "expected finite numbers" in message


def _float_stream(topic, times, values):
    return (topic, "std_msgs/msg/Float64", MSGDEFS["std_msgs/msg/Float64"], times, [{"data": v} for v in values])


@pytest.mark.parametrize("kind", ["duplicated", "backwards"])
def test_non_monotonic_times(tmp_path, frame, kind):
    ns = list(np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS)
    bad = list(ns)
    bad[1000] = bad[999] if kind == "duplicated" else bad[999] - 500_000
    streams = [_float_stream(f"/{n}", bad if n == "u" else ns, frame[n]) for n in ("y", "p1", "p2", "u")]
    # written out of log-time order on purpose: the recorder's clock jumped
    log = write_ros2_streams(tmp_path / "t.mcap", streams, in_time_order=False)
    text = "".join(f'[signals.{n}]\ntopic = "/{n}"\nfield = "data"\n' for n in ("y", "p1", "p2", "u"))
    message = error_of(log, rig_toml(tmp_path, text))
    assert f"u on /u: time stamps must increase strictly, found 1 {kind if kind == 'duplicated' else 'going backwards'}" in message
    assert "message 1000" in message and "after t = 0.999 s" in message


@pytest.mark.parametrize(
    "units, expected",
    [({"p1": (1e5, 0.0)}, "p1 on /rig/chamber1/pressure: median 4.574 Pa"),
     ({"y": (1e-3, 0.0)}, "y on /rig/cylinder/joint_states: values from 200 to 800 m"),
     ({"u": (1e-3, 0.0)}, "u on /rig/valve/command: |u| reaches"),
     ({"ps": (1e3, 0.0)}, "ps on /rig/supply/pressure: median 700")],
)
def test_implausible_units(tmp_path, frame, units, expected):
    log = write_ros2_log(tmp_path / "units.mcap", frame, units=units)
    message = error_of(log, rig_toml(tmp_path, ros2_rig_toml(SIGNALS, rig=RigGeometry.paper())))
    assert expected in message
    hints = {"p1": "is not a plausible absolute pressure (expected 80000 to 2.5e+06 Pa); is it in bar? set scale = 1e5",
             "y": "lie outside the stroke [-0.05, 1.05] m (L = 1 m from the rig); is it in mm? set scale = 1e-3",
             "u": "expected at most 15 V relative to the valve null; is it in mV? set scale = 1e-3",
             "ps": "is it in kPa? set scale = 1e3"}
    assert hints[next(iter(units))] in message


@pytest.mark.parametrize("median, hint", [(6.0, "is it in bar? set scale = 1e5"), (0.6, "is it in MPa? set scale = 1e6"),
                                          (600.0, "is it in kPa? set scale = 1e3"), (50.0, "is it in psi? set scale = 6894.76")])
def test_pressure_unit_hints(median, hint, rig):
    values = np.full(10, median)
    assert hint in checks.check_plausible("p1", values, 1.0, 0.0, rig, np.arange(10), 0)


def test_gauge_pressure_hint(tmp_path, frame):
    gauge = frame.copy()
    gauge["p2"] = gauge["p2"] - 4.5e5  # negative stretches: a gauge sensor near atmosphere
    log = write_ros2_log(tmp_path / "g.mcap", gauge, units={"p2": (1.0, -101325.0)})
    message = error_of(log, rig_toml(tmp_path, ros2_rig_toml(SIGNALS)))
    assert "p2 on /rig/chamber2/pressure:" in message and "set offset = 101325" in message


def test_position_checked_against_the_rig_stroke(tmp_path, frame):
    log = write_ros2_log(tmp_path / "y.mcap", frame)
    text = "[rig]\nstroke = 0.5\n" + ros2_rig_toml(SIGNALS)
    assert "outside the stroke [-0.025, 0.525] m (L = 0.5 m from the rig)" in error_of(log, rig_toml(tmp_path, text))


def test_no_mapping_without_rig_file(ros2_log):
    log, _ = ros2_log
    message = error_of(log)
    assert "no signal mapping" in message and "pass --rig RIG.toml" in message and "/rig/valve/command" in message


def test_required_signal_missing_from_layout(tmp_path, frame, rig):
    log = write_log(tmp_path / "w.mcap", frame[["t", "y", "p1", "p2"]], rig, {"kind": "motion"})
    assert "no u signal: the layout servopneu.log/1 maps only y, p1, p2; required: y, p1, p2, u" in error_of(log)


def test_bad_rig_file_raises_rig_file_error(tmp_path, workbench_log):
    with pytest.raises(RigFileError, match=r"\[signals.y\]: unknown key 'topik'"):
        read_logs(workbench_log, rig_toml(tmp_path, json_rig_text().replace("topic", "topik", 1)))
    with pytest.raises(RigFileError, match=r"\[signals\] has no \[signals.u\]"):
        read_logs(workbench_log, rig_toml(tmp_path, json_rig_text(("y", "p1", "p2"))))


def test_topic_without_messages(tmp_path, frame):
    streams = frame_streams(frame)
    streams["/x/u"] = ([], [])
    log = write_json_streams(tmp_path / "e.mcap", streams)
    assert "u on /x/u: the topic has no messages" in error_of(log, rig_toml(tmp_path, json_rig_text()))


def test_no_overlap_in_time(tmp_path, frame):
    streams = frame_streams(frame)
    times, messages = streams["/x/u"]
    streams["/x/u"] = ([t + 10 * 10**9 for t in times], messages)
    log = write_json_streams(tmp_path / "o.mcap", streams)
    assert "the signals never overlap in time" in error_of(log, rig_toml(tmp_path, json_rig_text()))


@pytest.mark.parametrize("encoding,schema_data,expected", [
    ("flatbuffer", b"\x00", "message encoding 'flatbuffer' with schema encoding 'flatbuffer' is not supported; "
                             "expected 'json', 'cdr' with a 'ros2msg' schema, 'ros1' with a 'ros1msg' schema, "
                             "'protobuf' with a 'protobuf' schema"),
    ("protobuf", b"\x00", "schema 'rig.Float' (protobuf) cannot be parsed"),
])
def test_unsupported_encoding(tmp_path, frame, encoding, schema_data, expected):
    path = tmp_path / "other.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh)
        writer.start()
        schema = writer.register_schema("rig.Float", encoding, schema_data)
        channels = {n: writer.register_channel(f"/x/{n}", encoding, schema) for n in ("y", "p1", "p2", "u")}
        for k in range(10):
            for cid in channels.values():
                writer.add_message(cid, DEFAULT_START_NS + k * 10**6, b"\x09" + bytes(8), DEFAULT_START_NS + k * 10**6)
        writer.finish()
    message = error_of(path, rig_toml(tmp_path, json_rig_text(("y", "p1", "p2", "u"))))
    assert f"y on /x/y (rig.Float): {expected}" in message
