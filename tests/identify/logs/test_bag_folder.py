"""ROS 2 bag folders: metadata.yaml + .mcap or .db3 splits (compressed or not) read as one log in
time order, named by the folder; ROS 1 bags; a folder without bag metadata is its logs, one by one.
The bags are written by rosbags' and mcap's own writers from one synthetic log, and must read as
that log does."""

from __future__ import annotations

import json
import struct

import numpy as np
import pandas as pd
import pytest
from log_fixtures import SIGNALS

from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify import cli
from servopneu.identify.logs import LogError, read_log_set, read_logs

METADATA = """rosbag2_bagfile_information:
  version: 8
  storage_identifier: {storage}
  duration:
    nanoseconds: 3000000000
  message_count: 0
  relative_file_paths:
{files}
"""


def write_bag(folder, frame, cuts, *, listed=True, storage="mcap"):
    """A bag of ``len(cuts) + 1`` splits of ``frame`` (no jitter: the same log times as one
    file), listed in metadata.yaml out of time order (the reader sorts by time)."""
    folder.mkdir()
    bounds = [0, *cuts, len(frame)]
    names = []
    for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
        name = f"{folder.name}_{k}.mcap"
        write_ros2_log(folder / name, frame.iloc[lo:hi].reset_index(drop=True), jitter_s=0.0, chunk_size=64 * 1024)
        names.append(name)
    if listed:
        files = "\n".join(f"    - {n}" for n in reversed(names))
        (folder / "metadata.yaml").write_text(METADATA.format(storage=storage, files=files))
    return folder


