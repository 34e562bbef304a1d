"""What is in an MCAP file, from its summary section and message indexes (no chunk is
decompressed): channels, schemas, per-topic message counts, time spans and rates, metadata.

Also the one parser of the summary's own records (footer, summary section and its CRC,
Statistics, ChunkIndex, MetadataIndex), used here and by :mod:`.summary_check`.

Files without a usable summary (unindexed, truncated, damaged index) are scanned in full
with :func:`~.sources.read_source` instead, which also reports the damage.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from .compression import DecompressError, decompress, unsupported_compression
from .container import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    U16,
    U32,
    U64,
    Channel,
    Damage,
    McapData,
    Schema,
    parse_channel,
    parse_chunk_header,
    parse_metadata,
    parse_schema,
    read_string,
)
from .errors import LogError
from .sources import read_source

#: a Footer record: opcode, length, summary_start u64, summary_offset_start u64, summary_crc u32
FOOTER_SIZE = 1 + 8 + 20


class SummaryDamage(ValueError):
    """A summary section whose records cannot be parsed (damaged data, not a bug)."""


class ChunkDamage(LogError):
    """A chunk (or its message index) found damaged while reading one message from the
    summary's pointers: the file is damaged, not the signal (``identify inspect`` then scans
    the whole file, which says what is readable)."""


@dataclass(frozen=True)
class SummarySection:
    """The summary section of a file: where it ``start`` s [byte], its bytes (``blob``), the
    footer's ``crc`` (0: none) and whether it matches (``crc_ok``)."""

    start: int
    blob: bytes
    crc: int
    crc_ok: bool


@dataclass(frozen=True)
class Statistics:
    """A Statistics record: message and chunk counts, log time span [ns], messages per channel."""

    message_count: int
    chunk_count: int
    start_ns: int
    end_ns: int
    channel_counts: dict[int, int]


@dataclass(frozen=True)
class ChunkIndex:
    """A ChunkIndex record: the chunk's log time span [ns], its ``offset`` and ``length``
    [byte], where each channel's MessageIndex record is, and the length of those records."""

    start_ns: int
    end_ns: int
    offset: int
    length: int
    message_index_offsets: dict[int, int]
    message_index_length: int


def read_summary_section(fh: BinaryIO, size: int) -> SummarySection | None:
    """The summary section of an open MCAP file, found through its footer.

    Parameters
    ----------
    fh : the file, opened in binary mode (its position is moved).
    size : the file's size [byte].

    Returns
    -------
    SummarySection or None
        None if the file has no footer (truncated, unfinished) or no summary section.
    """
    if size < 8 + FOOTER_SIZE + 8:
        return None
    fh.seek(size - 8 - FOOTER_SIZE)
    tail = fh.read(FOOTER_SIZE + 8)
    if tail[-8:] != MAGIC or tail[0] != OP_FOOTER or U64.unpack_from(tail, 1)[0] != 20:
        return None
    summary_start, _, crc = struct.unpack_from("<QQI", tail, 9)
    if summary_start < 8 or summary_start > size - 8 - FOOTER_SIZE:
        return None
    fh.seek(summary_start)
    blob = fh.read(size - 8 - FOOTER_SIZE - summary_start)
    # the CRC covers the summary section and the footer up to the CRC field (MCAP spec)
    crc_ok = not crc or zlib.crc32(tail[:1 + 8 + 16], zlib.crc32(blob)) == crc
    return SummarySection(summary_start, blob, crc, crc_ok)


