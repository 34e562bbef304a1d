"""Bulk MCAP container reading: every message of a file as numpy columns, fast.

The ``mcap`` Python reader costs ~15 us per message before any decoding; a 100 s, 1 kHz,
six-topic log has 600k messages. Here the file is read in one go, the top-level records are
walked (a few per chunk), each chunk is decompressed once, and the message records inside
are located through the chunk's message indexes and checked as whole arrays (a Python walk
only where there is no index). Damage is collected, not raised, so the caller can decide
between an error and salvaging the readable part.

Record layouts follow the MCAP specification (https://mcap.dev/spec): every record is
``opcode u8, length u64, body``; a Message body is ``channel_id u16, sequence u32,
log_time u64, publish_time u64, data``.
"""

from __future__ import annotations

import os
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .compression import DecompressError, decompress, unsupported_compression
from .errors import LogError, read_input_file

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 0x07, 0x08, 0x0B, 0x0C
OP_METADATA_INDEX, OP_DATA_END = 0x0D, 0x0F
OPCODE_NAMES = MappingProxyType({
    0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message", 0x06: "Chunk",
    0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment", 0x0A: "AttachmentIndex",
    0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "MetadataIndex", 0x0E: "SummaryOffset", 0x0F: "DataEnd",
})

_INDEX_ENTRY = np.dtype([("log_time", "<i8"), ("offset", "<i8")])
U16, U32, U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class Damage:
    """Where and how a file is damaged: ``offset`` [byte] where the damage starts."""

    kind: str  # "truncated" | "corrupt-chunk" | "bad-record"
    offset: int
    detail: str
    messages_lost: int | None = None


@dataclass
class ChannelMessages:
    """One channel's messages in file order: log times [ns] and payload slices of the buffer
    (publish times: :meth:`McapData.publish_time`)."""

    log_time: np.ndarray
    start: np.ndarray
    size: np.ndarray

    def __len__(self) -> int:
        return len(self.log_time)


@dataclass
class McapData:
    """Everything readable in one MCAP file."""

    path: Path
    file_size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    buffer: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    messages: dict[int, ChannelMessages] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)
    complete: bool = False  # footer and closing magic seen
    data_end: bool = False  # the DataEnd record was reached: every message record is present
    kind: str = "MCAP file"  # what the log is, for reports ("ROS 2 bag, SQLite3 storage", "ROS 1 bag", ...)
    undecodable: dict[int, str] = field(default_factory=dict)  # channel id -> why its messages cannot be decoded
    warnings: list[str] = field(default_factory=list)  # what the reader found amiss, one sentence each
    notes: list[str] = field(default_factory=list)  # how it was read, for reports (where definitions came from)

    @property
    def message_count(self) -> int:
        return sum(len(m) for m in self.messages.values())

    def count(self, channel_id: int) -> int:
        """Messages of a channel."""
        return len(self.messages[channel_id]) if channel_id in self.messages else 0

    def payload(self, channel_id: int, k: int) -> bytes:
        """The raw message data of message ``k`` (file order) of a channel."""
        m = self.messages[channel_id]
        start = int(m.start[k])
        return self.buffer[start:start + int(m.size[k])].tobytes()

    def publish_time(self, channel_id: int) -> np.ndarray:
        """Publish times [ns] of a channel's messages (file order)."""
        return take(self.buffer, self.messages[channel_id].start - 8, "<i8")

    def schema_of(self, channel_id: int) -> Schema | None:
        return self.schemas.get(self.channels[channel_id].schema_id)

    def start_ns(self) -> int | None:
        """Earliest log time of any message [ns]."""
        firsts = [int(m.log_time.min()) for m in self.messages.values() if len(m)]
        return min(firsts) if firsts else None


class _Corrupt(Exception):
    """Internal: record framing broken at ``offset`` (relative to the stream walked)."""

    def __init__(self, offset: int, detail: str) -> None:
        super().__init__(detail)
        self.offset = offset
        self.detail = detail


