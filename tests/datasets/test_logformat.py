"""The workbench log layout and the ROS 2 rig-log writer, checked with mcap's own reader."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2.decoder import DecoderFactory

from servopneu.datasets.logformat import (
    DEFAULT_START_NS,
    LAYOUT_FORMAT,
    LAYOUT_VERSION,
    MSGDEFS,
    ROS2_SIGNALS,
    decode_metadata,
    encode_metadata,
    example_frame,
    ros2_rig_toml,
    write_log,
    write_ros2_log,
)
from servopneu.plant.errors import InputError
from servopneu.plant.rig import RigGeometry

SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")


@pytest.fixture(scope="module")
def frame() -> pd.DataFrame:
    return example_frame(2.0, 1000.0, seed=4)


def read_all(path, decoded: bool = False):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()] if decoded else [])
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        if decoded:
            messages = [(c.topic, s, m, d) for s, c, m, d in reader.iter_decoded_messages(log_time_order=False)]
        else:
            messages = [(c.topic, s, m, json.loads(m.data)) for s, c, m in reader.iter_messages(log_time_order=False)]
    return summary, metadata, messages


def test_workbench_layout(tmp_path, frame):
    rig = RigGeometry.paper().replace(stroke=0.75)
    experiment = {"kind": "valve-step", "clamp_position": 0.3, "truth": {"model": "perondi-guenther", "n": np.int64(3)}}
    path = write_log(tmp_path / "steps.mcap", frame, rig, experiment)
    summary, metadata, messages = read_all(path)

    assert {s.name: s.encoding for s in summary.schemas.values()} == {
        "servopneu.Position": "jsonschema", "servopneu.Pressures": "jsonschema",
        "servopneu.Valve": "jsonschema", "servopneu.Reference": "jsonschema"}
    assert {c.topic: c.message_encoding for c in summary.channels.values()} == {
        "/servopneu/position": "json", "/servopneu/pressures": "json", "/servopneu/valve": "json",
        "/servopneu/reference": "json"}
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    pressures = next(s for s in summary.schemas.values() if s.name == "servopneu.Pressures")
    schema = json.loads(pressures.data)
    assert schema["type"] == "object" and schema["required"] == ["timestamp", "p1", "p2", "ps"]
    assert "Pa absolute" in schema["properties"]["p1"]["description"]

    layout = decode_metadata(metadata["servopneu.layout"], "layout")
    assert layout == {"format": LAYOUT_FORMAT, "version": LAYOUT_VERSION, "signals": {
        "y": ["/servopneu/position", "y"], "p1": ["/servopneu/pressures", "p1"], "p2": ["/servopneu/pressures", "p2"],
        "ps": ["/servopneu/pressures", "ps"], "u": ["/servopneu/valve", "u"], "y_ref": ["/servopneu/reference", "y_ref"]}}
    assert all(isinstance(v, str) for m in metadata.values() for v in m.values())
    assert decode_metadata(metadata["servopneu.rig"], "rig") == rig.to_dict()
    assert decode_metadata(metadata["servopneu.experiment"], "experiment") == {
        "kind": "valve-step", "clamp_position": 0.3, "truth": {"model": "perondi-guenther", "n": 3}}

    expected_ns = np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS
    by_topic: dict[str, list] = {}
    for topic, _, message, body in messages:
        by_topic.setdefault(topic, []).append((message.log_time, body))
    for topic, fields in [("/servopneu/position", ["y"]), ("/servopneu/pressures", ["p1", "p2", "ps"]),
                          ("/servopneu/valve", ["u"]), ("/servopneu/reference", ["y_ref"])]:
        entries = by_topic[topic]
        np.testing.assert_array_equal([t for t, _ in entries], expected_ns)
        assert [b["timestamp"]["sec"] * 10**9 + b["timestamp"]["nsec"] for _, b in entries] == expected_ns.tolist()
        for name in fields:
            np.testing.assert_array_equal([b[name] for _, b in entries], frame[name].to_numpy())  # exact


def test_layout_only_has_the_columns_given(tmp_path, frame):
    path = write_log(tmp_path / "m.mcap", frame[["t", "y", "p1", "p2", "u"]], RigGeometry.paper(), {"kind": "motion"})
    summary, metadata, messages = read_all(path)
    assert {c.topic for c in summary.channels.values()} == {"/servopneu/position", "/servopneu/pressures", "/servopneu/valve"}
    pressures = next(body for topic, _, _, body in messages if topic == "/servopneu/pressures")
    assert set(pressures) == {"timestamp", "p1", "p2"}
    assert "ps" not in decode_metadata(metadata["servopneu.layout"], "layout")["signals"]


def test_same_input_same_bytes(tmp_path, frame):
    a = write_log(tmp_path / "a.mcap", frame, RigGeometry.paper(), {"kind": "motion"})
    b = write_log(tmp_path / "b.mcap", frame, RigGeometry.paper(), {"kind": "motion"})
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize(
    "change, message",
    [(lambda f: f.drop(columns="t"), "expected a column 't'"),
     (lambda f: f.assign(v=1.0), "unknown column 'v'"),
     (lambda f: f.assign(t=f["t"][::-1].to_numpy()), "strictly increasing"),
     (lambda f: f.assign(p1=np.where(f.index == 5, math.nan, f["p1"])), "column 'p1' has 1 non-finite values, first at row 5"),
     (lambda f: f[["t"]], "no signal columns"),
     (lambda f: f.iloc[:0], "no rows")],
)
def test_write_log_rejects_bad_frames_and_leaves_no_file(tmp_path, frame, change, message):
    target = tmp_path / "bad.mcap"
    with pytest.raises(InputError, match=message):
        write_log(target, change(frame), RigGeometry.paper(), {"kind": "motion"})
    assert list(tmp_path.iterdir()) == []


def test_write_log_rejects_bad_experiment_and_rig(tmp_path, frame):
    with pytest.raises(InputError, match="string 'kind'"):
        write_log(tmp_path / "x.mcap", frame, RigGeometry.paper(), {"clamp": 0.5})
    with pytest.raises(InputError, match=r"experiment.when: expected a JSON-serialisable"):
        write_log(tmp_path / "x.mcap", frame, RigGeometry.paper(), {"kind": "motion", "when": object()})
    with pytest.raises(InputError, match="expected a RigGeometry"):
        write_log(tmp_path / "x.mcap", frame, {"stroke": 1.0}, {"kind": "motion"})
    assert list(tmp_path.iterdir()) == []


def test_atomic_replace_keeps_the_old_file_on_failure(tmp_path, frame, monkeypatch):
    path = write_log(tmp_path / "run.mcap", frame, RigGeometry.paper(), {"kind": "motion"})
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr("servopneu.identify.logs.mcapwrite.MetadataIndex", boom)  # after the chunks
    with pytest.raises(RuntimeError, match="disk full"):
        write_log(path, frame.assign(y=frame["y"] + 0.01), RigGeometry.paper(), {"kind": "motion"})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.mcap"]


def test_metadata_encoding_round_trip():
    values = {"kind": "presliding", "ramp": [0.1, 0.2], "nested": {"a": None, "b": True}}
    encoded = encode_metadata(values, "experiment")
    assert all(isinstance(v, str) for v in encoded.values())
    assert decode_metadata(encoded, "experiment") == values
    with pytest.raises(InputError, match="experiment.x: expected a JSON value"):
        decode_metadata({"x": "{oops"}, "experiment")
    with pytest.raises(InputError, match="finite"):
        encode_metadata({"x": math.inf}, "experiment")


def test_msgdefs_parse_as_ros2():
    for datatype, text in MSGDEFS.items():
        assert datatype in generate_dynamic(datatype, text)
    assert "int32 sec" in MSGDEFS["sensor_msgs/msg/JointState"]
    assert "float64[] effort" in MSGDEFS["sensor_msgs/msg/JointState"]


def test_ros2_log(tmp_path, frame):
    jitter = 4e-4
    path = write_ros2_log(tmp_path / "rig.mcap", frame, jitter_s=jitter, seed=7)
    summary, metadata, messages = read_all(path, decoded=True)
    assert metadata == {}
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == {ROS2_SIGNALS[n].topic: ROS2_SIGNALS[n].datatype for n in SIGNALS}
    assert all(c.message_encoding == "cdr" for c in summary.channels.values())
    stamp_ns = np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS
    times = {}
    for name in SIGNALS:
        entries = [(m, d) for topic, _, m, d in messages if topic == ROS2_SIGNALS[name].topic]
        log_ns = np.array([m.log_time for m, _ in entries])
        delay = log_ns - stamp_ns
        assert delay.min() >= 0 and delay.max() < jitter * 1e9 and delay.std() > jitter * 1e9 / 10
        times[name] = log_ns
        if name == "y":
            assert [d.position for _, d in entries[:2]] == [[v] for v in frame["y"][:2]]
            assert entries[0][1].name == ["piston"] and entries[0][1].header.frame_id == "cylinder"
        values = [d.position[0] if name == "y" else getattr(d, "fluid_pressure", None) if name in ("p1", "p2", "ps")
                  else d.data for _, d in entries]
        np.testing.assert_array_equal(values, frame[name].to_numpy())
        if name != "u" and name != "y_ref":
            assert [d.header.stamp.sec * 10**9 + d.header.stamp.nanosec for _, d in entries] == stamp_ns.tolist()
    assert not np.array_equal(times["p1"], times["p2"])  # each topic has its own time stamps
    all_times = [m.log_time for _, _, m, _ in messages]
    assert all_times == sorted(all_times)  # recorded in arrival order


def test_ros2_topic_offsets_and_dropped_messages(tmp_path, frame):
    """offsets_s shifts one topic's log times by a constant (either sign), dropped leaves messages
    out; the other topics' jitter is what it is without them."""
    plain = write_ros2_log(tmp_path / "plain.mcap", frame, seed=5)
    shifted = write_ros2_log(tmp_path / "shifted.mcap", frame, seed=5, offsets_s={"p1": 2.5e-4, "u": -3e-4},
                             dropped={"p2": [3, 10]})
    def times(path):
        out = {}
        for topic, _, m, d in read_all(path, decoded=True)[2]:
            out.setdefault(topic, []).append((m.log_time, d))
        return out
    a, b = times(plain), times(shifted)
    for name in SIGNALS:
        topic = ROS2_SIGNALS[name].topic
        ta = np.array([lt for lt, _ in a[topic]])
        tb = np.array([lt for lt, _ in b[topic]])
        if name == "p2":
            np.testing.assert_array_equal(tb, np.delete(ta, [3, 10]))
            assert [d.fluid_pressure for _, d in b[topic]] == np.delete(frame["p2"].to_numpy(), [3, 10]).tolist()
        else:
            np.testing.assert_array_equal(tb - ta, {"p1": 250_000, "u": -300_000}.get(name, 0))
    all_times = [m.log_time for _, _, m, _ in read_all(shifted, decoded=True)[2]]
    assert all_times == sorted(all_times)


