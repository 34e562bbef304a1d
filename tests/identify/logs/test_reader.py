"""Reading logs: round trips, fast decoding equal to the generic decoders, alignment."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from log_fixtures import (
    POINT_STAMPED,
    SIGNALS,
    frame_streams,
    json_rig_text,
    rig_toml,
    write_json_streams,
    write_ros2_streams,
)
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.decoder import DecoderFactory

from servopneu.datasets.logformat import DEFAULT_START_NS, MSGDEFS, ros2_rig_toml, write_log, write_ros2_log
from servopneu.identify import LogWarning, read_log_set, read_logs
from servopneu.identify.logs.container import read_mcap
from servopneu.identify.logs.decode import ChannelDecoder
from servopneu.identify.logs.fieldpath import FieldPath

FIELDS = {"y": "position[0]", "p1": "fluid_pressure", "p2": "fluid_pressure", "ps": "fluid_pressure",
          "u": "data", "y_ref": "data"}


def generic_topics(path) -> dict[str, tuple[np.ndarray, list]]:
    """Every topic through mcap's own reader and the mcap_ros2 decoder: (log times, messages)."""
    out: dict[str, tuple[list, list]] = {}
    with open(path, "rb") as fh:
        for _, channel, message, decoded in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            times, msgs = out.setdefault(channel.topic, ([], []))
            times.append(message.log_time)
            msgs.append(decoded)
    return {topic: (np.asarray(times, dtype=np.int64), msgs) for topic, (times, msgs) in out.items()}


def test_workbench_log_round_trip(workbench_log, frame, rig):
    df = read_logs(workbench_log)
    assert list(df.columns) == ["t", *SIGNALS]
    assert len(df) == len(frame)
    for name in SIGNALS:
        np.testing.assert_array_equal(df[name].to_numpy(), frame[name].to_numpy())
    np.testing.assert_allclose(df["t"].to_numpy(), frame["t"].to_numpy(), rtol=0, atol=1e-9)
    attrs = df.attrs
    assert attrs["source"] == str(workbench_log)
    assert attrs["rig"] == rig.to_dict()
    assert attrs["experiment"] == {"kind": "tracking", "truth": {"Fc": 20.5}}
    assert attrs["t0_ns"] == DEFAULT_START_NS
    assert attrs["sample_period"] == pytest.approx(1e-3, abs=1e-12)
    assert attrs["gaps"] == [] and attrs["damage"] == []
    assert attrs["mapping"].startswith("layout servopneu.log/")
    assert attrs["signals"]["p1"]["topic"] == "/servopneu/pressures"
    assert all(lag["max"] == 0.0 for lag in attrs["lags"].values())


def test_ros2_fast_decoding_equals_mcap_ros2(ros2_log):
    """Container parsing and fast CDR decoding against mcap's reader + mcap_ros2, exactly."""
    log, _ = ros2_log
    reference = generic_topics(log)
    data = read_mcap(log)
    fast = ChannelDecoder(data)
    for cid, channel in data.channels.items():
        times, messages = reference[channel.topic]
        name = next(n for n, s in zip(SIGNALS, ["joint_states", "chamber1", "chamber2", "supply", "valve", "reference"])
                    if s in channel.topic)
        path = FieldPath.parse(FIELDS[name])
        assert fast._fast(cid, path) is not None, channel.topic  # the fast path is taken
        np.testing.assert_array_equal(data.messages[cid].log_time, times)
        np.testing.assert_array_equal(fast.values(cid, path), [path.resolve(m) for m in messages])
        if name != "u" and name != "y_ref":
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in messages]
            np.testing.assert_array_equal(fast.stamps(cid, "x", FieldPath.parse("header.stamp")), stamps)
            np.testing.assert_array_equal(fast.values(cid, FieldPath.parse("header.stamp.nanosec")),
                                          [m.header.stamp.nanosec for m in messages])


