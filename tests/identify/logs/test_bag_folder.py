"""ROS 2 bag folders (issue 11 item 5): metadata.yaml + .mcap splits read as one log in time
order, named by the folder; SQLite3 bags refused with the command that converts them."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from log_fixtures import SIGNALS

from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify import cli
from servopneu.identify.logs import LogError, read_logs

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


@pytest.mark.parametrize("listed", [True, False], ids=["metadata", "no-metadata"])
def test_bag_folder_reads_as_the_one_file(tmp_path, frame, rig, listed, capsys):
    single = write_ros2_log(tmp_path / "single.mcap", frame, jitter_s=0.0, chunk_size=64 * 1024)
    bag = write_bag(tmp_path / "my_bag", frame, [1000, 2200], listed=listed)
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


def write_db3_bag(folder, mcap_path):
    """The messages of an MCAP file (raw CDR, log times) as a ROS 2 SQLite3 bag, written by
    rosbags (the storage older ROS 2 releases record)."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with open(mcap_path, "rb") as fh, Writer(folder, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connections = {}
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if channel.topic not in connections:
                connections[channel.topic] = writer.add_connection(channel.topic, schema.name, typestore=typestore)
            writer.write(connections[channel.topic], message.log_time, message.data)
    return folder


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
    with pytest.raises(LogError, match=r"SQLite3 storage \(\.db3\): pass its bag folder .*ros2 bag convert"):
        read_logs(db3, rig)


def test_bag_folder_problems_are_one_line(tmp_path, frame, rig):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogError, match=r"log .*empty: is a directory without \.mcap files"):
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