def summary_records(blob: bytes, base: int = 0) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, file offset [byte]) of the consecutive records of ``blob``, which starts
    at file offset ``base``.

    Raises
    ------
    SummaryDamage
        A record runs past the end of ``blob``.
    """
    pos = 0
    while pos < len(blob):
        if pos + 9 > len(blob):
            raise SummaryDamage(f"a summary record at byte {base + pos} runs past the summary")
        op = blob[pos]
        end = pos + 9 + U64.unpack_from(blob, pos + 1)[0]
        if end > len(blob):
            raise SummaryDamage(f"a summary record at byte {base + pos} runs past the summary")
        yield op, memoryview(blob)[pos + 9:end], base + pos
        pos = end


def _u16_u64_map(body: memoryview, o: int) -> dict[int, int]:
    n = U32.unpack_from(body, o)[0]
    if n % 10 or o + 4 + n > len(body):
        raise SummaryDamage(f"a map of {n} bytes does not fit its {len(body)}-byte record")
    return {U16.unpack_from(body, o + 4 + k)[0]: U64.unpack_from(body, o + 6 + k)[0] for k in range(0, n, 10)}


def parse_statistics(body: memoryview) -> Statistics:
    """A Statistics record body (raises struct.error or :class:`SummaryDamage` if cut)."""
    count, chunk_count = U64.unpack_from(body, 0)[0], U32.unpack_from(body, 22)[0]
    start, end = struct.unpack_from("<QQ", body, 26)
    return Statistics(count, chunk_count, start, end, _u16_u64_map(body, 42))


def parse_chunk_index(body: memoryview) -> ChunkIndex:
    """A ChunkIndex record body (raises struct.error or :class:`SummaryDamage` if cut)."""
    start, end, offset, length = struct.unpack_from("<QQQQ", body, 0)
    offsets = _u16_u64_map(body, 32)
    index_length = U64.unpack_from(body, 36 + U32.unpack_from(body, 32)[0])[0]
    return ChunkIndex(start, end, offset, length, offsets, index_length)


def parse_metadata_index(body: memoryview) -> tuple[int, int]:
    """A MetadataIndex record body: the Metadata record's (offset, length) [byte]."""
    offset, length = struct.unpack_from("<QQ", body, 0)
    return offset, length


@dataclass
class TopicSummary:
    """One topic: message count, first/last log time [ns], median interval [ns], mean rate
    [Hz] over all its channels (``channel_ids``; a ROS 1 bag records a topic on one channel
    per publisher). ``channel`` is the one with the earliest message (its schema and
    encoding stand for the topic's); ``undecodable`` says why its messages cannot be
    decoded, where the reader knows (a bag type without a definition)."""

    channel: Channel
    schema: Schema | None
    count: int
    first_ns: int | None = None
    last_ns: int | None = None
    period_ns: float | None = None
    rate_hz: float | None = None
    channel_ids: tuple[int, ...] = ()
    undecodable: str | None = None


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
    chunks: list[ChunkIndex] = field(default_factory=list)
    kind: str = "MCAP file"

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
    """What is in a file: from its summary if it has a sound one, else from a full scan.

    Parameters
    ----------
    path : the MCAP file, or a bag (a ROS 2 bag folder or a ROS 1 bag: always read in full).

    Returns
    -------
    Overview
        ``source`` says which ("summary" or "scan").

    Raises
    ------
    LogError
        The file is not a readable log (from the full read, :func:`~.sources.read_source`).
    """
    path = Path(path)
    if path.is_dir():  # a ROS 2 bag folder: its splits are scanned and joined
        return overview_of(read_source(path))
    try:
        return _from_summary(path)
    except (_NoSummary, SummaryDamage, struct.error, OSError):
        # damaged or missing summary, a file that cannot be opened, or not an MCAP file (a ROS 1
        # bag): the full read reads what it can and says what is wrong; anything else is a bug
        return overview_of(read_source(path))


def overview_of(data: McapData) -> Overview:
    """The overview of an already scanned file (``source`` "scan").

    Parameters
    ----------
    data : from :func:`~.container.read_mcap`.

    Returns
    -------
    Overview
    """
    times = {cid: data.messages[cid].log_time if cid in data.messages else np.zeros(0, np.int64) for cid in data.channels}
    topics = topic_summaries(data.channels, data.schemas, times, data.undecodable)
    return Overview(data.path, data.file_size, data.profile, data.library, dict(data.channels), dict(data.schemas),
                    dict(data.metadata), topics, "scan", list(data.damage), data, kind=data.kind)


