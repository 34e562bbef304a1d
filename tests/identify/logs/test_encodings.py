"""More encodings (issue 11 item 4): protobuf and ROS 1 logs, each written with that
library's own writer, read through the mcap decoder factories with the same field paths give
the same frame as the same signals logged as JSON."""

from __future__ import annotations

import pandas as pd
import pytest
from log_fixtures import frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.identify.logs import read_logs

ROS1_SAMPLE = "float64 v\n"
ROS1_STAMPED = "Header header\nfloat64[] position\n================================================================================\n" \
               "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"


def proto_classes():
    """Sample {double v = 1} and Stamped {Time stamp = 1; repeated double position = 2},
    built from descriptors (no protoc here)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fdp = descriptor_pb2.FileDescriptorProto(name="servopneu_test/samples.proto", package="servopneu_test",
                                             syntax="proto3")
    F = descriptor_pb2.FieldDescriptorProto
    sample = fdp.message_type.add(name="Sample")
    sample.field.add(name="v", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    time = fdp.message_type.add(name="Time")
    time.field.add(name="seconds", number=1, type=F.TYPE_INT64, label=F.LABEL_OPTIONAL)
    time.field.add(name="nanos", number=2, type=F.TYPE_INT32, label=F.LABEL_OPTIONAL)
    stamped = fdp.message_type.add(name="Stamped")
    stamped.field.add(name="stamp", number=1, type=F.TYPE_MESSAGE, type_name=".servopneu_test.Time", label=F.LABEL_OPTIONAL)
    stamped.field.add(name="position", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return tuple(message_factory.GetMessageClass(pool.FindMessageTypeByName(f"servopneu_test.{n}"))
                 for n in ("Sample", "Stamped"))


def events(streams):
    """(log time, topic, index) of every message, in log-time order."""
    return sorted((t, topic, i) for topic, (times, _) in streams.items() for i, t in enumerate(times))


def test_protobuf_log_gives_the_json_frame(tmp_path, frame):
    from mcap_protobuf.writer import Writer

    Sample, _ = proto_classes()
    streams = frame_streams(frame)
    rig = rig_toml(tmp_path, json_rig_text())
    reference = read_logs(write_json_streams(tmp_path / "json.mcap", streams), rig)
    path = tmp_path / "proto.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh)
        for t, topic, i in events(streams):
            # v = 0.0 is not on the wire in proto3: the decoder must still give the field
            writer.write_message(topic, Sample(v=streams[topic][1][i]["v"]), log_time=t, publish_time=t)
        writer.finish()
    got = read_logs(path, rig)
    pd.testing.assert_frame_equal(got, reference)


def test_ros1_log_gives_the_json_frame(tmp_path, frame):
    from mcap_ros1._vendor.genpy import dynamic
    from mcap_ros1.writer import Writer

    Sample = dynamic.generate_dynamic("servopneu_test/Sample", ROS1_SAMPLE)["servopneu_test/Sample"]
    streams = frame_streams(frame)
    rig = rig_toml(tmp_path, json_rig_text())
    reference = read_logs(write_json_streams(tmp_path / "json.mcap", streams), rig)
    path = tmp_path / "ros1.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh)
        for t, topic, i in events(streams):
            writer.write_message(topic, Sample(v=streams[topic][1][i]["v"]), log_time=t, publish_time=t)
        writer.finish()
    pd.testing.assert_frame_equal(read_logs(path, rig), reference)


@pytest.mark.parametrize("encoding", ["protobuf", "ros1"])
def test_nested_fields_and_stamps(tmp_path, frame, encoding):
    """``position[0]`` and a stamp field as ``time`` (ROS 1 ``header.stamp`` secs/nsecs,
    protobuf ``stamp`` seconds/nanos) read as they do in JSON."""
    streams = frame_streams(frame)
    shift = 2_000_000  # header stamps 2 ms before the log times: the frame follows the stamps
    json_streams = {topic: (times, [{"header": {"stamp": {"sec": (t - shift) // 10**9, "nanosec": (t - shift) % 10**9}},
                                     "position": [m["v"]]} for t, m in zip(times, msgs)])
                    for topic, (times, msgs) in streams.items()}
    text = "".join(f'[signals.{t[3:]}]\ntopic = "{t}"\nfield = "position[0]"\ntime = "header.stamp"\n' for t in streams)
    rig = rig_toml(tmp_path, text)
    reference = read_logs(write_json_streams(tmp_path / "json.mcap", json_streams), rig)
    path = tmp_path / f"{encoding}.mcap"
    with open(path, "wb") as fh:
        if encoding == "protobuf":
            from mcap_protobuf.writer import Writer

            _, Stamped = proto_classes()

            def make(t, v):
                return Stamped(stamp={"seconds": (t - shift) // 10**9, "nanos": (t - shift) % 10**9}, position=[v])
        else:
            from mcap_ros1._vendor.genpy import Time, dynamic
            from mcap_ros1.writer import Writer

            Stamped = dynamic.generate_dynamic("servopneu_test/Stamped", ROS1_STAMPED)["servopneu_test/Stamped"]
            Header = dynamic.generate_dynamic("servopneu_test/Stamped", ROS1_STAMPED)["std_msgs/Header"]

            def make(t, v):
                return Stamped(header=Header(stamp=Time((t - shift) // 10**9, (t - shift) % 10**9)), position=[v])
        writer = Writer(fh)
        for t, topic, i in events(streams):
            writer.write_message(topic, make(t, streams[topic][1][i]["v"]), log_time=t, publish_time=t)
        writer.finish()
    if encoding == "protobuf":  # the protobuf message has its stamp at the top
        rig = rig_toml(tmp_path, text.replace('time = "header.stamp"', 'time = "stamp"'), "proto.toml")
    got = read_logs(path, rig)
    pd.testing.assert_frame_equal(got, reference)
    first = min(times[0] for times, _ in streams.values())
    assert got.attrs["t0_ns"] == reference.attrs["t0_ns"] == first - shift  # the stamps, not the log times
