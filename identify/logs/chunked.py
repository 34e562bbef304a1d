"""Reading the signals of an indexed MCAP file chunk by chunk, in bounded memory.

:func:`~.container.read_mcap` holds the whole file and every decompressed chunk at once
(about 2.5 times the uncompressed size of the data). A log of an hour at 1 kHz on six topics
is ~1.6 GB of records; what a reader keeps of it is one float64 value and one int64 time
stamp per message (~350 MB). Here:

1. :func:`open_indexed` walks the file's top-level records, reading only record headers, the
   small records (header, metadata) and each chunk's header, and seeking past chunk bodies;
   the MessageIndex records after each chunk give the message count of every channel. It
   takes channels and schemas from top-level records, those of the summary section included
   (rosbag2 and the ``mcap`` writers define channels inside the first chunk and repeat them
   in the summary). It returns None (the caller reads the file the
   old way, which also reports damage) for anything it does not handle: a damaged or
   truncated file, messages outside chunks, a chunk without message indexes, an unsupported
   compression, a channel with messages that no top-level record defines.
2. :func:`read_fields` reads the chunks in file order a few megabytes at a time, decodes the
   asked-for fields of those messages (:class:`~.decode.ChannelDecoder`, fast paths
   included) into arrays preallocated from the counts, and drops the chunks. Anything
   unexpected on the way (a decode error, counts that do not add up, a chunk that fails its
   CRC) raises :class:`Fallback`: the caller then reads the file the old way, which raises
   the same error with the same message as before, or salvages.

The values are the old reader's bit for bit: the same decoders run on the same messages in
the same (file) order, only in slices.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import deque
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from servopneu.plant.errors import InputError

from .compression import DecompressError, decompress, unsupported_compression
from .container import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    U16,
    U32,
    U64,
    Channel,
    ChunkHeader,
    McapData,
    Schema,
    _assemble,
    _Corrupt,
    _Scan,
    parse_channel,
    parse_chunk_header,
    parse_metadata,
    parse_schema,
    read_string,
)
from .decode import ChannelDecoder
from .fieldpath import FieldPath

#: decompressed bytes decoded together [byte]: large enough that numpy's per-call cost is
#: spread over many messages, small against the decoded arrays of a long log
BATCH_BYTES = 8 << 20
#: the largest small record (header, metadata, schema, channel) read in full during the walk [byte]
_SMALL_RECORD = 64 << 20


class Fallback(Exception):
    """Internal: the file needs the whole-file reader (damage, or an error to report as it does)."""


@dataclass(frozen=True)
class ChunkRef:
    """One chunk: its record's file ``offset`` and ``length`` (header + body) [byte], its header,
    and the file span of the MessageIndex records after it."""

    offset: int
    length: int
    header: ChunkHeader
    index_end: int


@dataclass
class IndexedLog:
    """What an indexed MCAP file holds, known before any chunk is decompressed.

    Offers what :func:`~.reader.signal_mapping` and the reader's checks use of a
    :class:`~.container.McapData` (channels, schemas, metadata, counts); ``origin_ns`` (the
    earliest log time [ns]) is set by :func:`read_fields`.
    """

    path: Path
    file_size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    chunks: list[ChunkRef] = field(default_factory=list)
    damage: list = field(default_factory=list)  # always empty: damaged files are read the old way
    origin_ns: int | None = None

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def count(self, channel_id: int) -> int:
        """Messages of a channel in the file."""
        return self.counts.get(channel_id, 0)

    def schema_of(self, channel_id: int) -> Schema | None:
        return self.schemas.get(self.channels[channel_id].schema_id)

    def start_ns(self) -> int | None:
        """Earliest log time of any message [ns] (after :func:`read_fields`)."""
        return self.origin_ns


def open_indexed(path: str | os.PathLike[str]) -> IndexedLog | None:
    """The layout of an intact, indexed, chunked MCAP file, without decompressing a chunk.

    Parameters
    ----------
    path : the MCAP file.

    Returns
    -------
    IndexedLog or None
        None if the file is anything else (damaged, unindexed, not a file, ...): read it with
        :func:`~.container.read_mcap`, which says what is wrong.
    """
    path = Path(path)
    try:
        with open(path, "rb", buffering=0) as fh:  # small reads at scattered offsets
            size = os.fstat(fh.fileno()).st_size
            if fh.read(8) != MAGIC:
                return None
            log = IndexedLog(path, size)
            if not _walk(fh, size, log):
                return None
    except (OSError, struct.error, UnicodeDecodeError):
        return None
    if any(cid not in log.channels for cid in log.counts) or not log.chunks:
        return None
    return log


def _walk(fh: BinaryIO, size: int, log: IndexedLog) -> bool:
    """Top-level records up to the footer: True if the file is one this module reads."""
    pos = 8
    while True:
        fh.seek(pos)
        head = fh.read(9)
        if len(head) < 9:
            return False  # no footer: truncated
        op, length = head[0], U64.unpack_from(head, 1)[0]
        end = pos + 9 + length
        if end > size:
            return False
        if op == OP_CHUNK:
            body = fh.read(min(length, 4096))
            chunk = parse_chunk_header(body)
            if unsupported_compression(chunk.compression) or chunk.data_offset + chunk.data_size > length:
                return False
            index_end = _message_indexes(fh, end, size, log)
            if index_end == end:
                return False  # a chunk without message indexes: walked record by record the old way
            log.chunks.append(ChunkRef(pos, 9 + length, chunk, index_end))
            pos = index_end
            continue
        if op in (OP_MESSAGE, OP_MESSAGE_INDEX):
            return False  # a message outside chunks, an index without its chunk
        if op in (OP_HEADER, OP_METADATA, OP_SCHEMA, OP_CHANNEL):
            if length > _SMALL_RECORD:
                return False
            body = fh.read(length)
            if op == OP_HEADER:
                log.profile, o = read_string(body, 0)
                log.library, _ = read_string(body, o)
            elif op == OP_METADATA:
                name, meta = parse_metadata(body)
                log.metadata[name] = meta
            elif op == OP_SCHEMA:
                rec = parse_schema(body)
                log.schemas[rec.id] = rec
            else:
                rec = parse_channel(body)
                log.channels[rec.id] = rec
        elif op == OP_FOOTER:
            fh.seek(end)
            return fh.read(8) == MAGIC
        elif op == OP_DATA_END:
            pass
        pos = end


def _message_indexes(fh: BinaryIO, pos: int, size: int, log: IndexedLog) -> int:
    """Count the messages of the MessageIndex records at ``pos``; where they end [byte]."""
    while pos + 15 <= size:
        fh.seek(pos)
        head = fh.read(15)
        if head[0] != OP_MESSAGE_INDEX:
            break
        length = U64.unpack_from(head, 1)[0]
        cid, n = U16.unpack_from(head, 9)[0], U32.unpack_from(head, 11)[0]
        if pos + 9 + length > size or n % 16 or 6 + n > length:
            raise struct.error(f"a MessageIndex record at byte {pos} does not fit")
        log.counts[cid] = log.counts.get(cid, 0) + n // 16
        pos += 9 + length
    return pos


@dataclass(frozen=True)
class FieldRequest:
    """A column to read from a channel: ``kind`` "values" (the float64 field ``path``) or
    "stamps" (int64 [ns]: ``time`` "log_time", "publish_time" or the stamp field ``path``)."""

    channel_id: int
    kind: str
    time: str = "log_time"
    path: FieldPath | None = None


def _read_at(fd: int, size: int, offset: int) -> bytes:
    if hasattr(os, "pread"):
        return os.pread(fd, size, offset)
    os.lseek(fd, offset, os.SEEK_SET)  # no pread (Windows): only ever called from one thread
    return os.read(fd, size)


def _load(fd: int, ref: ChunkRef) -> tuple[bytes, bytes] | None:
    """A chunk's record and message indexes as read, and its records decompressed and checked;
    None if it is damaged. Runs in worker threads (pread, zstd, lz4 and crc32 release the GIL)."""
    region = _read_at(fd, ref.index_end - ref.offset, ref.offset)
    head = ref.header
    if len(region) != ref.index_end - ref.offset:
        return None
    try:
        raw = decompress(head.compression, memoryview(region)[9 + head.data_offset:9 + head.data_offset + head.data_size],
                         head.uncompressed_size)
    except DecompressError:
        return None
    if len(raw) != head.uncompressed_size or (head.crc and zlib.crc32(raw) != head.crc):
        return None
    return region, raw


def _loaded(fd: int, log: IndexedLog) -> Iterator[tuple[ChunkRef, tuple[bytes, bytes] | None]]:
    """The chunks of ``log`` in file order, loaded ahead by two threads while the caller decodes,
    at most about :data:`BATCH_BYTES` of decompressed data ahead."""
    if len(log.chunks) <= 2 or (os.cpu_count() or 1) < 2 or not hasattr(os, "pread"):
        for ref in log.chunks:
            yield ref, _load(fd, ref)
        return
    with ThreadPoolExecutor(max_workers=2) as pool:
        ahead: deque = deque()
        queued = 0  # decompressed bytes loaded or loading, not yet handed out
        try:
            for ref in log.chunks:
                ahead.append((ref, pool.submit(_load, fd, ref)))
                queued += ref.header.uncompressed_size
                while queued >= BATCH_BYTES and len(ahead) > 1:
                    done, future = ahead.popleft()
                    queued -= done.header.uncompressed_size
                    yield done, future.result()
            while ahead:
                done, future = ahead.popleft()
                yield done, future.result()
        finally:  # the caller stopped early (Fallback): drop what is still queued
            for _, future in ahead:
                future.cancel()


def _batches(fd: int, log: IndexedLog) -> Iterator[McapData]:
    """The messages of the chunks, a few (:data:`BATCH_BYTES`) decompressed chunks at a time."""
    scan, held = _new_scan(log), 0
    for ref, loaded in _loaded(fd, log):
        if loaded is None:
            raise Fallback()  # a damaged chunk: the whole-file reader reports it
        scan.data, raw = loaded
        entries, _ = scan.index_entries(ref.length)
        try:
            scan.add_segment(raw, scan.chunk_messages(raw, entries, verified=bool(ref.header.crc)))
        except _Corrupt:  # the old reader reports it as damage
            raise Fallback() from None
        held += len(raw)
        if held >= BATCH_BYTES:
            yield _finish(scan)
            scan, held = _new_scan(log), 0
    if scan.segments:
        yield _finish(scan)


def _new_scan(log: IndexedLog) -> _Scan:
    scan = _Scan(log.path, b"")
    scan.out.channels, scan.out.schemas = dict(log.channels), dict(log.schemas)
    return scan


def _finish(scan: _Scan) -> McapData:
    _assemble(scan)
    if scan.out.damage:
        raise Fallback()
    return scan.out


def read_fields(log: IndexedLog, requests: list[FieldRequest], *, fast: bool = True) -> list[np.ndarray]:
    """Every requested column, read chunk by chunk; sets ``log.origin_ns``.

    Parameters
    ----------
    log : from :func:`open_indexed`.
    requests : the columns to read.
    fast : use the bulk decoders where the layout allows.

    Returns
    -------
    list of numpy.ndarray
        Per request, the array of the channel's messages in file order (float64 values, int64 [ns]
        stamps), equal to what :class:`~.decode.ChannelDecoder` gives on the whole file.

    Raises
    ------
    Fallback
        A decode error, damage, or counts that disagree with the messages: read the file
        the old way.
    """
    out = [np.empty(log.count(r.channel_id), np.float64 if r.kind == "values" else np.int64) for r in requests]
    filled = dict.fromkeys(log.counts, 0)
    decoders: dict = {}  # generic decoders, built once per channel for every batch
    origin = None
    fd = os.open(log.path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        for batch in _batches(fd, log):
            decoder = ChannelDecoder(batch, fast=fast, decoders=decoders)
            for cid, m in batch.messages.items():
                lo, n = filled.get(cid, 0), len(m)
                if lo + n > log.count(cid):
                    raise Fallback()
                filled[cid] = lo + n
                first = int(m.log_time.min())
                origin = first if origin is None else min(origin, first)
            for k, r in enumerate(requests):
                m = batch.messages.get(r.channel_id)
                if m is None:
                    continue
                lo = filled[r.channel_id] - len(m)
                try:
                    if r.kind == "values":
                        column = decoder.values(r.channel_id, r.path)
                    else:
                        column = decoder.stamps(r.channel_id, r.time, r.path)
                except InputError:
                    raise Fallback() from None  # the whole-file reader names the message as before
                out[k][lo:lo + len(m)] = column
    finally:
        os.close(fd)
    if filled != {cid: log.count(cid) for cid in filled}:
        raise Fallback()
    log.origin_ns = origin
    return out