def test_ros2_log_is_seeded(tmp_path, frame):
    a = write_ros2_log(tmp_path / "a.mcap", frame, seed=1).read_bytes()
    assert write_ros2_log(tmp_path / "b.mcap", frame, seed=1).read_bytes() == a
    assert write_ros2_log(tmp_path / "c.mcap", frame, seed=2).read_bytes() != a


def test_ros2_units_and_temperature(tmp_path, frame):
    hot = frame.assign(T=300.0 + 0 * frame["t"])
    path = write_ros2_log(tmp_path / "u.mcap", hot, units={"p1": (1e5, 0.0), "u": (1.0, -5.0)}, topics={"u": "/valve"})
    _, _, messages = read_all(path, decoded=True)
    first = {topic: d for topic, _, _, d in reversed(messages)}
    assert first["/rig/chamber1/pressure"].fluid_pressure == pytest.approx(frame["p1"][0] / 1e5, rel=1e-15)
    assert first["/valve"].data == pytest.approx(frame["u"][0] + 5.0, rel=1e-15)
    assert first["/rig/supply/temperature"].temperature == pytest.approx(300.0 - 273.15)


def test_ros2_rig_toml(frame):
    text = ros2_rig_toml(SIGNALS, rig=RigGeometry.paper().replace(stroke=0.5), units={"p1": (1e5, 0.0), "u": (1.0, -5.0)},
                         topics={"u": "/valve"}, controller={"KD": 40.0, "friction_compensation": True},
                         time="header.stamp")
    data = tomllib.loads(text)
    assert data["rig"]["stroke"] == 0.5
    assert data["signals"]["y"] == {"topic": "/rig/cylinder/joint_states", "field": "position[0]", "time": "header.stamp"}
    assert data["signals"]["p1"]["scale"] == 1e5
    assert data["signals"]["u"] == {"topic": "/valve", "field": "data", "offset": -5.0}
    assert data["controller"] == {"KD": 40.0, "friction_compensation": True}
    assert tomllib.loads(ros2_rig_toml(("y", "T")))["signals"]["T"]["offset"] == 273.15