@pytest.fixture()
def rig(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(ros2_rig_toml(SIGNALS))
    return path


@pytest.mark.parametrize("listed", [True, False], ids=["splits-listed", "splits-found"])
def test_bag_folder_reads_as_the_one_file(tmp_path, frame, rig, listed, capsys):
    single = write_ros2_log(tmp_path / "single.mcap", frame, jitter_s=0.0, chunk_size=64 * 1024)
    bag = write_bag(tmp_path / "my_bag", frame, [1000, 2200], listed=listed)
    if not listed:  # a metadata.yaml without relative_file_paths: the folder's splits
        (bag / "metadata.yaml").write_text(METADATA.format(storage="mcap", files=""))
    one, joined = read_logs(single, rig), read_logs(bag, rig)
    assert joined.attrs["source"] == str(bag)
    pd.testing.assert_frame_equal(joined, one)
    assert joined.attrs["t0_ns"] == one.attrs["t0_ns"] and joined.attrs["gaps"] == one.attrs["gaps"]
    assert cli.main(["inspect", str(bag), "--rig", str(rig), "--json"]) == 0
    log = json.loads(capsys.readouterr().out)["logs"][0]
    assert cli.main(["inspect", str(single), "--rig", str(rig), "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)["logs"][0]
    assert log["path"] == str(bag) and log["topics"] == ref["topics"] and log["messages"] == ref["messages"]
    assert all(s["ok"] for s in log["signals"].values())


def write_db3_bag(folder, mcap_path, storage="sqlite3", compression=None):
    """The messages of an MCAP file (raw CDR, log times) as a ROS 2 bag written by rosbags (the
    SQLite3 storage older ROS 2 releases record, or MCAP), compressed ``"file"`` or
    ``"message"`` (zstd) if asked."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    writer = Writer(folder, version=8, storage_plugin=plugin)
    if compression:
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with open(mcap_path, "rb") as fh, writer:
        connections = {}
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if channel.topic not in connections:
                connections[channel.topic] = writer.add_connection(channel.topic, schema.name, typestore=typestore)
            writer.write(connections[channel.topic], message.log_time, message.data)
    return folder


@pytest.mark.parametrize(("storage", "compression"), [("sqlite3", "file"), ("sqlite3", "message"),
                                                      ("mcap", "file"), ("mcap", "message")])
def test_compressed_bags_read_as_the_mcap_file(tmp_path, frame, rig, storage, compression, capsys):
    """Bags that rosbags' writer compresses (zstd, each split or each message) read as the log
    they were made from; the size counts the files as they are on disk."""
    single = write_ros2_log(tmp_path / "single.mcap", frame.iloc[:600], seed=5)
    bag = write_db3_bag(tmp_path / "packed", single, storage, compression)
    if compression == "file":
        assert [p.name.endswith(".zstd") for p in bag.iterdir() if p.name != "metadata.yaml"] == [True]
    pd.testing.assert_frame_equal(read_logs(bag, rig), read_logs(single, rig))
    assert cli.main(["inspect", str(bag), "--rig", str(rig), "--json"]) == 0
    log = json.loads(capsys.readouterr().out)["logs"][0]
    assert log["size"] == sum(p.stat().st_size for p in bag.iterdir() if p.name != "metadata.yaml")
    assert log["messages"] == 6 * 600 and log["warnings"] == [] and all(s["ok"] for s in log["signals"].values())


def test_sqlite_bag_of_several_splits_reads_as_the_mcap_file(tmp_path, frame, rig):
    """Three .db3 splits (each written by rosbags, listed in one metadata.yaml, out of time order)."""
    single = write_ros2_log(tmp_path / "single.mcap", frame, jitter_s=0.0)
    bag = tmp_path / "split_bag"
    bag.mkdir()
    names = []
    for k, (lo, hi) in enumerate([(0, 900), (900, 2000), (2000, len(frame))]):
        part = write_ros2_log(tmp_path / f"part{k}.mcap", frame.iloc[lo:hi].reset_index(drop=True), jitter_s=0.0)
        db3 = next(write_db3_bag(tmp_path / f"part{k}", part).glob("*.db3"))
        names.append(db3.rename(bag / f"split_bag_{k}.db3").name)
    (bag / "metadata.yaml").write_text(METADATA.format(storage="sqlite3", files="\n".join(f"    - {n}" for n in names[::-1])))
    pd.testing.assert_frame_equal(read_logs(bag, rig), read_logs(single, rig))


def write_ros1_bag(path, mcap_path):
    """The messages of a ROS 2 MCAP file converted to ROS 1 (rosbags: cdr_to_ros1, a ROS 1
    Header with seq 0) in a ROS 1 bag, log times kept."""
    from mcap.reader import make_reader
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ros1, ros2 = get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)
    with open(mcap_path, "rb") as fh, Writer(path) as writer:
        connections = {}
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if channel.topic not in connections:
                connections[channel.topic] = writer.add_connection(channel.topic, schema.name, typestore=ros1)
            writer.write(connections[channel.topic], message.log_time, ros2.cdr_to_ros1(message.data, schema.name))
    return path


def test_ros1_bag_reads_as_the_mcap_file(tmp_path, frame, rig, capsys):
    """A ROS 1 bag of the same JointState, FluidPressure and Float64 messages, written by
    rosbags: the same frame, log times and header stamps alike."""
    single = write_ros2_log(tmp_path / "single.mcap", frame.iloc[:800], seed=6)
    bag = write_ros1_bag(tmp_path / "rig.bag", single)
    pd.testing.assert_frame_equal(read_logs(bag, rig), read_logs(single, rig))
    stamped = tmp_path / "stamped.toml"
    stamped.write_text(rig.read_text().replace('field = "position[0]"', 'field = "position[0]"\ntime = "header.stamp"'))
    pd.testing.assert_frame_equal(read_logs(bag, stamped), read_logs(single, stamped))
    assert cli.main(["inspect", str(bag), "--rig", str(stamped)]) == 0
    out = capsys.readouterr().out
    assert "ROS 1 bag" in out and "sensor_msgs/JointState (ros1msg)" in out and "time = header.stamp" in out


def test_folder_of_logs_without_metadata_lists_them(tmp_path, frame, rig, capsys):
    """Separate logs of one folder (two runs over the same time span) are separate logs, not one
    bag whose time stamps would go backwards: inspect and read_log_set list them one by one; a
    single read of the folder says why it is not one log."""
    folder = tmp_path / "runs"
    folder.mkdir()
    runs = [write_ros2_log(folder / f"run{k}.mcap", frame, seed=k) for k in (1, 2)]
    frames = read_log_set([folder], rig)
    assert [f.attrs["source"] for f in frames] == [str(r) for r in runs]
    for got, run in zip(frames, runs):
        pd.testing.assert_frame_equal(got, read_logs(run, rig))
    with pytest.raises(LogError, match=r"runs: a folder of 2 logs without metadata\.yaml, not a bag \(run1\.mcap, "
                                       r"run2\.mcap\): read them one by one") as info:
        read_logs(folder, rig)
    assert "\n" not in str(info.value)
    assert cli.main(["inspect", str(folder), "--rig", str(rig), "--json"]) == 0
    assert [log["path"] for log in json.loads(capsys.readouterr().out)["logs"]] == [str(r) for r in runs]
    assert cli.main(["inspect", str(folder), "--rig", str(rig)]) == 0
    out = capsys.readouterr().out
    assert out.count("18000 messages on 6 topics") == 2 and f"log {runs[1]}:" in out


def test_sqlite_bag_reads_as_the_mcap_file(tmp_path, frame, rig, capsys):
    single = write_ros2_log(tmp_path / "single.mcap", frame, seed=3)
    bag = write_db3_bag(tmp_path / "old_bag", single)
    assert sorted(p.suffix for p in bag.iterdir()) == [".db3", ".yaml"]
    pd.testing.assert_frame_equal(read_logs(bag, rig), read_logs(single, rig))
    assert cli.main(["inspect", str(bag), "--rig", str(rig), "--json"]) == 0
    log = json.loads(capsys.readouterr().out)["logs"][0]
    assert log["messages"] == 6 * len(frame) and all(s["ok"] for s in log["signals"].values())
    assert {t["schema"] for t in log["topics"]} >= {"sensor_msgs/msg/JointState", "std_msgs/msg/Float64"}


def test_sqlite_bag_without_rosbags_says_how_to_convert(tmp_path, frame, rig, monkeypatch):
    import sys

    bag = write_db3_bag(tmp_path / "old_bag", write_ros2_log(tmp_path / "single.mcap", frame.iloc[:50]))
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)  # as if rosbags were not installed
    with pytest.raises(LogError, match=r"SQLite3 storage \(\.db3\), which needs the rosbags package.*ros2 bag convert") as info:
        read_logs(bag, rig)
    assert "\n" not in str(info.value)
    db3 = next(bag.glob("*.db3"))  # the .db3 file itself: pass the folder, or convert
    with pytest.raises(LogError, match=rf"a split of a ROS 2 bag in the SQLite3 storage: pass its bag folder {bag}$"):
        read_logs(db3, rig)


def test_bag_folder_problems_are_one_line(tmp_path, frame, rig):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogError, match=r"log .*empty: is a directory without logs or metadata\.yaml"):
        read_logs(empty, rig)
    bag = write_bag(tmp_path / "bag", frame, [1500])
    (bag / "bag_1.mcap").unlink()
    with pytest.raises(LogError, match=r"metadata\.yaml lists the split bag_1\.mcap, which is not in the folder"):
        read_logs(bag, rig)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.raises(LogError, match=r"metadata\.yaml is not readable YAML"):
        read_logs(bag, rig)


def test_damaged_split_is_named(tmp_path, frame, rig):
    bag = write_bag(tmp_path / "cut", frame, [1500])
    split = bag / "cut_1.mcap"
    data = split.read_bytes()
    split.write_bytes(data[:len(data) * 6 // 10])  # into the data section: messages lost
    with pytest.raises(LogError, match=r"log .*cut: .*split cut_1\.mcap"):
        read_logs(bag, rig)
    with pytest.warns(UserWarning, match="split cut_1.mcap"):
        salvaged = read_logs(bag, rig, salvage=True)
    assert 1500 < len(salvaged) < len(frame)


def test_bag_folder_has_a_digest(tmp_path, frame):
    """Bundles record each log's SHA-256 (identify valve): a bag folder's covers its splits."""
    from servopneu.plant.files import sha256_file

    bag = write_bag(tmp_path / "d", frame, [1500])
    digest = sha256_file(bag)
    assert len(digest) == 64 and digest == sha256_file(bag)
    split = bag / "d_1.mcap"
    data = bytearray(split.read_bytes())
    data[-100] ^= 1
    split.write_bytes(bytes(data))
    assert sha256_file(bag) != digest


def write_pre_iron_bag(folder, messages, version, ros_distro=""):
    """A SQLite3 bag as ROS 2 releases before Iron record it (sqlite3 module, rosbag2's schema of
    then: no message definitions stored): messages is topic -> (type, [(log time, CDR bytes)])."""
    import sqlite3

    folder.mkdir()
    with sqlite3.connect(folder / f"{folder.name}_0.db3") as con:
        con.executescript("CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
                          "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
                          "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, "
                          "timestamp INTEGER NOT NULL, data BLOB NOT NULL);")
        for k, (topic, (msgtype, items)) in enumerate(messages.items(), start=1):
            con.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')", (k, topic, msgtype))
            con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                            [(k, t, data) for t, data in items])
    counts = "".join(f"    - topic_metadata: {{name: {topic}, type: {msgtype}, serialization_format: cdr}}\n"
                     f"      message_count: {len(items)}\n" for topic, (msgtype, items) in messages.items())
    distro = f"  ros_distro: {ros_distro}\n" if ros_distro else ""
    (folder / "metadata.yaml").write_text(f"rosbag2_bagfile_information:\n  version: {version}\n{distro}"
                                          f"  storage_identifier: sqlite3\n  relative_file_paths: [{folder.name}_0.db3]\n"
                                          f"  topics_with_message_count:\n{counts}")
    return folder


def range_messages(release, n, seed):
    """sensor_msgs/msg/Range as ``release`` serialises it (Iron added ``variance``), 100 Hz
    header stamps, seeded ranges [m]; returns (log time, CDR bytes) pairs and the ranges."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores[f"ROS2_{release.upper()}"])
    Range, Header, Time = (store.types[t] for t in ("sensor_msgs/msg/Range", "std_msgs/msg/Header",
                                                    "builtin_interfaces/msg/Time"))
    ranges = np.random.default_rng(seed).uniform(0.1, 0.9, n).astype(np.float32)
    extra = {"variance": np.float32(1e-4)} if "variance" in Range.__dataclass_fields__ else {}
    items = []
    for k, r in enumerate(ranges):
        t = 1_700_000_000_000_000_000 + k * 10_000_000
        header = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="rangefinder")
        msg = Range(header=header, radiation_type=1, field_of_view=np.float32(0.1), min_range=np.float32(0.05),
                    max_range=np.float32(1.0), range=r, **extra)
        items.append((t + 300_000, bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Range"))))
    return items, ranges


@pytest.mark.parametrize(("layout", "version", "distro", "chosen"), [
    ("iron", 5, "", "Iron"),            # messages newer than the metadata version: the first release that fits
    ("humble", 8, "jazzy", "Humble"),   # metadata names a release whose Range does not fit: the closest that does
    ("humble", 5, "", "Galactic"),      # fits its own release
])
def test_pre_iron_definitions_come_from_the_release_that_decodes(tmp_path, layout, version, distro, chosen):
    """sensor_msgs/msg/Range gained a field in Iron: a bag without definitions is decoded with the
    release whose layout fits its messages; the mapped ranges are those serialised."""
    from servopneu.identify.logs.sources import read_source

    items, ranges = range_messages(layout, 50, seed=version)
    # the command, a CDR std_msgs/Float64 of 0.5 V, received 0.6 ms before each range's stamp
    floats = [(t - 900_000, b"\x00\x01\x00\x00" + struct.pack("<d", 0.5)) for t, _ in items]
    bag = write_pre_iron_bag(tmp_path / "old", {"/range": ("sensor_msgs/msg/Range", items),
                                                "/u": ("std_msgs/msg/Float64", floats)}, version, distro)
    data = read_source(bag)
    assert data.undecodable == {} and data.warnings == []
    assert f"generated from rosbags' ROS 2 {chosen} types" in data.notes[0], data.notes
    field = {"y": ("/range", "range", 1.0, 0.0), "p1": ("/range", "range", 1e5, 2e5),
             "p2": ("/range", "max_range", 3e5, 0.0), "u": ("/u", "data", 1.0, 0.0)}
    rig = tmp_path / "range.toml"
    rig.write_text("".join(f'[signals.{n}]\ntopic = "{t}"\nfield = "{f}"\nscale = {s!r}\noffset = {o!r}\n'
                           f'time = "header.stamp"\n' if t == "/range" else
                           f'[signals.{n}]\ntopic = "{t}"\nfield = "{f}"\n' for n, (t, f, s, o) in field.items()))
    frame = read_logs(bag, rig)
    np.testing.assert_array_equal(frame["y"].to_numpy(), ranges.astype(np.float64))
