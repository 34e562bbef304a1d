"""What is in an MCAP file, from its summary section and message indexes (no chunk is
decompressed): channels, schemas, per-topic message counts, time spans and rates, metadata.

Files without a usable summary (unindexed, truncated, damaged index) are scanned in full
with :func:`~.mcap_fast.read_mcap` instead, which also reports the damage.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .mcap_fast import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    Channel,
    Damage,
    McapData,
    Schema,
    _string,
    decompress,
    parse_channel,
    parse_chunk_header,
    parse_metadata,
    parse_schema,
    read_mcap,
)

_FOOTER_SIZE = 1 + 8 + 20
_Q, _I, _H = struct.Struct("<Q"), struct.Struct("<I"), struct.Struct("<H")


@dataclass
class TopicSummary:
    """One channel: message count, first/last log time [ns], median interval [ns], mean
    rate [Hz]."""

    channel: Channel
    schema: Schema | None
    count: int
    first_ns: int | None = None
    last_ns: int | None = None
    period_ns: float | None = None
    rate_hz: float | None = None


@dataclass
class Overview:
    """A file's contents at a glance; ``source`` is "summary" or "scan" (then ``data`` holds
    the full read and ``damage`` what is wrong with the file)."""

    path: Path
    file_size: int
    profile: str
    library: str
    channels: dict[int, Channel]
    schemas: dict[int, Schema]
    metadata: dict[str, dict[str, str]]
    topics: list[TopicSummary]
    source: str
    damage: list[Damage] = field(default_factory=list)
    data: McapData | None = None
    chunks: list[tuple[int, int, dict[int, int], int]] = field(default_factory=list)  # offset, length, index offsets, index length

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    def start_ns(self) -> int | None:
        firsts = [t.first_ns for t in self.topics if t.first_ns is not None]
        return min(firsts) if firsts else None

    def end_ns(self) -> int | None:
        lasts = [t.last_ns for t in self.topics if t.last_ns is not None]
        return max(lasts) if lasts else None


class _NoSummary(Exception):
    """Internal: the summary cannot be used; scan the file."""


def read_overview(path: str | os.PathLike[str]) -> Overview:
    """Overview from the summary if the file has a sound one, else from a full scan."""
    path = Path(path)
    try:
        return _from_summary(path)
    except (_NoSummary, struct.error, UnicodeDecodeError, OSError, ValueError, IndexError, OverflowError, MemoryError):
        return overview_of(read_mcap(path))


def overview_of(data: McapData) -> Overview:
    """Overview of an already scanned file."""
    topics = []
    for cid, channel in sorted(data.channels.items()):
        m = data.messages.get(cid)
        summary = TopicSummary(channel, data.schema_of(cid), len(m) if m is not None else 0)
        if m is not None and len(m):
            _fill_times(summary, np.sort(m.log_time))
        topics.append(summary)
    return Overview(data.path, data.file_size, data.profile, data.library, dict(data.channels), dict(data.schemas),
                    dict(data.metadata), topics, "scan", list(data.damage), data)


def _fill_times(summary: TopicSummary, times: np.ndarray) -> None:
    summary.first_ns, summary.last_ns = int(times[0]), int(times[-1])
    summary.period_ns = float(np.median(np.diff(times))) if len(times) > 1 else None
    if len(times) > 1 and times[-1] > times[0]:
        summary.rate_hz = (len(times) - 1) / ((times[-1] - times[0]) / 1e9)


def _records(blob: bytes, base: int = 0):
    """(opcode, body, file offset) of consecutive records; raises on a cut record."""
    pos = 0
    while pos < len(blob):
        op = blob[pos]
        length = _Q.unpack_from(blob, pos + 1)[0]
        end = pos + 9 + length
        if end > len(blob):
            raise _NoSummary(f"record at byte {base + pos} runs past its section")
        yield op, memoryview(blob)[pos + 9:end], base + pos
        pos = end


def _from_summary(path: Path) -> Overview:
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < 8 + 9 + _FOOTER_SIZE + 8 or fh.read(8) != MAGIC:
            raise _NoSummary("too small or not MCAP")
        head = fh.read(9)
        if head[0] != OP_HEADER:
            raise _NoSummary("no header record")
        header = fh.read(_Q.unpack_from(head, 1)[0])
        profile, o = _string(header, 0)
        library, _ = _string(header, o)
        fh.seek(size - 8 - _FOOTER_SIZE)
        tail = fh.read(_FOOTER_SIZE + 8)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER or _Q.unpack_from(tail, 1)[0] != 20:
            raise _NoSummary("no footer")
        summary_start, _, summary_crc = struct.unpack_from("<QQI", tail, 9)
        if summary_start == 0 or summary_start > size - 8 - _FOOTER_SIZE:
            raise _NoSummary("no summary section")
        fh.seek(summary_start)
        blob = fh.read(size - 8 - _FOOTER_SIZE - summary_start)
        if summary_crc and zlib.crc32(tail[:1 + 8 + 16], zlib.crc32(blob)) != summary_crc:
            raise _NoSummary("summary CRC mismatch")

        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] | None = None
        chunks: list[tuple[int, int, dict[int, int], int]] = []
        meta_index: list[tuple[int, int]] = []
        for op, body, _ in _records(blob, summary_start):
            if op == OP_SCHEMA:
                rec = parse_schema(body)
                schemas[rec.id] = rec
            elif op == OP_CHANNEL:
                rec = parse_channel(body)
                channels[rec.id] = rec
            elif op == OP_STATISTICS:
                n = _I.unpack_from(body, 42)[0]  # after the counts and the time span
                counts = {_H.unpack_from(body, 46 + k)[0]: _Q.unpack_from(body, 48 + k)[0] for k in range(0, n, 10)}
            elif op == OP_CHUNK_INDEX:
                start, length = _Q.unpack_from(body, 16)[0], _Q.unpack_from(body, 24)[0]
                n = _I.unpack_from(body, 32)[0]
                offsets = {_H.unpack_from(body, 36 + k)[0]: _Q.unpack_from(body, 38 + k)[0] for k in range(0, n, 10)}
                chunks.append((start, length, offsets, _Q.unpack_from(body, 36 + n)[0]))
            elif op == OP_METADATA_INDEX:
                meta_index.append((_Q.unpack_from(body, 0)[0], _Q.unpack_from(body, 8)[0]))
        if not channels:
            raise _NoSummary("the summary repeats no channels")

        times: dict[int, list[np.ndarray]] = {cid: [] for cid in channels}
        indexed = bool(chunks) and all(c[2] for c in chunks)
        for start, length, _, index_length in chunks if indexed else ():
            fh.seek(start + length)
            for op, body, _ in _records(fh.read(index_length), start + length):
                if op == OP_MESSAGE_INDEX:
                    cid, n = _H.unpack_from(body, 0)[0], _I.unpack_from(body, 2)[0]
                    if cid in times:
                        times[cid].append(np.frombuffer(body, "<i8", n // 16 * 2, 6)[0::2])
        metadata = {}
        for offset, length in meta_index:
            fh.seek(offset)
            rec = fh.read(length)
            if rec[0] != OP_METADATA:
                raise _NoSummary("metadata index points elsewhere")
            name, values = parse_metadata(memoryview(rec)[9:])
            metadata[name] = values

    topics = []
    for cid, channel in sorted(channels.items()):
        stamps = np.sort(np.concatenate(times[cid])) if times[cid] else np.zeros(0, np.int64)
        count = counts.get(cid, 0) if counts is not None else len(stamps)
        summary = TopicSummary(channel, schemas.get(channel.schema_id), count)
        if len(stamps):
            _fill_times(summary, stamps)
        topics.append(summary)
    return Overview(path, size, profile, library, channels, schemas, metadata, topics, "summary", chunks=chunks)


def first_payload(overview: Overview, channel_id: int) -> bytes | None:
    """The data of a channel's first message (decompressing one chunk), or None."""
    if overview.data is not None:
        m = overview.data.messages.get(channel_id)
        return overview.data.payload(channel_id, int(np.argmin(m.log_time))) if m is not None and len(m) else None
    with open(overview.path, "rb") as fh:
        for start, length, offsets, index_length in overview.chunks:
            if channel_id not in offsets:
                continue
            fh.seek(offsets[channel_id])
            head = fh.read(15)
            rec_length = _Q.unpack_from(head, 1)[0]
            body = head[9:] + fh.read(rec_length - 6)
            n = _I.unpack_from(body, 2)[0]
            if n < 16:
                continue
            entries = np.frombuffer(body, "<i8", n // 8, 6).reshape(-1, 2)
            offset = int(entries[np.argmin(entries[:, 0]), 1])
            fh.seek(start + 9)
            chunk = memoryview(fh.read(length - 9))
            info = parse_chunk_header(chunk)
            raw = decompress(info.compression, chunk[info.data_offset:info.data_offset + info.data_size], info.uncompressed_size)
            record_length = _Q.unpack_from(raw, offset + 1)[0]
            return bytes(raw[offset + 31:offset + 9 + record_length])
    return None