def test_ros2_read_is_zero_order_hold_on_y_times(ros2_log):
    log, rig_file = ros2_log
    df = read_logs(log, rig_file, align="hold")
    reference = generic_topics(log)
    y_times, y_msgs = reference["/rig/cylinder/joint_states"]
    base = pd.DataFrame({"ns": y_times, "y": [m.position[0] for m in y_msgs]})
    topics = {"p1": "/rig/chamber1/pressure", "p2": "/rig/chamber2/pressure", "ps": "/rig/supply/pressure",
              "u": "/rig/valve/command", "y_ref": "/rig/reference/position"}
    for name, topic in topics.items():
        times, msgs = reference[topic]
        values = [m.fluid_pressure if hasattr(m, "fluid_pressure") else m.data for m in msgs]
        base = pd.merge_asof(base, pd.DataFrame({"ns": times, name: values}), on="ns", direction="backward")
    expected = base.dropna().reset_index(drop=True)
    assert df.attrs["base"] == "y"
    assert len(df) == len(expected) and df.attrs["trimmed"]["start"] == len(base) - len(expected)
    for name in SIGNALS:
        np.testing.assert_array_equal(df[name].to_numpy(), expected[name].to_numpy(), err_msg=name)
    np.testing.assert_array_equal(df["t"].to_numpy(), (expected["ns"] - expected["ns"][0]).to_numpy() / 1e9)
    assert df.attrs["t0_ns"] == expected["ns"][0]
    assert df.attrs["gaps"] == []
    assert 0 < df.attrs["lags"]["p1"]["median"] < 1e-3 and df.attrs["lags"]["p1"]["max"] < 2e-3
    assert df.attrs["lags"]["p1"]["align"] == "hold" and df.attrs["align"] == "hold"


def test_fast_and_generic_paths_give_the_same_frame(ros2_log, workbench_log):
    log, rig_file = ros2_log
    pd.testing.assert_frame_equal(read_logs(log, rig_file), read_logs(log, rig_file, fast=False))
    pd.testing.assert_frame_equal(read_logs(workbench_log), read_logs(workbench_log, fast=False))


def test_header_stamps_as_time_base(tmp_path, ros2_log, frame):
    log, _ = ros2_log
    rig_file = rig_toml(tmp_path, ros2_rig_toml(SIGNALS, time="header.stamp"))
    df = read_logs(log, rig_file)
    # y, p1, p2, ps carry the sample time in their header, u and y_ref arrive up to 0.3 ms after
    # it (log_time): all belong to the same tick, exactly the written frame
    assert len(df) == len(frame)
    for name in SIGNALS:
        np.testing.assert_array_equal(df[name].to_numpy(), frame[name].to_numpy(), err_msg=name)
    np.testing.assert_allclose(df["t"].to_numpy(), frame["t"].to_numpy(), atol=1e-9)
    assert df.attrs["lags"]["u"]["align"] == "tick" and 0 < df.attrs["lags"]["u"]["median"] < 3e-4
    held = read_logs(log, rig_file, align="hold")
    assert len(held) == len(frame) - 1  # u, y_ref (log_time, later than the stamp) have no value at t=0
    for name in ("y", "p1", "p2", "ps"):
        np.testing.assert_array_equal(held[name].to_numpy(), frame[name].to_numpy()[1:])
    # u, y_ref are held: the value logged just before each sample time is the previous sample's
    np.testing.assert_array_equal(held["u"].to_numpy(), frame["u"].to_numpy()[:-1])
    np.testing.assert_allclose(held["t"].to_numpy(), frame["t"].to_numpy()[1:] - frame["t"][1], atol=1e-9)


def test_scale_and_offset_applied(tmp_path, frame):
    units = {"y": (1e-3, 0.0), "p1": (1e5, 0.0), "p2": (1e5, 0.0), "ps": (1e3, 0.0), "u": (1.0, -5.0)}
    log = write_ros2_log(tmp_path / "raw.mcap", frame, units=units, seed=3)
    raw = generic_topics(log)
    assert raw["/rig/valve/command"][1][0].data == pytest.approx(frame["u"][0] + 5.0)
    assert raw["/rig/chamber1/pressure"][1][0].fluid_pressure == pytest.approx(frame["p1"][0] / 1e5)
    df = read_logs(log, rig_toml(tmp_path, ros2_rig_toml(SIGNALS, units=units, time="header.stamp")))
    for name in ("y", "p1", "p2", "ps"):
        np.testing.assert_allclose(df[name].to_numpy(), frame[name].to_numpy(), rtol=1e-14)
    np.testing.assert_allclose(df["u"].to_numpy(), frame["u"].to_numpy(), rtol=1e-12, atol=1e-14)
    assert df.attrs["signals"]["p1"]["scale"] == 1e5 and df.attrs["signals"]["u"]["offset"] == -5.0