def take(buf: np.ndarray, pos: np.ndarray, dtype: Any) -> np.ndarray:
    """Values of ``dtype`` at byte offsets ``pos`` of a uint8 buffer (unaligned gather).

    A view of the buffer with a stride of one byte gives every offset its own element, so
    one fancy index does the gather.

    Parameters
    ----------
    buf : a uint8 array.
    pos : byte offsets, each with ``dtype.itemsize`` bytes after it in ``buf``.
    dtype : the value type (e.g. ``"<i8"``).

    Returns
    -------
    numpy.ndarray
        One value per offset.
    """
    dtype = np.dtype(dtype)
    if len(pos) == 0 or len(buf) < dtype.itemsize:
        return np.zeros(len(pos), dtype)
    view = np.ndarray(buffer=buf, dtype=dtype, shape=(len(buf) - dtype.itemsize + 1,), strides=(1,))
    return view[pos]


def read_string(body: bytes | memoryview, o: int) -> tuple[str, int]:
    """An MCAP string (u32 length, UTF-8 bytes) at offset ``o``: (text, offset after it).

    Raises
    ------
    struct.error
        The string runs past ``body``.
    """
    n = U32.unpack_from(body, o)[0]
    o += 4
    if o + n > len(body):
        raise struct.error("string runs past the record")
    return bytes(body[o:o + n]).decode("utf-8", errors="replace"), o + n


def read_string_map(body: bytes | memoryview, o: int) -> tuple[dict[str, str], int]:
    """An MCAP ``map<string, string>`` (u32 byte length, pairs) at ``o``: (map, offset after it).

    Raises
    ------
    struct.error
        The map runs past ``body``.
    """
    n = U32.unpack_from(body, o)[0]
    o += 4
    end = o + n
    out: dict[str, str] = {}
    while o < end:
        key, o = read_string(body, o)
        value, o = read_string(body, o)
        out[key] = value
    return out, end


def parse_schema(body: bytes | memoryview) -> Schema:
    """A Schema record's body (MCAP spec); struct.error if it is cut."""
    sid = U16.unpack_from(body, 0)[0]
    name, o = read_string(body, 2)
    encoding, o = read_string(body, o)
    n = U32.unpack_from(body, o)[0]
    if o + 4 + n > len(body):
        raise struct.error("schema data runs past the record")
    return Schema(sid, name, encoding, bytes(body[o + 4:o + 4 + n]))


def parse_channel(body: bytes | memoryview) -> Channel:
    """A Channel record's body (MCAP spec); struct.error if it is cut."""
    cid, sid = U16.unpack_from(body, 0)[0], U16.unpack_from(body, 2)[0]
    topic, o = read_string(body, 4)
    encoding, o = read_string(body, o)
    meta, o = read_string_map(body, o)
    return Channel(cid, sid, topic, encoding, meta)


def parse_metadata(body: bytes | memoryview) -> tuple[str, dict[str, str]]:
    """A Metadata record's body: (name, str -> str map); struct.error if it is cut."""
    name, o = read_string(body, 0)
    meta, _ = read_string_map(body, o)
    return name, meta


@dataclass(frozen=True)
class ChunkHeader:
    """The fields of a Chunk record before its records: log time span [ns], uncompressed
    size [byte], CRC of the uncompressed records (0: none), compression, and where the
    compressed records are within the chunk body [byte]."""

    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int  # of the compressed records, within the chunk body
    data_size: int


def parse_chunk_header(body: bytes | memoryview) -> ChunkHeader:
    """The header of a Chunk record's body; struct.error if it is cut."""
    start, end, usize = struct.unpack_from("<QQQ", body, 0)
    crc = U32.unpack_from(body, 24)[0]
    compression, o = read_string(body, 28)
    size = U64.unpack_from(body, o)[0]
    return ChunkHeader(start, end, usize, crc, compression, o + 8, size)


