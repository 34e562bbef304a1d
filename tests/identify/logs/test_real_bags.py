"""Recordings written by real recorders (data/real-bags, README there): each is read with the
counts its metadata (or an independent reader) gives, or refused with one line that names it and
says what to do; none gives a traceback through ``identify inspect`` or ``--json``."""

from __future__ import annotations

import json
import shutil
import sqlite3
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from log_fixtures import rig_toml

from servopneu.identify import cli
from servopneu.identify.logs import LogError, LogWarning, inspect_log, read_logs
from servopneu.identify.logs.sources import read_source

DATA = Path(__file__).parent / "data" / "real-bags"
PJ_BAG = DATA / "plotjuggler" / "rosbag2_test"
UNKNOWN_TYPES = DATA / "rosbag2-sqlite3" / "convert_a"
TALKER = DATA / "rosbag2-sqlite3" / "talker"
NO_METADATA = DATA / "rosbag2-sqlite3" / "reindex_test_bags" / "multiple_files"
ZSTD_FILES = DATA / "wbag_zstd"
JOINT_STATE = DATA / "plotjuggler" / "fake_joint_state.bag"
CONNECTIONS = DATA / "rosbag2-ros1" / "test_bag_multiple_connections.bag"
ALL = [PJ_BAG, UNKNOWN_TYPES, TALKER, NO_METADATA, ZSTD_FILES, JOINT_STATE, CONNECTIONS]

RIG = """[rig]
piston_area = 4.19e-4
stroke = 1.0
dead_volume_1 = 1.96e-6
dead_volume_2 = 4.91e-6
moving_mass = 2.9
supply_pressure = 7.0e5
temperature = 293.15
"""


def signals_toml(mapping: dict[str, tuple[str, str, float, float]], time: str = "log_time") -> str:
    """[signals.*] of (topic, field, scale, offset) per signal."""
    return RIG + "".join(f'[signals.{name}]\ntopic = "{topic}"\nfield = "{field}"\nscale = {scale!r}\noffset = {offset!r}\n'
                         f'time = "{time}"\n' for name, (topic, field, scale, offset) in mapping.items())


def metadata_counts(bag: Path) -> dict[str, int]:
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}


def topic_counts(path: Path) -> dict[str, int]:
    data = read_source(path)
    counts: dict[str, int] = {}
    for cid, channel in data.channels.items():
        counts[channel.topic] = counts.get(channel.topic, 0) + data.count(cid)
    return counts


def sqlite_counts(bag: Path) -> dict[str, int]:
    """Messages per topic, counted by SQLite itself in every .db3 of a folder."""
    counts: dict[str, int] = {}
    for db in sorted(bag.glob("*.db3")):
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
            for name, n in con.execute("SELECT topics.name, count(messages.id) FROM topics "
                                       "LEFT JOIN messages ON messages.topic_id = topics.id GROUP BY topics.id"):
                counts[name] = counts.get(name, 0) + n
    return counts


