"""Chunk-by-chunk reading gives the whole-file reader's frame bit for bit, on multi-chunk logs of
every compression and several chunk and batch sizes; files it does not handle go the old way."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from log_fixtures import SIGNALS, frame_streams, json_rig_text, rig_toml, write_json_streams
from mcap.writer import CompressionType

from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.datasets.longlog import LONG_LOG_SIGNALS, write_long_ros2_log
from servopneu.identify import LogError, read_logs
from servopneu.identify.logs import chunked
from servopneu.identify.logs.chunked import open_indexed
from servopneu.identify.logs.reader import read_log


def assert_same_read(log, rig, **kwargs) -> pd.DataFrame:
    """The chunked and the whole-file reads of ``log``: equal values (exactly), dtypes, attrs, warnings."""
    with warnings.catch_warnings(record=True) as new_warnings:
        warnings.simplefilter("always")
        new = read_log(log, rig, **kwargs)
    with warnings.catch_warnings(record=True) as old_warnings:
        warnings.simplefilter("always")
        old = read_log(log, rig, chunked=False, **kwargs)
    pd.testing.assert_frame_equal(new, old, check_exact=True)
    assert list(new.dtypes) == [np.float64] * new.shape[1]
    assert new.attrs == old.attrs
    assert [str(w.message) for w in new_warnings] == [str(w.message) for w in old_warnings]
    return new


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
@pytest.mark.parametrize("chunk_size,batch_bytes", [(4 * 1024, 1), (64 * 1024, 200 * 1024), (1 << 20, 8 << 20)])
def test_ros2_log_same_as_whole_file(tmp_path, monkeypatch, compression, chunk_size, batch_bytes):
    """Six CDR topics (fast paths) over 2 s: from 1 chunk per batch to everything in one."""
    monkeypatch.setattr(chunked, "BATCH_BYTES", batch_bytes)
    log = write_long_ros2_log(tmp_path / "rig.mcap", 2.0, seed=3, piece_s=0.7, compression=compression,
                              chunk_size=chunk_size)
    rig = rig_toml(tmp_path, ros2_rig_toml(LONG_LOG_SIGNALS))
    layout = open_indexed(log)
    assert layout is not None and len(layout.chunks) >= (1 if chunk_size >= 1 << 20 else 10)
    assert layout.message_count == 6 * 2000
    frame = assert_same_read(log, rig)
    assert len(frame) > 1990 and frame.attrs["damage"] == []
    if compression == "zstd":  # header stamps as time base, and generic decoders only: the same too
        assert_same_read(log, rig_toml(tmp_path, ros2_rig_toml(LONG_LOG_SIGNALS, time="header.stamp"), "stamped.toml"))
        assert_same_read(log, rig, fast=False)


@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD])
def test_json_log_with_gaps_same_as_whole_file(tmp_path, monkeypatch, frame, compression):
    """JSON topics (bulk json.loads per batch), a 0.2 s hole in p2 and scale/offset in the rig file:
    same frame, same gap report, same warnings."""
    monkeypatch.setattr(chunked, "BATCH_BYTES", 16 * 1024)
    log = write_json_streams(tmp_path / "j.mcap", frame_streams(frame, drop={"p2": (1.0, 1.2)}),
                             compression=compression, chunk_size=8 * 1024)
    rig = rig_toml(tmp_path, json_rig_text(u="offset = -5.0\nscale = 2.0"))
    assert len(open_indexed(log).chunks) > 10
    out = assert_same_read(log, rig)
    assert any(g["signal"] == "p2" and g["kind"] == "gap" for g in out.attrs["gaps"])


def test_several_channels_on_one_topic(tmp_path, monkeypatch, frame):
    """u split over two channels of one topic (two schemas), alternating: one stream in time
    order, as before, also when the batches cut through."""
    import json

    from mcap.writer import Writer

    monkeypatch.setattr(chunked, "BATCH_BYTES", 16 * 1024)
    streams = frame_streams(frame)
    events = sorted((t, topic, i) for topic, (times, _) in streams.items() for i, t in enumerate(times))
    path = tmp_path / "two.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=8 * 1024)
        writer.start()
        ids = {}
        for topic in streams:
            ids[topic] = writer.register_channel(topic, "json", writer.register_schema(topic, "jsonschema", b"{}"))
        extra = writer.register_channel("/x/u", "json", writer.register_schema("other", "jsonschema", b"{}"))
        for t, topic, i in events:
            channel = extra if topic == "/x/u" and i % 2 else ids[topic]
            writer.add_message(channel, t, json.dumps(streams[topic][1][i]).encode(), t)
        writer.finish()
    layout = open_indexed(path)
    assert sorted(layout.count(c) for c, ch in layout.channels.items() if ch.topic == "/x/u") == [1500, 1500]
    out = assert_same_read(path, rig_toml(tmp_path, json_rig_text()))
    assert out.attrs["signals"]["u"]["messages"] == 3000


def test_workbench_log_same_as_whole_file(workbench_log):
    assert open_indexed(workbench_log) is not None
    assert_same_read(workbench_log, None)


def test_decode_error_says_what_the_whole_file_reader_says(tmp_path, frame):
    """A field missing from every message: the chunked pass falls back, the message names
    message 0 of the channel as ever."""
    log = write_json_streams(tmp_path / "j.mcap", frame_streams(frame), chunk_size=8 * 1024)
    rig = rig_toml(tmp_path, json_rig_text().replace('topic = "/x/y"\nfield = "v"', 'topic = "/x/y"\nfield = "w"'))
    messages = []
    for kwargs in ({}, {"chunked": False}):
        with pytest.raises(LogError) as info:
            read_log(log, rig, **kwargs)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    assert "'w'" in messages[0] and "message 0" in messages[0]


def test_files_it_does_not_handle_go_the_old_way(tmp_path, frame):
    """Unindexed, unchunked and truncated files: open_indexed declines; read_logs still reads
    (or salvages) them as before."""
    streams = frame_streams(frame)
    rig = rig_toml(tmp_path, json_rig_text())
    unindexed = write_json_streams(tmp_path / "u.mcap", streams, indexed=False, chunk_size=8 * 1024)
    unchunked = write_json_streams(tmp_path / "c.mcap", streams, chunked=False)
    for log in (unindexed, unchunked):
        assert open_indexed(log) is None
        assert len(read_logs(log, rig)) > 2900
    good = write_json_streams(tmp_path / "g.mcap", streams, chunk_size=8 * 1024)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    assert open_indexed(cut) is None
    with pytest.raises(LogError, match="truncated"):
        read_logs(cut, rig)
    with pytest.warns(UserWarning, match="salvaging"):
        assert 1000 < len(read_logs(cut, rig, salvage=True)) < 2000


def test_corrupt_chunk_found_while_reading_falls_back(tmp_path, frame):
    """Damage inside a chunk is only seen when it is decompressed: the chunked pass gives up and
    the whole-file reader reports the corrupt chunk, as before."""
    log = write_ros2_log(tmp_path / "r.mcap", frame, seed=0, chunk_size=32 * 1024)
    layout = open_indexed(log)
    assert layout is not None and len(layout.chunks) >= 3
    data = bytearray(log.read_bytes())
    ref = layout.chunks[1]
    middle = ref.offset + ref.length // 2
    data[middle:middle + 16] = bytes(b ^ 0x5A for b in data[middle:middle + 16])
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    rig = rig_toml(tmp_path, ros2_rig_toml(SIGNALS))
    with pytest.raises(LogError, match=rf"chunk at byte {ref.offset} .*is corrupt"):
        read_logs(bad, rig)
