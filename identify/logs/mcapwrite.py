"""MCAP files written in bulk: every Message record laid out with numpy, the other records by ``mcap``.

A recorded run is hundreds of thousands of messages (six topics at 1 kHz for two minutes); the
``mcap`` writer costs some 50 Python calls per message (``Writer.add_message``) and ``mcap_ros2``'s
writer encodes each message on top, about 70 us a message in all. Here the caller gives the
messages as arrays (channel, log and publish time, sequence) and their payloads as one byte buffer,
and the Message records of a chunk and their MessageIndex records are built with numpy, one array
per chunk; header, schemas, channels, metadata, chunks, chunk and metadata indexes, statistics,
summary offsets and footer are ``mcap.records`` objects serialised by the ``mcap`` library itself.
The layout is the MCAP specification's (chunked, indexed, CRCs), as ``mcap.writer.Writer`` writes
it: the summary repeats schemas and channels, then statistics, chunk indexes, metadata indexes,
summary offsets.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

from servopneu.plant.files import atomic_write

#: a Message record's fixed part: opcode, record length, channel, sequence, log and publish time
MESSAGE_HEAD = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                         ("log_time", "<u8"), ("publish_time", "<u8")])
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
COMPRESSIONS = ("zstd", "lz4", "none")


@dataclass(frozen=True)
class Messages:
    """The messages of a file in file order: per message its channel id, log and publish time [ns since
    the Unix epoch], sequence, and its payload ``payload[offsets[i]:offsets[i + 1]]``."""

    channel: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    sequence: np.ndarray
    payload: np.ndarray   # uint8
    offsets: np.ndarray   # int64, one more than messages

    def __post_init__(self) -> None:
        n = self.channel.size
        if not (self.log_time.size == self.publish_time.size == self.sequence.size == n == self.offsets.size - 1):
            raise ValueError("Messages: expected one channel, log time, publish time and sequence per message "
                             "and one more payload offset")
        if n and (self.offsets[0] != 0 or self.offsets[-1] != self.payload.size or np.any(np.diff(self.offsets) < 0)):
            raise ValueError("Messages: payload offsets must run from 0 to the payload's size, non-decreasing")

    @classmethod
    def from_blocks(cls, channel_ids: Sequence[int], blocks: Sequence[np.ndarray], which: np.ndarray,
                    row: np.ndarray, log_time: np.ndarray, publish_time: np.ndarray | None = None,
                    sequence: np.ndarray | None = None) -> Messages:
        """Messages of fixed layout per channel: message i is row ``row[i]`` of ``blocks[which[i]]``
        (an (n, size) uint8 array of encoded messages) on channel ``channel_ids[which[i]]``; sequence
        defaults to the row, publish time to the log time."""
        which, row = np.asarray(which, dtype=np.int64), np.asarray(row, dtype=np.int64)
        sizes = np.array([b.shape[1] for b in blocks], dtype=np.int64)[which]
        offsets = np.zeros(which.size + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        payload = np.empty(int(offsets[-1]), dtype=np.uint8)
        for i, block in enumerate(blocks):
            mine = np.flatnonzero(which == i)
            payload[offsets[mine][:, None] + np.arange(block.shape[1])] = block[row[mine]]
        log_time = np.asarray(log_time, dtype=np.int64)
        return cls(np.asarray(channel_ids, dtype=np.uint16)[which], log_time,
                   log_time if publish_time is None else np.asarray(publish_time, dtype=np.int64),
                   row.astype(np.uint32) if sequence is None else np.asarray(sequence, dtype=np.uint32),
                   payload, offsets)

    @classmethod
    def from_payloads(cls, channel: np.ndarray, payloads: Sequence[bytes], log_time: np.ndarray,
                      sequence: np.ndarray) -> Messages:
        """Messages of any layout, one ``bytes`` payload each (publish time = log time)."""
        sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=len(payloads))
        offsets = np.zeros(sizes.size + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        log_time = np.asarray(log_time, dtype=np.int64)
        return cls(np.asarray(channel, dtype=np.uint16), log_time, log_time, np.asarray(sequence, dtype=np.uint32),
                   np.frombuffer(b"".join(payloads), dtype=np.uint8), offsets)


def _record(record: Any) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _message_records(m: Messages, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """The Message records of messages a..b-1 as one byte array, and each record's offset in it."""
    sizes = np.diff(m.offsets[a:b + 1])
    head = np.empty(b - a, MESSAGE_HEAD)
    head["opcode"] = int(Opcode.MESSAGE)
    head["length"] = MESSAGE_HEAD.itemsize - 9 + sizes
    head["channel"], head["sequence"] = m.channel[a:b], m.sequence[a:b]
    head["log_time"], head["publish_time"] = m.log_time[a:b], m.publish_time[a:b]
    starts = np.zeros(b - a, dtype=np.int64)
    np.cumsum(MESSAGE_HEAD.itemsize + sizes[:-1], out=starts[1:])
    out = np.empty(int(starts[-1] + MESSAGE_HEAD.itemsize + sizes[-1]), dtype=np.uint8)
    out[starts[:, None] + np.arange(MESSAGE_HEAD.itemsize)] = head.view(np.uint8).reshape(b - a, -1)
    # each payload byte to its record: its record's payload start plus its place in its payload
    first = m.offsets[a]
    body = np.repeat(starts + MESSAGE_HEAD.itemsize - (m.offsets[a:b] - first), sizes)
    out[body + np.arange(sizes.sum())] = m.payload[first:m.offsets[b]]
    return out, starts