def topic_summaries(channels: dict[int, Channel], schemas: dict[int, Schema], times: dict[int, np.ndarray],
                    undecodable: dict[int, str] | None = None) -> list[TopicSummary]:
    """One summary per topic and type: the channels of a topic that carry one schema name
    and encoding are counted as one topic.

    Parameters
    ----------
    channels, schemas : of the file.
    times : channel id -> its messages' log times [ns] (any order).
    undecodable : channel id -> why its messages cannot be decoded.

    Returns
    -------
    list of TopicSummary
        In the order of each topic's lowest channel id.
    """
    groups: dict[tuple[str, str | None, str], list[int]] = {}
    for cid, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        groups.setdefault((channel.topic, schema.name if schema else None, channel.message_encoding), []).append(cid)
    out = []
    for cids in groups.values():
        stamps = [times[c] for c in cids if len(times.get(c, ()))]
        first = min(cids, key=lambda c: (len(times.get(c, ())) == 0, int(times[c].min()) if len(times.get(c, ())) else 0))
        reasons = {(undecodable or {}).get(c) for c in cids} - {None}
        summary = TopicSummary(channels[first], schemas.get(channels[first].schema_id), sum(len(t) for t in stamps),
                               channel_ids=tuple(cids), undecodable=next(iter(sorted(reasons)), None))
        if stamps:
            _fill_times(summary, np.sort(np.concatenate(stamps)))
        out.append(summary)
    return out


def _fill_times(summary: TopicSummary, times: np.ndarray) -> None:
    summary.first_ns, summary.last_ns = int(times[0]), int(times[-1])
    summary.period_ns = float(np.median(np.diff(times))) if len(times) > 1 else None
    if len(times) > 1 and times[-1] > times[0]:
        summary.rate_hz = (len(times) - 1) / ((times[-1] - times[0]) / 1e9)