class _Scan:
    """State of one file scan (instantiated per read; nothing module-level)."""

    def __init__(self, path: Path, data: bytes) -> None:
        self.data = data
        self.out = McapData(path=path, file_size=len(data))
        self.segments: list[bytes] = []
        self.chunks: list[tuple[int, memoryview, np.ndarray | None]] = []  # (file offset, body, index entries)
        self.offsets: list[np.ndarray] = []
        self.top_messages: list[int] = []  # file offsets of un-chunked Message records

    def walk(self, raw: bytes, start: int, stop: int, partial: bool = False) -> list[int]:
        """Record-by-record walk of a record stream; registers schemas/channels, returns the
        offsets of Message records. ``partial``: stop quietly at a cut record."""
        out: list[int] = []
        pos = start
        while pos < stop:
            if pos + 9 > stop:
                if partial:
                    break
                raise _Corrupt(pos, "a record header is cut short")
            op = raw[pos]
            length = U64.unpack_from(raw, pos + 1)[0]
            end = pos + 9 + length
            if end > stop:
                if partial:
                    break
                raise _Corrupt(pos, f"a {OPCODE_NAMES.get(op, f'opcode 0x{op:02x}')} record of {length} bytes runs past the end")
            if op == OP_MESSAGE:
                if length < 22:
                    raise _Corrupt(pos, f"a Message record of {length} bytes is shorter than its 22-byte header")
                out.append(pos)
            elif op in (OP_SCHEMA, OP_CHANNEL):
                try:
                    rec = (parse_schema if op == OP_SCHEMA else parse_channel)(memoryview(raw)[pos + 9:end])
                except (struct.error, UnicodeDecodeError) as exc:
                    raise _Corrupt(pos, f"unreadable {OPCODE_NAMES[op]} record ({exc})") from None
                (self.out.schemas if op == OP_SCHEMA else self.out.channels)[rec.id] = rec
            elif op < 0x80:  # 0x80-0xff are private records a reader may skip
                raise _Corrupt(pos, f"unexpected record opcode 0x{op:02x} inside a chunk")
            pos = end
        return out

    def chunk_messages(self, raw: bytes, entries: np.ndarray | None, verified: bool = False) -> np.ndarray:
        """Offsets of the Message records in a decompressed chunk, via its index if any.

        ``verified``: the chunk passed its CRC, so an index that does not fit it is what is
        damaged (the message indexes lie outside the chunk, uncovered by its CRC): the
        chunk is walked record by record instead."""
        n = len(raw)
        if entries is None or len(entries) == 0 or n < 31:
            return np.asarray(self.walk(raw, 0, n), dtype=np.int64)
        if verified:
            try:
                return self._indexed_messages(raw, entries)
            except _Corrupt:
                return np.asarray(self.walk(raw, 0, n), dtype=np.int64)
        return self._indexed_messages(raw, entries)

    def _indexed_messages(self, raw: bytes, entries: np.ndarray) -> np.ndarray:
        n = len(raw)
        offs = entries["offset"]
        if len(offs) > 1 and not np.all(offs[1:] > offs[:-1]):
            offs = np.sort(offs, kind="stable")  # per-channel runs: timsort merges them
        if offs[0] < 0 or offs[-1] > n - 31:  # (offs + 31 could wrap)
            raise _Corrupt(0, "the message index points outside the chunk")
        arr = np.frombuffer(raw, np.uint8)
        length = take(arr, offs + 1, "<u8")
        # compare as u64 first: a length of 2**63 or more wraps negative as int64
        if np.any(arr[offs] != OP_MESSAGE) or np.any(length < 22) or np.any(length > n):
            raise _Corrupt(0, "the message index does not point at Message records")
        ends = offs + 9 + length.astype(np.int64)
        if ends.max() > n:
            raise _Corrupt(0, "the message index does not point at Message records")
        # Every byte between indexed messages must be other records (schemas, channels):
        # walk those holes, which also finds any message the index missed.
        prev_end = np.concatenate(([0], ends[:-1]))
        if np.any(prev_end > offs):
            raise _Corrupt(0, "indexed Message records overlap")
        extra: list[int] = []
        for k in np.flatnonzero(prev_end < offs):
            extra += self.walk(raw, int(prev_end[k]), int(offs[k]))
        if ends[-1] < n:
            extra += self.walk(raw, int(ends[-1]), n)
        if extra:
            offs = np.sort(np.concatenate((offs, np.asarray(extra, dtype=np.int64))))
        return offs

    def add_segment(self, raw: bytes, offs: np.ndarray) -> None:
        if len(offs):
            self.segments.append(raw)
            self.offsets.append(offs)

    def index_entries(self, pos: int) -> tuple[np.ndarray | None, int]:
        """MessageIndex records following a chunk at ``pos``: their entries and where they end."""
        data, n = self.data, len(self.data)
        parts = []
        while pos + 9 <= n and data[pos] == OP_MESSAGE_INDEX:
            length = U64.unpack_from(data, pos + 1)[0]
            end = pos + 9 + length
            if end > n:
                break
            count = U32.unpack_from(data, pos + 11)[0]
            if 15 + count > end - pos or count % 16:
                break
            parts.append(np.frombuffer(data, _INDEX_ENTRY, count // 16, pos + 15))
            pos = end
        return (np.concatenate(parts) if parts else None), pos


def read_mcap(path: str | os.PathLike[str], data: bytes | None = None) -> McapData:
    """Read every message of an MCAP file, collecting damage in ``.damage``.

    Parameters
    ----------
    path : the MCAP file.
    data : its bytes, if already in memory (a split decompressed from ``.mcap.zstd``);
        None: read the file.

    Returns
    -------
    McapData
        Schemas, channels, metadata and every readable message (log times [ns], payload
        slices); a truncated or corrupt file returns what is readable, its ``damage`` says what
        is not.

    Raises
    ------
    LogError
        The file cannot be an MCAP log at all (missing, empty, wrong magic), or a chunk uses
        an unsupported compression (not damage: salvaging cannot help).
    """
    path = Path(path)
    data = _read_file(path) if data is None else _check_magic(path, data)
    scan = _Scan(path, data)
    out = scan.out
    n = len(data)
    pos = 8
    prev_message: list[int] = []  # the previous record, if it was a Message: [its offset]
    while pos < n:
        if pos + 9 > n:
            out.damage.append(Damage("truncated", pos, f"the file ends inside a record header at byte {n}"))
            break
        op = data[pos]
        length = U64.unpack_from(data, pos + 1)[0]
        end = pos + 9 + length
        if end > n and op not in OPCODE_NAMES and op < 0x80 and prev_message and prev_message == scan.top_messages[-1:]:
            # no record starts here (a reserved opcode whose length runs past the file): the
            # framing broke, so the Message record before, whose length led here, is suspect
            lost = scan.top_messages.pop()
            out.damage.append(Damage("bad-record", lost, f"the record framing breaks at byte {pos} (opcode 0x{op:02x}, "
                                     f"{length} bytes): the Message record at byte {lost} before it has a wrong "
                                     f"length", 1))
            break
        prev_message = [pos] if op == OP_MESSAGE else []
        if end > n:
            name = OPCODE_NAMES.get(op, f"opcode 0x{op:02x}")
            if op == OP_CHUNK:
                scan.chunks.append((pos, memoryview(data)[pos + 9:n], None))
            out.damage.append(Damage("truncated", pos, f"a {name} record of {length} bytes at byte {pos} "
                                     f"is cut at byte {n}", None if op == OP_CHUNK else 0))
            break
        body = memoryview(data)[pos + 9:end]
        try:
            if op == OP_CHUNK:
                entries, next_pos = scan.index_entries(end)
                scan.chunks.append((pos, body, entries))
                pos = next_pos
                continue
            if op == OP_MESSAGE:
                if length < 22:  # its framing is intact: skip the record, lose no other
                    out.damage.append(Damage("bad-record", pos, f"a Message record at byte {pos} has {length} "
                                             f"bytes, shorter than its 22-byte header", 1))
                else:
                    scan.top_messages.append(pos)
            elif op == OP_SCHEMA:
                rec = parse_schema(body)
                out.schemas[rec.id] = rec
            elif op == OP_CHANNEL:
                rec = parse_channel(body)
                out.channels[rec.id] = rec
            elif op == OP_METADATA:
                name, meta = parse_metadata(body)
                out.metadata[name] = meta
            elif op == OP_HEADER:
                out.profile, o = read_string(body, 0)
                out.library, _ = read_string(body, o)
            elif op == OP_DATA_END:
                out.data_end = True
            elif op == OP_FOOTER:
                if data[end:end + 8] != MAGIC:
                    out.damage.append(Damage("truncated", end, "the closing MCAP magic after the footer is missing"))
                else:
                    out.complete = True
                break
        except (struct.error, UnicodeDecodeError) as exc:
            out.damage.append(Damage("bad-record", pos, f"unreadable {OPCODE_NAMES.get(op, op)} record at byte {pos} ({exc})"))
            break
        pos = end
    else:
        out.damage.append(Damage("truncated", n, f"the file ends at byte {n} without the MCAP footer"))
    _read_chunks(scan, cut=len(scan.chunks) - 1 if out.damage and out.damage[-1].kind == "truncated"
                 and scan.chunks and scan.chunks[-1][0] == out.damage[-1].offset else None)
    if scan.top_messages:
        offs = np.asarray(scan.top_messages, dtype=np.int64)
        # un-chunked messages: their records live in the file itself
        scan.segments.append(data)
        scan.offsets.append(offs)
    _assemble(scan)
    out.damage.sort(key=lambda d: d.offset if d.offset >= 0 else 1 << 62)
    return out


def _read_file(path: Path) -> bytes:
    return _check_magic(path, read_input_file(path, "log", "an MCAP file", LogError))


def _check_magic(path: Path, data: bytes) -> bytes:
    if not data:
        raise LogError(f"log {path}: the file is empty (0 bytes); expected an MCAP log")
    if data[:8] != MAGIC:
        if data.startswith(b"SQLite format 3\0"):
            raise LogError(f"log {path}: a ROS 2 bag file in the SQLite3 storage (.db3): pass its bag folder "
                           f"(with metadata.yaml) instead, or convert the bag to MCAP: ros2 bag convert -i BAG "
                           f"-o out.yaml (out.yaml: 'output_bags: [{{uri: BAG_mcap, storage_id: mcap}}]')")
        if len(data) < 8 and MAGIC.startswith(data):
            raise LogError(f"log {path}: only {len(data)} bytes, cut inside the 8-byte MCAP magic")
        raise LogError(f"log {path}: not an MCAP file: expected the MCAP magic {MAGIC!r} at byte 0, found {data[:8]!r}")
    return data


def _read_chunks(scan: _Scan, cut: int | None) -> None:
    """Decompress every chunk (in threads: zstd and lz4 release the GIL), then locate its
    messages in file order. ``cut``: index of a chunk cut short by the end of the file."""
    heads, payloads = [], []
    for pos, body, _ in scan.chunks:
        try:
            head = parse_chunk_header(body)
        except (struct.error, UnicodeDecodeError):
            head = None
        heads.append(head)
        payloads.append(None if head is None else body[head.data_offset:head.data_offset + head.data_size])
        unsupported = None if head is None else unsupported_compression(head.compression)
        if unsupported:
            # not damage: the file is fine, this reader cannot decode it; salvage cannot help
            raise LogError(f"log {scan.out.path}: the chunk at byte {pos}: {unsupported}")

    def work(k: int) -> bytes | DecompressError | None:
        head = heads[k]
        if head is None:
            return None
        try:
            return decompress(head.compression, payloads[k], head.uncompressed_size, partial=k == cut)
        except DecompressError as exc:  # damaged data; anything else is a bug and propagates
            return exc

    if len(scan.chunks) > 2 and (os.cpu_count() or 1) > 1:
        with ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1)) as pool:
            results = list(pool.map(work, range(len(scan.chunks))))
    else:
        results = [work(k) for k in range(len(scan.chunks))]
    for k, ((pos, body, entries), head, raw) in enumerate(zip(scan.chunks, heads, results)):
        if k == cut:
            if isinstance(raw, bytes):
                try:
                    scan.add_segment(raw, np.asarray(scan.walk(raw, 0, len(raw), partial=True), dtype=np.int64))
                except _Corrupt as exc:  # records broken before the cut, not just cut by it
                    scan.out.damage.append(Damage("corrupt-chunk", pos, f"chunk at byte {pos} is corrupt: {exc.detail}"))
            continue
        lost = None if entries is None else len(entries)
        try:
            if head is None:
                raise _Corrupt(0, "its header is unreadable")
            if head.data_offset + head.data_size > len(body):
                raise _Corrupt(0, "its compressed data runs past the record")
            if isinstance(raw, DecompressError):
                raise _Corrupt(0, f"{head.compression or 'uncompressed'} data does not decompress ({raw})")
            if len(raw) != head.uncompressed_size:
                raise _Corrupt(0, f"decompresses to {len(raw)} bytes, expected {head.uncompressed_size}")
            if head.crc and zlib.crc32(raw) != head.crc:
                raise _Corrupt(0, "its CRC does not match the data")
            scan.add_segment(raw, scan.chunk_messages(raw, entries, verified=bool(head.crc)))
        except _Corrupt as exc:
            span = f" (log times {head.start_ns}-{head.end_ns} ns)" if head is not None else ""
            scan.out.damage.append(Damage("corrupt-chunk", pos, f"chunk at byte {pos}{span} is corrupt: {exc.detail}", lost))