def _chunk_ends(m: Messages, chunk_size: int) -> list[int]:
    """Message indices where chunks end: each chunk about ``chunk_size`` uncompressed bytes."""
    record_end = np.cumsum(MESSAGE_HEAD.itemsize + np.diff(m.offsets))
    ends, start_bytes, n = [], 0, m.channel.size
    while not ends or ends[-1] < n:
        k = int(np.searchsorted(record_end, start_bytes + chunk_size, side="left")) + 1
        k = min(max(k, (ends[-1] if ends else 0) + 1), n)
        ends.append(k)
        start_bytes = int(record_end[k - 1])
    return ends


def _compress(raw: bytes, compression: str) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.compress(raw)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress(raw)
    return raw


def _write_chunks(messages: Messages, channels: Sequence[Channel], compression: str, chunk_size: int,
                  put: Callable[[bytes], None], position: Callable[[], int]) -> Iterator[ChunkIndex]:
    """Write the messages as chunks, each followed by its message indexes; yields the chunk indexes."""
    a = 0
    for b in _chunk_ends(messages, chunk_size) if messages.channel.size else []:
        records, starts = _message_records(messages, a, b)
        raw = records.tobytes()
        data = _compress(raw, compression)
        times = messages.log_time[a:b]
        begin, end = int(times.min()), int(times.max())
        chunk = _record(Chunk(message_start_time=begin, message_end_time=end, uncompressed_size=len(raw),
                              uncompressed_crc=zlib.crc32(raw), compression="" if compression == "none"
                              else compression, data=data))
        start = position()
        put(chunk)
        index_start, offsets = position(), {}
        ids = messages.channel[a:b]
        for channel in channels:
            mine = np.flatnonzero(ids == channel.id)
            if mine.size:
                entries = np.empty(mine.size, _INDEX_ENTRY)
                entries["log_time"], entries["offset"] = times[mine], starts[mine]
                body = entries.tobytes()
                offsets[channel.id] = position()
                put(struct.pack("<BQHI", int(Opcode.MESSAGE_INDEX), 2 + 4 + len(body), channel.id, len(body)) + body)
        yield ChunkIndex(message_start_time=begin, message_end_time=end, chunk_start_offset=start,
                         chunk_length=len(chunk), message_index_offsets=offsets,
                         message_index_length=position() - index_start,
                         compression="" if compression == "none" else compression, compressed_size=len(data),
                         uncompressed_size=len(raw))
        a = b