def test_unknown_types_use_the_generic_decoder(tmp_path, frame):
    """PointStamped (no fast layout) and a two-joint JointState (fast layout declines)."""
    ns = (np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS).tolist()
    stamp = {"sec": 0, "nanosec": 0}
    streams = [
        ("/y", "geometry_msgs/msg/PointStamped", POINT_STAMPED, ns,
         [{"header": {"stamp": stamp, "frame_id": "a"}, "point": {"x": v, "y": 0.0, "z": 0.0}} for v in frame["y"]]),
        ("/joints", "sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"], ns,
         [{"header": {"stamp": stamp, "frame_id": ""}, "name": ["a", "b"], "position": [0.0, v], "velocity": [],
           "effort": []} for v in frame["p1"]]),
    ] + [(f"/{n}", "std_msgs/msg/Float64", MSGDEFS["std_msgs/msg/Float64"], ns, [{"data": v} for v in frame[n]])
         for n in ("p2", "u")]
    log = write_ros2_streams(tmp_path / "odd.mcap", streams)
    text = ('[signals.y]\ntopic = "/y"\nfield = "point.x"\n[signals.p1]\ntopic = "/joints"\nfield = "position[1]"\n'
            '[signals.p2]\ntopic = "/p2"\nfield = "data"\n[signals.u]\ntopic = "/u"\nfield = "data"\n')
    df = read_logs(log, rig_toml(tmp_path, text))
    for name in ("y", "p1", "p2", "u"):
        np.testing.assert_array_equal(df[name].to_numpy(), frame[name].to_numpy())
    data = read_mcap(log)
    decoder = ChannelDecoder(data)
    ids = {c.topic: cid for cid, c in data.channels.items()}
    assert decoder._fast(ids["/y"], FieldPath.parse("point.x")) is None
    assert decoder._fast(ids["/joints"], FieldPath.parse("position[1]")) is None
    assert decoder._fast(ids["/p2"], FieldPath.parse("data")) is not None


@pytest.mark.parametrize(
    "compression, chunked, indexed",
    [(CompressionType.ZSTD, True, True), (CompressionType.LZ4, True, True), (CompressionType.NONE, True, True),
     (CompressionType.ZSTD, True, False), (CompressionType.NONE, False, True), (CompressionType.NONE, False, False)],
)
def test_container_variants_read_alike(tmp_path, frame, compression, chunked, indexed):
    log = write_json_streams(tmp_path / "v.mcap", frame_streams(frame), compression=compression,
                             chunked=chunked, indexed=indexed)
    df = read_logs(log, rig_toml(tmp_path, json_rig_text()))
    for name in SIGNALS:
        np.testing.assert_array_equal(df[name].to_numpy(), frame[name].to_numpy())
    assert df.attrs["damage"] == []


@pytest.mark.parametrize("align, dropped, last_kept", [("tick", 199, 1.0), ("hold", 196, 1.003)])
def test_gap_on_a_non_base_topic_drops_rows_and_warns(tmp_path, frame, align, dropped, last_kept):
    """p1 misses 199 ticks (1.001-1.199 s): paired, every tick of the gap goes; held, the first
    3 periods of it are held and the rest goes."""
    log = write_json_streams(tmp_path / "gap.mcap", frame_streams(frame, drop={"p1": (1.0, 1.2)}))
    with pytest.warns(LogWarning, match=rf"p1 on /x/p1: 1 gap\(s\).*the longest 0\.2 s from t = 1 s; {dropped} rows dropped"):
        df = read_logs(log, rig_toml(tmp_path, json_rig_text()), align=align)
    gaps = df.attrs["gaps"]
    assert len(gaps) == 1
    gap = gaps[0]
    assert (gap["kind"], gap["signal"], gap["topic"]) == ("gap", "p1", "/x/p1")
    assert gap["start"] == pytest.approx(1.0) and gap["end"] == pytest.approx(1.2) and gap["rows_dropped"] == dropped
    t = df["t"].to_numpy()
    assert not np.any((t > last_kept + 1e-4) & (t < 1.2))  # rows in the gap are dropped ...
    kept = frame.set_index(np.round(frame["t"] * 1e9).astype(np.int64))
    rows = kept.loc[np.round(t * 1e9).astype(np.int64)]
    np.testing.assert_array_equal(df["y"].to_numpy(), rows["y"].to_numpy())  # ... and nothing interpolated
    assert len(df) == len(frame) - dropped


def test_gap_on_the_base_topic_is_reported(tmp_path, frame):
    log = write_json_streams(tmp_path / "gap.mcap", frame_streams(frame, drop={"y": (2.0, 2.5)}))
    with pytest.warns(LogWarning, match="y on /x/y"):
        df = read_logs(log, rig_toml(tmp_path, json_rig_text()))
    (gap,) = df.attrs["gaps"]
    assert gap["signal"] == "y" and gap["duration"] == pytest.approx(0.5) and gap["rows_dropped"] == 0
    assert len(df) == len(frame) - 499


