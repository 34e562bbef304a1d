"""Fuzzing the MCAP reader (issue 11 item 2): seeded truncations, bit flips and length fields
set to extremes, on small files of several writer variants. Each case must give the right
messages, or salvage (a damaged file read with salvage) only messages of the original file, or
fail with a one-line LogError: never another exception, a hang, or memory beyond a small
multiple of the file size."""

from __future__ import annotations

import io
import signal
import tracemalloc
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from fuzzing import RIG, TOPICS, mutations, small_log
from log_fixtures import rig_toml
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, IndexType, Writer

from servopneu.identify.logs import LogError, LogWarning, inspect_log, read_log
from servopneu.identify.logs.container import read_mcap

# (name, writer options, covered by CRCs: salvaged messages must be the original's)
VARIANTS = [
    ("zstd", dict(compression=CompressionType.ZSTD), True),
    ("lz4-unindexed", dict(compression=CompressionType.LZ4, index_types=IndexType.NONE), True),
    ("plain-nocrc", dict(compression=CompressionType.NONE, enable_crcs=False), False),
    ("unchunked", dict(use_chunking=False), False),
]
CASES_PER_VARIANT = 90
BUDGET_S = 5.0


def reference(data: bytes) -> list[tuple[int, int, int, bytes]] | None:
    """(channel id, log time, publish time, data) of every message per mcap's own reader;
    None if it raises."""
    try:
        return [(m.channel_id, m.log_time, m.publish_time, m.data)
                for _, _, m in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages(log_time_order=False)]
    except Exception:  # whatever mcap raises on damage: no reference then
        return None


def ours(path) -> tuple[list[tuple[int, int, int, bytes]], bool]:
    data = read_mcap(path)
    out = []
    for cid, m in data.messages.items():
        pub = data.publish_time(cid)
        out += [(cid, int(m.log_time[k]), int(pub[k]), data.payload(cid, k)) for k in range(len(m))]
    return out, bool(data.damage)


class _Hang(Exception):
    pass