def write_mcap(path: str | os.PathLike[str], messages: Messages | Iterable[Messages], *, schemas: Sequence[Schema],
               channels: Sequence[Channel], profile: str = "", library: str = "servopneu",
               metadata: Sequence[tuple[str, Mapping[str, str]]] = (), compression: str = "zstd",
               chunk_size: int = 1024 * 1024) -> Path:
    """Write ``messages`` (in the order given) on ``channels`` into an MCAP file, atomically.

    Parameters
    ----------
    path : str or PathLike
        The MCAP file.
    messages : Messages, or an iterable of them
        In file order; a chunk's time range and the message indexes are taken from it. An iterable
        (a generator) is written piece by piece, each piece in chunks of its own: memory holds one piece.
    schemas, channels : sequence of mcap.records.Schema, Channel
        Every channel a message names, and the schemas the channels name.
    profile, library : str
        The Header record's fields.
    metadata : sequence of (name, mapping str -> str)
        Metadata records, written after the messages (as ``mcap.writer.Writer.add_metadata`` after the
        last message), indexed in the summary.
    compression : {"zstd", "lz4", "none"}
        The chunks' compression.
    chunk_size : int
        Uncompressed bytes per chunk [B] (a chunk holds at least one message).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A message on a channel not given, a channel naming a schema not given, or an unknown
        compression (a bug of the caller: the writers build them).
    """
    if compression not in COMPRESSIONS:
        raise ValueError(f"write_mcap: compression: expected one of {COMPRESSIONS}, found {compression!r}")
    known = {c.id for c in channels}

    def check(piece: Messages) -> Messages:
        if not {int(c) for c in np.unique(piece.channel)} <= known:
            raise ValueError("write_mcap: every message's channel and every channel's schema must be given")
        return piece

    if not {c.schema_id for c in channels} <= ({s.id for s in schemas} | {0}):
        raise ValueError("write_mcap: every message's channel and every channel's schema must be given")
    pieces = [check(messages)] if isinstance(messages, Messages) else map(check, messages)

    def write(fh: IO[bytes]) -> None:
        position = 0

        def put(data: bytes) -> None:
            nonlocal position
            fh.write(data)
            position += len(data)

        put(MCAP0_MAGIC)
        put(_record(Header(profile=profile, library=library)))
        for record in (*schemas, *channels):
            put(_record(record))
        chunk_indexes, counts, n, first, last = [], dict.fromkeys(sorted(known), 0), 0, None, None
        for piece in pieces:
            if piece.channel.size:
                ids, k = np.unique(piece.channel, return_counts=True)
                for c, m in zip(ids.tolist(), k.tolist()):
                    counts[c] += m
                n += piece.channel.size
                lo, hi = int(piece.log_time.min()), int(piece.log_time.max())
                first, last = lo if first is None else min(first, lo), hi if last is None else max(last, hi)
                chunk_indexes += list(_write_chunks(piece, channels, compression, chunk_size, put, lambda: position))
        metadata_indexes = []
        for name, values in metadata:
            record = _record(Metadata(name=name, metadata=dict(values)))
            metadata_indexes.append(MetadataIndex(offset=position, length=len(record), name=name))
            put(record)
        put(_record(DataEnd(data_section_crc=0)))
        summary_start = position
        groups: list[tuple[Opcode, bytes]] = [
            (Opcode.SCHEMA, b"".join(_record(s) for s in schemas)),
            (Opcode.CHANNEL, b"".join(_record(c) for c in channels)),
            (Opcode.STATISTICS, _record(Statistics(
                message_count=n, schema_count=len(schemas), channel_count=len(channels), attachment_count=0,
                metadata_count=len(metadata_indexes), chunk_count=len(chunk_indexes),
                message_start_time=first if first is not None else 0,
                message_end_time=last if last is not None else 0,
                channel_message_counts={k: v for k, v in counts.items() if v}))),
            (Opcode.CHUNK_INDEX, b"".join(_record(c) for c in chunk_indexes)),
            (Opcode.METADATA_INDEX, b"".join(_record(m) for m in metadata_indexes))]
        summary, offsets_part = b"", b""
        for opcode, group in groups:
            if group:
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