def _from_summary(path: Path) -> Overview:
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < 8 + 9 + FOOTER_SIZE + 8 or fh.read(8) != MAGIC:
            raise _NoSummary("too small or not MCAP")
        head = fh.read(9)
        if head[0] != OP_HEADER or 17 + U64.unpack_from(head, 1)[0] > size:
            raise _NoSummary("no header record")
        header = fh.read(U64.unpack_from(head, 1)[0])
        profile, o = read_string(header, 0)
        library, _ = read_string(header, o)
        section = read_summary_section(fh, size)
        if section is None or not section.crc_ok:
            raise _NoSummary("no summary section, or its CRC does not match")

        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        stats: Statistics | None = None
        chunks: list[ChunkIndex] = []
        meta_index: list[tuple[int, int]] = []
        for op, body, _ in summary_records(section.blob, section.start):
            if op == OP_SCHEMA:
                rec = parse_schema(body)
                schemas[rec.id] = rec
            elif op == OP_CHANNEL:
                rec = parse_channel(body)
                channels[rec.id] = rec
            elif op == OP_STATISTICS:
                stats = parse_statistics(body)
            elif op == OP_CHUNK_INDEX:
                chunks.append(parse_chunk_index(body))
            elif op == OP_METADATA_INDEX:
                meta_index.append(parse_metadata_index(body))
        # Report from the summary only what it fully holds (else scan): the Statistics say
        # how many messages there are; the message indexes of every chunk must hold them all
        # (per-topic spans come from them, and no message may be outside a chunk); every
        # channel with messages and every schema they name must be repeated in the summary.
        if stats is None:
            raise _NoSummary("no statistics: the summary does not say how many messages there are")
        if stats.chunk_count != len(chunks) or not all(c.message_index_offsets for c in chunks):
            raise _NoSummary("not every chunk is indexed with its message indexes")
        if any(n and cid not in channels for cid, n in stats.channel_counts.items()):
            raise _NoSummary("a channel with messages is not repeated in the summary")
        if any(c.schema_id and c.schema_id not in schemas for c in channels.values()):
            raise _NoSummary("a channel's schema is not repeated in the summary")

        times: dict[int, list[np.ndarray]] = {cid: [] for cid in channels}
        for chunk in chunks:
            at = chunk.offset + chunk.length
            if at + chunk.message_index_length > section.start:
                raise _NoSummary("message indexes past the data section")
            fh.seek(at)
            for op, body, _ in summary_records(fh.read(chunk.message_index_length), at):
                if op == OP_MESSAGE_INDEX:
                    cid, n = U16.unpack_from(body, 0)[0], U32.unpack_from(body, 2)[0]
                    if n % 16 or 6 + n > len(body):
                        raise _NoSummary("a message index of a bad length")
                    if cid not in times:
                        raise _NoSummary("a message index of a channel the summary does not repeat")
                    times[cid].append(np.frombuffer(body, "<i8", n // 8, 6)[0::2])
        metadata = {}
        for offset, length in meta_index:
            if length < 9 or offset + length > section.start:
                raise _NoSummary("metadata index points outside the data section")
            fh.seek(offset)
            rec = fh.read(length)
            if rec[0] != OP_METADATA:
                raise _NoSummary("metadata index points elsewhere")
            name, values = parse_metadata(memoryview(rec)[9:])
            metadata[name] = values

    if sum(len(t) for ts in times.values() for t in ts) != stats.message_count:
        raise _NoSummary("the message indexes do not hold every message the statistics count")
    stamps = {cid: np.concatenate(ts) if ts else np.zeros(0, np.int64) for cid, ts in times.items()}
    topics = topic_summaries(channels, schemas, stamps)
    return Overview(path, size, profile, library, channels, schemas, metadata, topics, "summary", chunks=chunks)


def first_payload(overview: Overview, channel_id: int) -> bytes | None:
    """The data of a channel's earliest message (decompressing one chunk).

    Parameters
    ----------
    overview : from :func:`read_overview`.
    channel_id : the channel.

    Returns
    -------
    bytes or None
        The message data; None if the channel has no message or no message index.

    Raises
    ------
    ChunkDamage
        The chunk or index holding the message is damaged.
    LogError
        The chunk uses an unsupported compression.
    """
    if overview.data is not None:
        m = overview.data.messages.get(channel_id)
        return overview.data.payload(channel_id, int(np.argmin(m.log_time))) if m is not None and len(m) else None
    with open(overview.path, "rb") as fh:
        for chunk in overview.chunks:
            at = chunk.message_index_offsets.get(channel_id)
            if at is None:
                continue
            where = f"log {overview.path}: the chunk at byte {chunk.offset}"
            try:
                return _first_in_chunk(fh, overview.file_size, chunk, at, where)
            except (struct.error, DecompressError) as exc:
                raise ChunkDamage(f"{where} or its message index is damaged ({exc})") from None
    return None


def _first_in_chunk(fh: BinaryIO, size: int, chunk: ChunkIndex, at: int, where: str) -> bytes | None:
    fh.seek(at)
    head = fh.read(15)
    rec_length = U64.unpack_from(head, 1)[0]
    if head[0] != OP_MESSAGE_INDEX or at + 9 + rec_length > size or chunk.offset + chunk.length > size:
        raise struct.error(f"no message index at byte {at}")
    body = head[9:] + fh.read(rec_length - 6)
    n = U32.unpack_from(body, 2)[0]
    if n < 16:
        return None
    if 6 + n > len(body):
        raise struct.error(f"the message index at byte {at} runs past its record")
    entries = np.frombuffer(body, "<i8", n // 8, 6).reshape(-1, 2)
    offset = int(entries[np.argmin(entries[:, 0]), 1])
    fh.seek(chunk.offset + 9)
    record = memoryview(fh.read(chunk.length - 9))
    info = parse_chunk_header(record)
    unsupported = unsupported_compression(info.compression)
    if unsupported:
        raise LogError(f"{where}: {unsupported}")
    raw = decompress(info.compression, record[info.data_offset:info.data_offset + info.data_size], info.uncompressed_size)
    if len(raw) != info.uncompressed_size:
        raise struct.error(f"it decompresses to {len(raw)} bytes, its header says {info.uncompressed_size}")
    if info.crc and zlib.crc32(raw) != info.crc:
        raise struct.error("its CRC does not match the data")
    if not 0 <= offset <= len(raw) - 31:
        raise struct.error(f"the message index points outside the chunk (byte {offset})")
    record_length = U64.unpack_from(raw, offset + 1)[0]
    if raw[offset] != OP_MESSAGE or not 22 <= record_length <= len(raw) - offset - 9:
        raise struct.error(f"the message index points at no Message record (byte {offset} of the chunk)")
    return bytes(raw[offset + 31:offset + 9 + record_length])
