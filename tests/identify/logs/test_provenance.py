"""The pipelines' one loader (identify.logs.provenance.load_logs): paths, bag folders and frames read
with the rig, each with its provenance record {path, sha256}. The digests are checked against hashlib
directly: a file's over its bytes, a ROS 2 bag folder's over (name, digest) of its files in name order."""

from __future__ import annotations

import hashlib

import pandas as pd
import pytest
from log_fixtures import SIGNALS

from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify.logs import read_log
from servopneu.identify.logs.provenance import load_logs, log_record
from servopneu.identify.logs.rigfile import load_rig_file
from servopneu.plant.errors import InputError

METADATA = """rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 3000000000
  message_count: 0
  relative_file_paths:
{files}
"""


def _bag(folder, frame, cut):
    folder.mkdir()
    names = []
    for k, part in enumerate((frame.iloc[:cut], frame.iloc[cut:])):
        name = f"{folder.name}_{k}.mcap"
        write_ros2_log(folder / name, part.reset_index(drop=True), jitter_s=0.0, chunk_size=64 * 1024)
        names.append(name)
    (folder / "metadata.yaml").write_text(METADATA.format(files="\n".join(f"    - {n}" for n in names)))
    return folder


def _folder_digest(folder) -> str:
    digest = hashlib.sha256()
    for child in sorted(folder.iterdir(), key=lambda p: p.name):
        digest.update(child.name.encode() + b"\0" + hashlib.sha256(child.read_bytes()).digest())
    return digest.hexdigest()


@pytest.fixture()
def rig_file(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(ros2_rig_toml(SIGNALS))
    return load_rig_file(path)


def test_files_folders_and_frames_carry_their_provenance(tmp_path, frame, rig_file):
    single = write_ros2_log(tmp_path / "single.mcap", frame, jitter_s=0.0, chunk_size=64 * 1024)
    bag = _bag(tmp_path / "my_bag", frame, 1300)
    given = frame.copy()
    given.attrs["source"] = "bench run 4"
    loaded = load_logs([single, bag, given, frame.copy()], rig_file)
    assert [e.name for e in loaded] == [str(single), str(bag), "bench run 4", "frame 3"]
    assert loaded[0].record == {"path": str(single), "sha256": hashlib.sha256(single.read_bytes()).hexdigest()}
    assert loaded[1].record == {"path": str(bag), "sha256": _folder_digest(bag)}
    assert [e.record["sha256"] for e in loaded[2:]] == [None, None]
    pd.testing.assert_frame_equal(loaded[1].frame, read_log(bag, rig_file))
    assert loaded[2].frame is given


def test_a_bag_folder_digest_follows_its_splits_bytes(tmp_path, frame):
    bag = _bag(tmp_path / "bag", frame, 1000)
    before = log_record(bag)["sha256"]
    split = bag / "bag_1.mcap"
    split.write_bytes(split.read_bytes() + b"\0")
    assert log_record(bag)["sha256"] == _folder_digest(bag) != before


def test_one_path_is_one_log_and_bad_input_is_named(tmp_path, workbench_log):
    assert [e.name for e in load_logs(workbench_log)] == [str(workbench_log)]
    with pytest.raises(InputError, match="logs: expected one or more motion logs, found none"):
        load_logs([], what="motion logs")
    with pytest.raises(InputError, match=r"logs\[1\]: expected a log path or a DataFrame, found int"):
        load_logs([workbench_log, 3])
