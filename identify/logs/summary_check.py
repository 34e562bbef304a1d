"""Cheap consistency checks of an MCAP file's summary section, before trusting it.

The summary (statistics, chunk and message indexes) lets ``identify inspect`` report a log without
decompressing it, but parts of it are covered by no CRC; these checks read only the summary and
the index record headers (no decompression) and say what disagrees.
"""

from __future__ import annotations

import os
import struct
from typing import BinaryIO

from .container import OP_CHUNK, OP_CHUNK_INDEX, OP_MESSAGE_INDEX, OP_METADATA, OP_METADATA_INDEX, OP_STATISTICS, U16, U32, U64
from .summary import (
    ChunkIndex,
    Statistics,
    SummaryDamage,
    SummarySection,
    parse_chunk_index,
    parse_metadata_index,
    parse_statistics,
    read_summary_section,
    summary_records,
)


def check_summary(path: str | os.PathLike[str]) -> tuple[list[str], tuple[int, int] | None]:
    """Cheap checks of a file's summary against itself and the records it points at.

    No chunk is decompressed: summary CRC, statistics vs chunk indexes (counts, time span),
    each channel's count vs its message indexes, where chunk and metadata indexes point.

    Parameters
    ----------
    path : the MCAP file.

    Returns
    -------
    problems : list of str
        What disagrees (empty: consistent, or no summary, or a file that cannot be opened:
        the reader then says what is wrong with it).
    bounds : tuple of int or None
        The log time bounds [ns] of the indexed chunks, which all message index times are
        within (None: no chunk index).
    """
    try:
        fh = open(path, "rb")
    except OSError:
        return [], None  # the reader says what is wrong with the file
    with fh:
        size = os.fstat(fh.fileno()).st_size
        section = read_summary_section(fh, size)
        if section is None:
            return [], None
        if not section.crc_ok:
            return [f"the summary CRC does not match (footer 0x{section.crc:08x})"], None
        try:
            return _summary_problems(fh, section)
        except SummaryDamage as exc:
            return [str(exc)], None
        except struct.error as exc:
            return [f"an unreadable summary record ({exc})"], None


def _at(fh: BinaryIO, offset: int, n: int) -> bytes:
    fh.seek(offset)
    return fh.read(n)


def _summary_problems(fh: BinaryIO, section: SummarySection) -> tuple[list[str], tuple[int, int] | None]:
    problems: list[str] = []
    stats: Statistics | None = None
    chunks: list[ChunkIndex] = []
    summary_start = section.start
    for op, body, at in summary_records(section.blob, summary_start):
        if op == OP_STATISTICS:
            stats = parse_statistics(body)
        elif op == OP_CHUNK_INDEX:
            chunks.append(parse_chunk_index(body))
        elif op == OP_METADATA_INDEX:
            offset, meta_length = parse_metadata_index(body)
            if offset + meta_length > summary_start or _at(fh, offset, 1) != bytes([OP_METADATA]):
                problems.append(f"the metadata index at byte {at} points at no Metadata record")

    indexed: dict[int, int] = {}
    for c in chunks:
        where = f"the chunk index of the chunk at byte {c.offset}"
        index_end = c.offset + c.length + c.message_index_length
        if c.start_ns > c.end_ns or index_end > summary_start or _at(fh, c.offset, 1) != bytes([OP_CHUNK]):
            problems.append(f"{where} gives log times {c.start_ns}-{c.end_ns} ns, {c.length} + {c.message_index_length} bytes")
            continue
        for cid, at in c.message_index_offsets.items():
            head = _at(fh, at, 15) if c.offset + c.length <= at < index_end else b""
            if len(head) < 15 or head[0] != OP_MESSAGE_INDEX or U16.unpack_from(head, 9)[0] != cid:
                problems.append(f"{where}: no message index of channel {cid} at byte {at}")
                continue
            n = U32.unpack_from(head, 11)[0]
            if n % 16 or U64.unpack_from(head, 1)[0] < 6 + n or at + 15 + n > index_end:  # records may grow: trailing bytes are fine
                problems.append(f"the message index at byte {at} has a bad length")
                continue
            indexed[cid] = indexed.get(cid, 0) + n // 16
    bounds = (min(c.start_ns for c in chunks), max(c.end_ns for c in chunks)) if chunks else None
    if stats is not None:
        count, start, end, per_channel = stats.message_count, stats.start_ns, stats.end_ns, stats.channel_counts
        if per_channel and sum(per_channel.values()) != count:
            problems.append(f"the statistics count {count} messages but {sum(per_channel.values())} by channel")
        if chunks and stats.chunk_count != len(chunks):
            problems.append(f"the statistics count {stats.chunk_count} chunks, the summary indexes {len(chunks)}")
        if count and bounds is not None and (bounds[0] < start or bounds[1] > end or (
                sum(indexed.values()) == count and bounds != (start, end))):
            problems.append(f"the statistics span log times {start}-{end} ns, the chunk indexes {bounds[0]}-{bounds[1]} ns")
        if chunks and all(c.message_index_offsets for c in chunks):
            for cid in sorted(set(per_channel) | set(indexed)):
                if per_channel.get(cid, 0) != indexed.get(cid, 0):
                    problems.append(f"channel {cid}: {per_channel.get(cid, 0)} messages in the statistics, "
                                    f"{indexed.get(cid, 0)} in the message indexes")
    return problems, bounds