def test_rate_change_is_reported(tmp_path, frame):
    streams = frame_streams(frame)
    times, messages = streams["/x/p2"]
    slow = [k for k, t in enumerate(times) if not (1.0e9 <= t - DEFAULT_START_NS < 2.0e9 and k % 2)]
    streams["/x/p2"] = ([times[k] for k in slow], [messages[k] for k in slow])
    log = write_json_streams(tmp_path / "rate.mcap", streams)
    with pytest.warns(LogWarning, match=r"p2 on /x/p2: the rate changes: period 2 ms"):
        df = read_logs(log, rig_toml(tmp_path, json_rig_text()))
    changes = [g for g in df.attrs["gaps"] if g["kind"] == "rate-change"]
    assert len(changes) == 1 and changes[0]["local_period"] == pytest.approx(2e-3)
    assert 0.9 <= changes[0]["start"] <= 1.1 and 1.9 <= changes[0]["end"] <= 2.1
    assert len(df) == len(frame)  # a slower topic is held, not dropped


def test_optional_and_required_signals(tmp_path, frame, rig):
    log = write_log(tmp_path / "valve.mcap", frame[["t", "p1", "p2", "u"]], rig, {"kind": "valve-step", "clamp_position": 0.5})
    df = read_logs(log, require=("p1", "p2", "u"))
    assert list(df.columns) == ["t", "p1", "p2", "u"]
    # no y: the required signal with the shortest period, the first of equals (align.choose_base)
    assert df.attrs["base"] == "p1" and df.attrs["experiment"]["clamp_position"] == 0.5


def test_several_logs(ros2_log, workbench_log):
    log, rig_file = ros2_log
    frames = read_logs([workbench_log, workbench_log])
    assert isinstance(frames, list) and len(frames) == 2
    pd.testing.assert_frame_equal(frames[0], frames[1])
    (one,) = read_log_set([log], rig_file)
    assert one.attrs["mapping"] == f"rig file {rig_file}"


def test_rig_file_rig_wins_over_embedded(tmp_path, workbench_log, rig):
    df = read_logs(workbench_log, rig_toml(tmp_path, "[rig]\nstroke = 0.8\n"))
    assert df.attrs["rig"]["stroke"] == 0.8 and df.attrs["mapping"].startswith("layout")
    # a rig file without [rig] (say, only [controller]) keeps the log's own rig
    df = read_logs(workbench_log, rig_toml(tmp_path, "[controller]\nKD = 30.0\n", "ctl.toml"))
    assert df.attrs["rig"] == rig.to_dict()


def test_no_warnings_for_a_clean_log(ros2_log):
    log, rig_file = ros2_log
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_logs(log, rig_file)


def test_metadata_is_json(workbench_log):
    data = read_mcap(workbench_log)
    assert json.loads(data.metadata["servopneu.layout"]["version"]) == 1


def test_publish_time_as_time_source(tmp_path, frame):
    log = write_json_streams(tmp_path / "p.mcap", frame_streams(frame), publish_lead_ns=250_000)
    overrides = {n: 'time = "publish_time"' for n in SIGNALS}
    df = read_logs(log, rig_toml(tmp_path, json_rig_text(**overrides)))
    assert df.attrs["t0_ns"] == DEFAULT_START_NS - 250_000 and df.attrs["signals"]["u"]["time"] == "publish_time"
    np.testing.assert_array_equal(df["p1"].to_numpy(), frame["p1"].to_numpy())


def test_bursty_delivery_hint_and_header_stamps(tmp_path, frame):
    """p1 arrives in bursts of 10 every 10 ms: in log time that is gaps; its stamps are regular."""
    streams = frame_streams(frame)
    ns = np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS
    arrival = (ns // 10_000_000 + 1) * 10_000_000 + (np.arange(len(ns)) % 10) * 1000
    streams["/x/p1"] = (arrival.tolist(), [{"v": v, "stamp": {"sec": int(t // 10**9), "nsec": int(t % 10**9)}}
                                            for v, t in zip(frame["p1"], ns)])
    log = write_json_streams(tmp_path / "b.mcap", streams)
    with pytest.warns(LogWarning, match=r'p1 on /x/p1: \d+ gap.*arrive in bursts.*set time = "header.stamp" in \[signals.p1\]'):
        read_logs(log, rig_toml(tmp_path, json_rig_text()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        df = read_logs(log, rig_toml(tmp_path, json_rig_text(p1='time = "stamp"')))
    np.testing.assert_array_equal(df["p1"].to_numpy(), frame["p1"].to_numpy())