@contextmanager
def guard(limit_bytes: int | None = None) -> Iterator[None]:
    """Fail a case that runs longer than BUDGET_S or (if ``limit_bytes``) allocates more than
    that (tracemalloc sees numpy's and the decompressors' Python-side buffers; it slows the
    code, so only the container read, where the claimed sizes are, is traced)."""
    def alarm(*_):
        raise _Hang(f"over {BUDGET_S} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, BUDGET_S)
    if limit_bytes is not None:
        tracemalloc.start()
    try:
        yield
        if limit_bytes is not None:
            peak = tracemalloc.get_traced_memory()[1]
            assert peak <= limit_bytes, f"peak memory {peak} bytes > {limit_bytes}"
    finally:
        if limit_bytes is not None:
            tracemalloc.stop()
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def one_line(exc: BaseException) -> None:
    text = str(exc)
    assert "\n" not in text and text.startswith("log "), text


@pytest.mark.parametrize("name,options,crc", VARIANTS, ids=[v[0] for v in VARIANTS])
def test_fuzzed_files_never_crash(tmp_path, name, options, crc):
    original = small_log(**options)
    expected = reference(original)
    assert expected is not None and len(expected) == 100
    assert sorted(ours_bytes(tmp_path, original)[0]) == sorted(expected)
    rig = rig_toml(tmp_path, RIG)
    known = set(expected)
    outcomes = {"exact": 0, "salvaged": 0, "error": 0}
    for k, (what, data) in enumerate(mutations(original, seed=len(name), count=CASES_PER_VARIANT)):
        path = tmp_path / f"case{k}.mcap"
        path.write_bytes(data)
        where = f"{name} case {k} ({what})"
        with guard(64 * len(original) + (8 << 20)):
            try:
                got, damaged = ours(path)
            except LogError as exc:
                one_line(exc)
                outcomes["error"] += 1
                got = None
        with guard():
            if got is not None:
                if damaged:
                    outcomes["salvaged"] += 1
                    if crc or not what.startswith("bits"):
                        assert set(got) <= known, where
                else:
                    ref = reference(data)
                    if ref is not None:
                        assert sorted(got) == sorted(ref), where
                    elif crc:
                        assert set(got) <= known, where
                    outcomes["exact"] += 1
            for salvage in (False, True):  # the command's paths: inspect and the full read
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", LogWarning)
                    for call in (lambda: inspect_log(path, rig, salvage=salvage),
                                 lambda: read_log(path, rig, salvage=salvage)):
                        try:
                            call()
                        except LogError as exc:
                            one_line(exc)
                            outcomes["error"] += 1
    # the mutations reach every outcome, so the test exercises salvage and errors alike
    assert outcomes["error"] and outcomes["salvaged"], outcomes


def ours_bytes(tmp_path, data: bytes):
    path = tmp_path / "original.mcap"
    path.write_bytes(data)
    return ours(path)


def test_fuzzed_ros2_cdr_never_crashes(tmp_path, monkeypatch):
    """ROS 2 CDR payloads without CRCs or compression, so flips reach the decoders: the fast
    paths and the generic decoder either both fail with one line or give the same frame."""
    import mcap_ros2.writer
    import pandas as pd

    from servopneu.datasets.logformat import example_frame, ros2_rig_toml, write_ros2_log

    class Plain(mcap_ros2.writer.Writer):
        def __init__(self, output, chunk_size=1 << 20, **_):
            super().__init__(output, chunk_size=800, compression=CompressionType.NONE, enable_crcs=False)

    monkeypatch.setattr(mcap_ros2.writer, "Writer", Plain)
    original = write_ros2_log(tmp_path / "cdr.mcap", example_frame(0.2, 100.0, seed=1), seed=1).read_bytes()
    rig = rig_toml(tmp_path, ros2_rig_toml(("y", "p1", "p2", "u", "ps", "y_ref")))
    both = 0
    for k, (what, data) in enumerate(mutations(original, seed=7, count=50)):
        path = tmp_path / f"cdr{k}.mcap"
        path.write_bytes(data)
        frames = []
        with guard(), warnings.catch_warnings():
            warnings.simplefilter("ignore", LogWarning)
            for fast in (True, False):
                try:
                    frames.append(read_log(path, rig, salvage=True, fast=fast))
                except LogError as exc:
                    one_line(exc)
                    frames.append(None)
            try:
                inspect_log(path, rig, salvage=True)
            except LogError as exc:
                one_line(exc)
        if frames[0] is not None and frames[1] is not None:
            pd.testing.assert_frame_equal(frames[0], frames[1], obj=f"case {k} ({what})")
            both += 1
        else:
            assert frames[0] is None and frames[1] is None, f"case {k} ({what}): fast and generic disagree"
    assert both > 10


def _plain_log(encoding: str, garbage: int | None = None) -> bytes:
    """The four rig signals as ROS 1 or protobuf messages (field ``v``), without CRCs or
    compression, so mutations reach the decoder factories; ``garbage``: a seed to replace one
    message in ten by 1-12 random bytes."""
    rng = np.random.default_rng(garbage)
    fh = io.BytesIO()
    writer = Writer(fh, chunk_size=700, compression=CompressionType.NONE, enable_crcs=False)
    writer.start()
    if encoding == "ros1":
        from mcap_ros1._vendor.genpy import dynamic

        Sample = dynamic.generate_dynamic("servopneu_test/Sample", "float64 v\n")["servopneu_test/Sample"]
        sid = writer.register_schema("servopneu_test/Sample", "ros1msg", b"float64 v\n")

        def encode(v: float) -> bytes:
            buf = io.BytesIO()
            Sample(v=v).serialize(buf)
            return buf.getvalue()
    else:
        from mcap_protobuf.schema import build_file_descriptor_set
        from test_encodings import proto_classes

        Sample, _ = proto_classes()
        sid = writer.register_schema("servopneu_test.Sample", "protobuf",
                                     build_file_descriptor_set(Sample).SerializeToString())

        def encode(v: float) -> bytes:
            return Sample(v=v).SerializeToString()
    ids = {topic: writer.register_channel(topic, encoding, sid) for topic in TOPICS}
    for k in range(25):
        for topic, value in TOPICS.items():
            t = 1_000_000_000 + k * 10_000_000
            data = encode(value * (1 + 0.01 * k))
            if garbage is not None and rng.random() < 0.1:
                data = rng.integers(0, 256, size=int(rng.integers(1, 13)), dtype=np.uint8).tobytes()
            writer.add_message(ids[topic], t, data, t, sequence=k)
    writer.finish()
    return fh.getvalue()


@pytest.mark.parametrize("encoding", ["ros1", "protobuf"])
def test_fuzzed_factory_encodings_never_crash(tmp_path, encoding):
    """Damaged ROS 1 and protobuf payloads: one line (their libraries' own error types are
    turned into the decoder errors), never a traceback."""
    original = _plain_log(encoding)
    path = tmp_path / "original.mcap"
    path.write_bytes(original)
    rig = rig_toml(tmp_path, RIG)
    assert len(read_log(path, rig)) == 25
    read = 0
    for k, (what, data) in enumerate(mutations(original, seed=11, count=40)):
        path.write_bytes(data)
        with guard(), warnings.catch_warnings():
            warnings.simplefilter("ignore", LogWarning)
            for call in (lambda: inspect_log(path, rig, salvage=True), lambda: read_log(path, rig, salvage=True)):
                try:
                    call()
                    read += 1
                except LogError as exc:
                    one_line(exc)
    assert read > 20
    undecodable = 0
    for seed in range(12):  # random payloads: the libraries' own errors become one line
        path.write_bytes(_plain_log(encoding, garbage=seed))
        with guard():
            try:
                read_log(path, rig)
            except LogError as exc:
                one_line(exc)
                undecodable += "cannot be decoded" in str(exc)
    assert undecodable >= 6