def _assemble(scan: _Scan) -> None:
    """Join the record streams and split the message headers by channel, keeping file order."""
    out = scan.out
    if not scan.segments:
        return
    bases = np.cumsum([0] + [len(s) for s in scan.segments[:-1]], dtype=np.int64)
    # copied into one buffer segment by segment, each dropped once copied (a join would hold
    # every decompressed chunk twice at its peak; np.empty's pages are only taken as written)
    buffer = np.empty(sum(len(s) for s in scan.segments), np.uint8)
    for k, base in enumerate(bases.tolist()):
        segment = scan.segments[k]
        buffer[base:base + len(segment)] = np.frombuffer(segment, np.uint8)
        scan.segments[k] = b""
    del segment
    offs = np.concatenate([o + b for o, b in zip(scan.offsets, bases)])
    # Gather in file order (sequential memory access is several times faster than
    # channel by channel), then group by channel with a stable radix sort on the u16 ids.
    channel = take(buffer, offs + 9, "<u2")
    known = np.isin(channel, np.fromiter(out.channels, dtype=np.uint16, count=len(out.channels)))
    if not known.all():
        k = int(np.argmax(~known))
        out.damage.append(Damage("bad-record", -1, f"{int((~known).sum())} messages name channel id "
                                 f"{int(channel[k])}, which the file never defines", int((~known).sum())))
        offs, channel = offs[known], channel[known]
    length = take(buffer, offs + 1, "<u8").astype(np.int64)
    log_time = take(buffer, offs + 15, "<i8")
    order = np.argsort(channel, kind="stable")
    offs, channel, length, log_time = (a[order] for a in (offs, channel, length, log_time))
    bounds = np.flatnonzero(np.diff(channel)) + 1
    for lo, hi in zip(np.concatenate(([0], bounds)), np.concatenate((bounds, [len(offs)]))):
        if hi > lo:
            out.messages[int(channel[lo])] = ChannelMessages(
                log_time=log_time[lo:hi], start=offs[lo:hi] + 31, size=length[lo:hi] - 22)
    out.buffer = buffer
