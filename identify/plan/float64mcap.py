"""Sampled commands as ROS 2 ``std_msgs/msg/Float64`` topics in one MCAP file, written in bulk.

A 15-minute plan is millions of messages (four topics at 1 kHz for every reference run); the
``mcap`` writer costs some 50 Python calls per message (``Writer.add_message``), and
``mcap_ros2``'s writer encodes each message on top. Every message here has the same layout (a
Float64 is the 4-byte CDR encapsulation header and one little-endian double), so a chunk's
Message records and their MessageIndex records are laid out with numpy, one array per chunk;
the other records (header, schema, channels, chunks, chunk indexes, statistics, summary offsets,
footer) are ``mcap.records`` objects serialised by the ``mcap`` library itself. The layout is the
MCAP specification's (chunked, indexed, zstd, CRCs), as ``mcap.writer.Writer`` writes it.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

from servopneu.identify.logs.layout import MSGDEFS
from servopneu.plant.files import atomic_write

#: the ros2msg definition of std_msgs/msg/Float64
FLOAT64_MSGDEF = MSGDEFS["std_msgs/msg/Float64"]
#: a Message record of one Float64: opcode, record length, channel, sequence, log and publish time,
#: then the CDR payload (encapsulation header 00 01 00 00: little-endian plain CDR; the double)
MESSAGE = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                    ("log_time", "<u8"), ("publish_time", "<u8"), ("cdr", "<u4"), ("data", "<f8")])
_CDR_LE = int.from_bytes(b"\x00\x01\x00\x00", "little")
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
#: samples per chunk: about 1 MiB of uncompressed records for four topics (the mcap writer's default size)
CHUNK_SAMPLES = 6000


def _record(record: Any) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _messages(times: np.ndarray, first: int, columns: Sequence[np.ndarray]) -> np.ndarray:
    """The Message records of samples ``first .. first + len(times)`` of every topic, sample-major."""
    n, m = times.size, len(columns)
    records = np.zeros((n, m), MESSAGE)
    records["opcode"] = int(Opcode.MESSAGE)
    records["length"] = MESSAGE.itemsize - 9
    records["channel"] = np.arange(1, m + 1, dtype=np.uint16)[None, :]
    records["sequence"] = np.arange(first, first + n, dtype=np.uint32)[:, None]
    records["log_time"] = times[:, None]
    records["publish_time"] = times[:, None]
    records["cdr"] = _CDR_LE
    records["data"] = np.stack([c[first:first + n] for c in columns], axis=1)
    return records.ravel()


def _message_index(channel: int, times: np.ndarray, offsets: np.ndarray) -> bytes:
    entries = np.empty(times.size, _INDEX_ENTRY)
    entries["log_time"], entries["offset"] = times, offsets
    body = entries.tobytes()
    return struct.pack("<BQHI", int(Opcode.MESSAGE_INDEX), 2 + 4 + len(body), channel, len(body)) + body


def write_float64_topics(path: str | os.PathLike[str], log_time_ns: np.ndarray, topics: Sequence[str],
                         columns: Sequence[np.ndarray], *, library: str = "servopneu plan") -> Path:
    """Write ``columns[i]`` as ``std_msgs/msg/Float64`` messages on ``topics[i]``, one message per
    topic at every ``log_time_ns[k]`` (log time = publish time, sequence k), atomically.

    Parameters
    ----------
    path : str or PathLike
        The MCAP file.
    log_time_ns : numpy.ndarray
        Non-decreasing integer times [ns since the Unix epoch].
    topics : sequence of str
        One topic per column, distinct.
    columns : sequence of numpy.ndarray
        Float values, each as long as ``log_time_ns``.
    library : str
        The MCAP header's library field.

    Returns
    -------
    Path
        ``path``; messages in time order, within a sample in the order of ``topics``.

    Raises
    ------
    ValueError
        Columns of another length than the times, times that decrease, or repeated topics (a bug
        of the caller: the plan builds them).
    """
    times = np.asarray(log_time_ns, dtype=np.int64)
    values = [np.asarray(c, dtype="<f8") for c in columns]
    if len(set(topics)) != len(topics) or len(topics) != len(values) or any(v.shape != times.shape for v in values):
        raise ValueError("write_float64_topics: expected one column per distinct topic, each as long as the times")
    if times.size and (times[0] < 0 or np.any(np.diff(times) < 0)):
        raise ValueError("write_float64_topics: expected non-negative, non-decreasing log times")
    schema = Schema(id=1, name="std_msgs/msg/Float64", encoding="ros2msg", data=FLOAT64_MSGDEF.encode())
    channels = [Channel(id=i + 1, topic=t, message_encoding="cdr", schema_id=1, metadata={})
                for i, t in enumerate(topics)]

    def write(fh: IO[bytes]) -> None:
        position = 0

        def put(data: bytes) -> None:
            nonlocal position
            fh.write(data)
            position += len(data)

        put(MCAP0_MAGIC)
        put(_record(Header(profile="ros2", library=library)))
        put(_record(schema))
        for channel in channels:
            put(_record(channel))
        chunk_indexes = []
        for first in range(0, times.size, CHUNK_SAMPLES):
            t = times[first:first + CHUNK_SAMPLES]
            raw = _messages(t, first, values).tobytes()
            data = zstandard.compress(raw)
            chunk = _record(Chunk(message_start_time=int(t[0]), message_end_time=int(t[-1]),
                                  uncompressed_size=len(raw), uncompressed_crc=zlib.crc32(raw), compression="zstd",
                                  data=data))
            start = position
            put(chunk)
            index_start, offsets = position, {}
            record_offsets = np.arange(t.size * len(values), dtype=np.uint64).reshape(t.size, len(values))
            record_offsets *= np.uint64(MESSAGE.itemsize)
            for i, channel in enumerate(channels):
                offsets[channel.id] = position
                put(_message_index(channel.id, t, record_offsets[:, i]))
            chunk_indexes.append(ChunkIndex(message_start_time=int(t[0]), message_end_time=int(t[-1]),
                                            chunk_start_offset=start, chunk_length=len(chunk),
                                            message_index_offsets=offsets, message_index_length=position - index_start,
                                            compression="zstd", compressed_size=len(data), uncompressed_size=len(raw)))
        put(_record(DataEnd(data_section_crc=0)))
        summary_start = position
        groups: list[tuple[Opcode, bytes]] = [
            (Opcode.SCHEMA, _record(schema)),
            (Opcode.CHANNEL, b"".join(_record(c) for c in channels)),
            (Opcode.STATISTICS, _record(Statistics(
                message_count=times.size * len(channels), schema_count=1, channel_count=len(channels),
                attachment_count=0, metadata_count=0, chunk_count=len(chunk_indexes),
                message_start_time=int(times[0]) if times.size else 0,
                message_end_time=int(times[-1]) if times.size else 0,
                channel_message_counts={c.id: int(times.size) for c in channels}))),
            (Opcode.CHUNK_INDEX, b"".join(_record(c) for c in chunk_indexes))]
        summary, offsets_part = b"", b""
        for opcode, group in groups:
            offsets_part += _record(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                                  group_length=len(group)))
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += offsets_part
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", int(Opcode.FOOTER), 8 + 8 + 4, summary_start, summary_offset_start), crc)
        put(summary)
        put(_record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)))
        put(MCAP0_MAGIC)

    return atomic_write(Path(path), write, binary=True)