def run(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_no_recording_gives_a_traceback(path, capsys):
    """identify inspect: exit 0 with a report, or 2 with one line naming the log; --json prints
    its document either way."""
    for extra in ([], ["--json"]):
        status, out, err = run(capsys, "inspect", path, *extra)
        assert "Traceback" not in err and status in (0, 2), err
        if status == 2:
            assert err.count("\n") == 1 and str(path) in err, err
        else:
            assert err == ""
        if extra:
            doc = json.loads(out)
            assert doc["format"] == "servopneu.inspect/1" and [log["path"] for log in doc["logs"]] == [str(path)]


def test_the_command_reads_them_all():
    """The installed command as a user runs it, on every recording at once: the readable ones
    reported, the one without metadata.yaml refused in one line, exit 2, the JSON document whole."""
    done = subprocess.run([sys.executable, "-m", "servopneu.identify", "inspect", *map(str, ALL), "--json"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "ros2 bag reindex" in done.stderr, done.stderr
    logs = json.loads(done.stdout)["logs"]
    assert [log["path"] for log in logs] == [str(p) for p in ALL]
    assert [log["messages"] for log in logs] == [4695, 150, 20, None, 6074, 2725, 6]


def test_pre_iron_sqlite_bag_decodes_header_stamps_as_rosbags_does(tmp_path, capsys):
    """PlotJuggler's SQLite3 bag stores no message definitions: they are generated in ROS 2
    syntax (a Header's stamp is builtin_interfaces/Time, not ROS 1 'time'), and the mapped values
    and header stamps equal what rosbags' own deserialiser gives for every message."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    assert topic_counts(PJ_BAG) == metadata_counts(PJ_BAG) == sqlite_counts(PJ_BAG)
    mapping = {"y": ("/pose", "pose.position.x", 0.4, 0.5), "p1": ("/imu", "orientation.x", 1e5, 3e5),
               "p2": ("/battery", "voltage", 1e5, 2e5), "u": ("/imu", "linear_acceleration.x", 0.01, 0.0)}
    rig = rig_toml(tmp_path, signals_toml(mapping, time="header.stamp"))
    frame = read_logs(PJ_BAG, rig)
    assert len(frame) == 1565  # the three topics share their header stamps: one row per stamp

    store = get_typestore(Stores.ROS2_FOXY)  # the bag's own recorder was Foxy's
    expected: dict[str, dict[int, float]] = {name: {} for name in mapping}
    with Reader(next(PJ_BAG.glob("*.db3"))) as reader:
        for conn, _, raw in reader.messages():
            message = store.deserialize_cdr(raw, conn.msgtype)
            stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
            for name, (topic, field, scale, offset) in mapping.items():
                if conn.topic == topic:
                    value = message
                    for part in field.split("."):
                        value = getattr(value, part)
                    expected[name][stamp] = value * scale + offset
    stamps = frame.attrs["t0_ns"] + np.round(frame["t"].to_numpy() * 1e9).astype(np.int64)
    for name in mapping:
        assert set(stamps) <= set(expected[name])
        np.testing.assert_array_equal(frame[name].to_numpy(), [expected[name][int(s)] for s in stamps], err_msg=name)

    status, out, err = run(capsys, "inspect", PJ_BAG, "--rig", rig, "--check")
    assert status == 0 and err == "", err
    assert "ROS 2 bag, sqlite3 storage, 1 split" in out and "message definitions: generated from rosbags' ROS 2" in out
    assert "read by a full scan" not in out and "check: ok: 1565 rows" in out


def test_unknown_types_are_listed_and_refused_only_when_mapped(tmp_path, capsys):
    """test_msgs types are unknown to rosbags: the topics are listed with their counts and
    marked undecodable; --json prints its document; only a signal mapped on them is an error."""
    assert topic_counts(UNKNOWN_TYPES) == metadata_counts(UNKNOWN_TYPES) == {"a_empty": 100, "b_basictypes": 50}
    status, out, err = run(capsys, "inspect", UNKNOWN_TYPES, "--json")
    assert status == 0 and err == ""
    topics = {t["topic"]: t for t in json.loads(out)["logs"][0]["topics"]}
    assert topics["b_basictypes"]["messages"] == 50 and topics["b_basictypes"]["schema"] == "test_msgs/msg/BasicTypes"
    assert "rosbags does not know the type" in topics["b_basictypes"]["undecodable"]

    field = ("b_basictypes", "float64_value", 1.0, 0.0)
    rig = rig_toml(tmp_path, signals_toml({"y": field, "p1": field, "p2": field, "u": field}))
    status, out, err = run(capsys, "inspect", UNKNOWN_TYPES, "--rig", rig)
    assert status == 2 and err.count("\n") == 1 and "y (undecodable)" in err
    assert "UNDECODABLE: the bag stores no definition of test_msgs/msg/BasicTypes" in out
    with pytest.raises(LogError, match=r"y on b_basictypes .*cannot be decoded: the bag stores no definition") as info:
        read_logs(UNKNOWN_TYPES, rig)
    assert "\n" not in str(info.value)


def test_messages_are_read_whatever_their_qos(tmp_path):
    """The talker bag's QoS in metadata.yaml differs from the .db3's: all 20 messages are read,
    as SQLite counts them; a count that differs from metadata.yaml's is a warning naming the topic."""
    assert topic_counts(TALKER) == metadata_counts(TALKER) == sqlite_counts(TALKER) == {
        "/topic": 10, "/rosout": 10, "/parameter_events": 0}
    # its stored definitions of rcl_interfaces/msg/Log and ParameterEvent are cut short ("uint8 level"):
    # they do not decode its messages, and generated ones are used
    assert "not those of rcl_interfaces/msg/Log, rcl_interfaces/msg/ParameterEvent" in read_source(TALKER).notes[0]
    changed = shutil.copytree(TALKER, tmp_path / "talker")
    meta = changed / "metadata.yaml"
    meta.write_text(meta.read_text().replace("      message_count: 10\n", "      message_count: 12\n", 1))
    assert read_source(changed).warnings == ["topic /topic: metadata.yaml counts 12 messages, the sqlite3 splits hold 10"]
    mapping = {"y": ("/rosout", "level", 0.01, 0.0), "p1": ("/rosout", "line", 1e4, 0.0),
               "p2": ("/rosout", "level", 1e4, 0.0), "u": ("/rosout", "level", 0.1, 0.0)}
    rig = rig_toml(tmp_path, signals_toml(mapping))
    with pytest.warns(LogWarning, match=r"talker: topic /topic: metadata\.yaml counts 12 messages"):
        frame = read_logs(changed, rig)
    # rcl_interfaces/Log of the talker's node: level INFO (20) from line 38, ten times
    assert len(frame) == 10 and set(frame["y"]) == {0.2} and set(frame["p1"]) == {3.8e5}


def test_db3_folder_without_metadata_says_reindex(tmp_path, capsys):
    with pytest.raises(LogError, match=r"multiple_files: a ROS 2 bag folder without metadata\.yaml \(3 \.db3 splits.*"
                                       r"ros2 bag reindex .*multiple_files") as info:
        read_logs(NO_METADATA)
    assert "\n" not in str(info.value)
    with pytest.raises(LogError, match=r"multiple_files_1\.db3: a split of a ROS 2 bag .* whose folder has no metadata\.yaml: "
                                       r"write it with: ros2 bag reindex"):
        read_logs(NO_METADATA / "multiple_files_1.db3")
    status, out, err = run(capsys, "inspect", NO_METADATA, TALKER, "--json")
    assert status == 2 and err.count("\n") == 1 and "ros2 bag reindex" in err
    logs = json.loads(out)["logs"]
    assert [log["messages"] for log in logs] == [None, 20] and "ros2 bag reindex" in logs[0]["problems"][0]
    # with the metadata.yaml that reindexing writes, the three splits are one log
    bag = shutil.copytree(NO_METADATA, tmp_path / "reindexed")
    splits = "".join(f"    - multiple_files_{k}.db3\n" for k in range(3))
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
                                       f"  relative_file_paths:\n{splits}  topics_with_message_count: []\n")
    data = read_source(bag)
    assert topic_counts(bag) == sqlite_counts(NO_METADATA) and data.warnings == []
    assert np.all(np.diff(data.messages[1].log_time) > 0)  # the splits follow each other


def test_file_compressed_mcap_bag_reads_like_its_decompressed_splits(tmp_path, capsys):
    """wbag_zstd: five .mcap.zstd splits (compression_mode FILE): counts and time spans equal
    metadata.yaml's and the mcap library's on the decompressed splits; the size counts the
    compressed files; the metadata.yaml named as a file reads the folder."""
    import zstandard
    from mcap.reader import make_reader

    expected: dict[str, list[int]] = {}
    for split in sorted(ZSTD_FILES.glob("*.mcap.zstd")):
        plain = tmp_path / split.name.removesuffix(".zstd")
        with open(split, "rb") as src, open(plain, "wb") as dst:
            zstandard.ZstdDecompressor().copy_stream(src, dst)
        with open(plain, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                expected.setdefault(channel.topic, []).append(message.log_time)
    assert topic_counts(ZSTD_FILES) == metadata_counts(ZSTD_FILES) == {k: len(v) for k, v in expected.items()}
    status, out, err = run(capsys, "inspect", ZSTD_FILES / "metadata.yaml", "--json")
    assert status == 0 and err == ""
    log = json.loads(out)["logs"][0]
    assert log["size"] == sum(p.stat().st_size for p in ZSTD_FILES.glob("*.mcap.zstd"))
    assert log["messages"] == 6074
    for topic in log["topics"]:
        times = expected[topic["topic"]]
        assert (topic["first_log_time"], topic["last_log_time"], topic["messages"]) == (min(times), max(times), len(times))
    status, out, _ = run(capsys, "inspect", ZSTD_FILES)
    assert status == 0 and "ROS 2 bag, mcap storage, 5 splits, zstd-compressed files" in out


def test_ros1_bag_reads_joint_state_with_header_stamps(tmp_path, capsys):
    """PlotJuggler's ROS 1 bag: JointState position[i] with time = header.stamp (ROS 1
    secs/nsecs); the values and stamps equal rosbags' ROS 1 deserialisation; the count equals
    the bag index's."""
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    field = {"y": (0, 0.2, 0.5), "p1": (1, 1e5, 3e5), "p2": (2, 1e5, 3e5), "u": (3, 1.0, 0.0)}
    rig = rig_toml(tmp_path, signals_toml({n: ("/fake_joints_state", f"position[{k}]", s, o) for n, (k, s, o)
                                           in field.items()}, time="header.stamp"))
    frame = read_logs(JOINT_STATE, rig)
    store = get_typestore(Stores.ROS1_NOETIC)
    stamps, positions = [], []
    with Reader(JOINT_STATE) as reader:
        indexed = sum(c.msgcount for c in reader.connections)
        for conn, _, raw in reader.messages():
            message = store.deserialize_ros1(raw, conn.msgtype)
            stamps.append(message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec)
            positions.append(message.position[:4])
    assert topic_counts(JOINT_STATE) == {"/fake_joints_state": indexed} and indexed == 2725
    order = np.argsort(stamps, kind="stable")
    assert frame.attrs["t0_ns"] == min(stamps) and len(frame) == len(stamps)
    np.testing.assert_array_equal(frame["t"].to_numpy(), (np.asarray(stamps)[order] - min(stamps)) / 1e9)
    for name, (k, scale, offset) in field.items():
        np.testing.assert_array_equal(frame[name].to_numpy(), np.asarray(positions)[order, k] * scale + offset)
    status, out, err = run(capsys, "inspect", JOINT_STATE, "--rig", rig)
    assert status == 0 and err == "" and f"log {JOINT_STATE}: ROS 1 bag," in out
    assert "2725 messages on 1 topic," in out and "sensor_msgs/JointState (ros1msg)" in out


def _ros1_as_mcap(bag: Path, out: Path) -> Path:
    """The ROS 1 bag re-containered as MCAP by the mcap library: one channel per connection
    (caller id in its metadata), the bag's definitions as ros1msg schemas."""
    from mcap.writer import Writer
    from rosbags.rosbag1 import Reader

    with open(out, "wb") as fh, Reader(bag) as reader:
        writer = Writer(fh)
        writer.start("ros1", "test")
        channels = {}
        for conn in reader.connections:
            name = conn.msgtype.replace("/msg/", "/")
            schema = writer.register_schema(name, "ros1msg", conn.msgdef.data.encode())
            channels[conn.id] = writer.register_channel(conn.topic, "ros1", schema, {"callerid": conn.ext.callerid or ""})
        for conn, t, raw in reader.messages():
            writer.add_message(channels[conn.id], t, raw, t)
        writer.finish()
    return out


@pytest.mark.parametrize("container", ["ros1-bag", "mcap"])
def test_one_topic_over_several_connections_is_one_topic(container, tmp_path, capsys):
    """rosbag2's ROS 1 bag puts /int_test_topic and /test_topic on two connections each (and
    its MCAP conversion on two channels): 6 messages on 3 topics, and a signal on one of them
    has 2 messages and 2 rows."""
    log = CONNECTIONS if container == "ros1-bag" else _ros1_as_mcap(CONNECTIONS, tmp_path / "connections.mcap")
    mapping = {name: ("/int_test_topic", "data", scale, offset) for name, scale, offset in
               (("y", 1e-3, 0.0), ("p1", 1e3, 0.0), ("p2", 2e3, 0.0), ("u", 1e-2, 0.0))}
    rig = rig_toml(tmp_path, signals_toml(mapping))
    status, out, err = run(capsys, "inspect", log, "--rig", rig, "--json")
    assert status == 0, err
    doc = json.loads(out)["logs"][0]
    assert doc["messages"] == 6 and {t["topic"]: t["messages"] for t in doc["topics"]} == {
        "/rosout": 2, "/test_topic": 2, "/int_test_topic": 2}
    assert doc["signals"]["y"]["status"].startswith("ok (2 messages")
    status, out, _ = run(capsys, "inspect", log, "--rig", rig)
    assert status == 0 and "6 messages on 3 topics" in out
    frame = read_logs(log, rig)
    np.testing.assert_allclose(frame["y"].to_numpy(), [0.100, 0.150], rtol=1e-15)
    np.testing.assert_allclose(frame["p2"].to_numpy(), [2e5, 3e5], rtol=1e-15)
    assert frame.attrs["signals"]["y"]["messages"] == 2


@pytest.mark.parametrize("target", ["multiple_connections.bag", "talker/talker.db3", "talker/metadata.yaml",
                                    "wbag_zstd/wbag_1.mcap.zstd", "wbag_zstd/metadata.yaml"])
def test_damaged_bags_give_one_line(target, tmp_path):
    """Seeded cuts and byte changes of a ROS 1 bag, a .db3 split, a zstd split and metadata.yaml:
    each read gives the log or one LogError line, never another exception."""
    import random

    sources = {"multiple_connections.bag": CONNECTIONS, "talker": TALKER, "wbag_zstd": ZSTD_FILES}
    top, _, inner = target.partition("/")
    rng = random.Random(target)
    outcomes = set()
    for case in range(25):
        log = tmp_path / f"case{case}" / top
        log.parent.mkdir()
        if inner:
            shutil.copytree(sources[top], log)
        else:
            shutil.copyfile(sources[top], log)
        victim = log / inner if inner else log
        victim.chmod(0o644)
        data = bytearray(victim.read_bytes())
        if case % 3 == 0:
            data = data[:rng.randrange(len(data))]
        else:
            for _ in range(rng.randrange(1, 12)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        victim.write_bytes(bytes(data))
        for read in (read_source, lambda p: inspect_log(p, salvage=True)):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", LogWarning)
                    read(log)
                outcomes.add("read")
            except LogError as exc:
                assert "\n" not in str(exc) and str(log) in str(exc), exc
                outcomes.add("refused")
    assert "refused" in outcomes  # the damage was seen at least once
