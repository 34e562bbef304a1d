"""Cheap consistency checks of an MCAP file's summary section, before trusting it.

The summary (statistics, chunk and message indexes) lets ``identify inspect`` report a log without
decompressing it, but parts of it are covered by no CRC; these checks read only the summary and
the index record headers (no decompression) and say what disagrees.
"""

from __future__ import annotations

import os
import struct
import zlib
from typing import Any

from .mcap_fast import (
    _U16,
    _U32,
    _U64,
    MAGIC,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_STATISTICS,
)


def check_summary(path: str | os.PathLike[str]) -> tuple[list[str], tuple[int, int] | None]:
    """Cheap checks of a file's summary against itself and the records it points at (no
    chunk is decompressed): summary CRC, statistics vs chunk indexes (counts, time span),
    each channel's count vs its message indexes, where chunk and metadata indexes point.
    Returns what disagrees (empty: consistent, or no summary) and the log time bounds [ns]
    of the indexed chunks (None: no chunk index), which all message index times are within."""
    footer = 1 + 8 + 20
    try:
        fh = open(path, "rb")
    except OSError:
        return [], None  # the reader says what is wrong with the file
    with fh:
        size = os.fstat(fh.fileno()).st_size
        if size < 8 + footer + 8:
            return [], None
        fh.seek(size - 8 - footer)
        tail = fh.read(footer + 8)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER or _U64.unpack_from(tail, 1)[0] != 20:
            return [], None
        summary_start, _, summary_crc = struct.unpack_from("<QQI", tail, 9)
        if summary_start == 0 or summary_start > size - 8 - footer:
            return [], None
        fh.seek(summary_start)
        blob = fh.read(size - 8 - footer - summary_start)
        if summary_crc and zlib.crc32(tail[:1 + 8 + 16], zlib.crc32(blob)) != summary_crc:
            return [f"the summary CRC does not match (footer 0x{summary_crc:08x})"], None
        try:
            return _summary_problems(fh, blob, summary_start)
        except (struct.error, ValueError, IndexError, OverflowError) as exc:
            return [f"an unreadable summary record ({exc})"], None


def _at(fh: Any, offset: int, n: int) -> bytes:
    fh.seek(offset)
    return fh.read(n)


def _summary_problems(fh: Any, blob: bytes, summary_start: int) -> tuple[list[str], tuple[int, int] | None]:
    problems: list[str] = []
    stats: tuple[int, int, int, int, dict[int, int]] | None = None  # messages, chunks, start, end, per channel
    chunks: list[tuple[int, int, int, int, dict[int, int], int]] = []  # start/end ns, offset, length, index offsets, index length
    pos = 0
    while pos < len(blob):
        op, length = blob[pos], _U64.unpack_from(blob, pos + 1)[0]
        if pos + 9 + length > len(blob):
            return [f"a summary record at byte {summary_start + pos} runs past the summary"], None
        body = memoryview(blob)[pos + 9:pos + 9 + length]
        if op == OP_STATISTICS:
            count, chunk_count = _U64.unpack_from(body, 0)[0], _U32.unpack_from(body, 22)[0]
            start, end = struct.unpack_from("<QQ", body, 26)
            n = _U32.unpack_from(body, 42)[0]
            stats = (count, chunk_count, start, end,
                     {_U16.unpack_from(body, 46 + k)[0]: _U64.unpack_from(body, 48 + k)[0] for k in range(0, n, 10)})
        elif op == OP_CHUNK_INDEX:
            start, end, offset, chunk_length = struct.unpack_from("<QQQQ", body, 0)
            n = _U32.unpack_from(body, 32)[0]
            offsets = {_U16.unpack_from(body, 36 + k)[0]: _U64.unpack_from(body, 38 + k)[0] for k in range(0, n, 10)}
            chunks.append((start, end, offset, chunk_length, offsets, _U64.unpack_from(body, 36 + n)[0]))
        elif op == OP_METADATA_INDEX:
            offset, meta_length = struct.unpack_from("<QQ", body, 0)
            if offset + meta_length > summary_start or _at(fh, offset, 1) != bytes([OP_METADATA]):
                problems.append(f"the metadata index at byte {summary_start + pos} points at no Metadata record")
        pos += 9 + length

    indexed: dict[int, int] = {}
    for start, end, offset, chunk_length, offsets, index_length in chunks:
        where = f"the chunk index of the chunk at byte {offset}"
        index_end = offset + chunk_length + index_length
        if start > end or index_end > summary_start or _at(fh, offset, 1) != bytes([OP_CHUNK]):
            problems.append(f"{where} gives log times {start}-{end} ns, {chunk_length} + {index_length} bytes")
            continue
        for cid, at in offsets.items():
            head = _at(fh, at, 15) if offset + chunk_length <= at < index_end else b""
            if len(head) < 15 or head[0] != OP_MESSAGE_INDEX or _U16.unpack_from(head, 9)[0] != cid:
                problems.append(f"{where}: no message index of channel {cid} at byte {at}")
                continue
            n = _U32.unpack_from(head, 11)[0]
            if n % 16 or _U64.unpack_from(head, 1)[0] != 6 + n or at + 15 + n > index_end:
                problems.append(f"the message index at byte {at} has a bad length")
                continue
            indexed[cid] = indexed.get(cid, 0) + n // 16
    bounds = (min(c[0] for c in chunks), max(c[1] for c in chunks)) if chunks else None
    if stats is not None:
        count, chunk_count, start, end, per_channel = stats
        if per_channel and sum(per_channel.values()) != count:
            problems.append(f"the statistics count {count} messages but {sum(per_channel.values())} by channel")
        if chunks and chunk_count != len(chunks):
            problems.append(f"the statistics count {chunk_count} chunks, the summary indexes {len(chunks)}")
        if count and bounds is not None and (bounds[0] < start or bounds[1] > end or (
                sum(indexed.values()) == count and bounds != (start, end))):
            problems.append(f"the statistics span log times {start}-{end} ns, the chunk indexes {bounds[0]}-{bounds[1]} ns")
        if chunks and all(c[4] for c in chunks):
            for cid in sorted(set(per_channel) | set(indexed)):
                if per_channel.get(cid, 0) != indexed.get(cid, 0):
                    problems.append(f"channel {cid}: {per_channel.get(cid, 0)} messages in the statistics, "
                                    f"{indexed.get(cid, 0)} in the message indexes")
    return problems, bounds