@pytest.mark.parametrize(
    "kwargs, message",
    [({"jitter_s": 2e-3}, "must stay below the sample interval"),
     ({"jitter_s": -1.0}, "jitter_s: expected a non-negative finite number \\[s\\], found -1.0"),
     ({"units": {"q": (1.0, 0.0)}}, "units: unknown signal 'q'"),
     ({"units": {"p1": (0.0, 0.0)}}, "units\\['p1'\\] scale: expected a finite non-zero number, found 0.0"),
     ({"units": {"p1": (1.0, float("nan"))}}, "units\\['p1'\\] offset: expected a finite number, found nan"),
     ({"units": {"p1": ("1e5", 0.0)}}, "units\\['p1'\\] scale: expected a finite number, found '1e5'"),
     ({"topics": {"p1": "/same", "p2": "/same"}}, "every signal needs its own topic"),
     ({"offsets_s": {"q": 1e-4}}, "offsets_s: unknown signal 'q'"),
     ({"offsets_s": {"p1": float("inf")}}, "offsets_s\\['p1'\\]: expected a finite number"),
     ({"dropped": {"p1": [-1]}}, "dropped\\['p1'\\]: expected sample indices in 0..")],
)
def test_ros2_writer_rejects_bad_arguments(tmp_path, frame, kwargs, message):
    with pytest.raises(InputError, match=message):
        write_ros2_log(tmp_path / "x.mcap", frame, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_example_frame_is_seeded():
    pd.testing.assert_frame_equal(example_frame(0.5, seed=3), example_frame(0.5, seed=3))
    a, b = example_frame(0.5, seed=3), example_frame(0.5, seed=4)
    assert list(a.columns) == ["t", "y", "p1", "p2", "ps", "u", "y_ref"] and not a["y"].equals(b["y"])
