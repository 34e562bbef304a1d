"""A tiny MCAP writer for edge files the ``mcap`` Writer does not make: padded records
(trailing bytes a reader must ignore: records may grow fields), schemaless channels, private
records, message indexes with trailing bytes (MCAP spec, https://mcap.dev/spec)."""

from __future__ import annotations

import struct
import zlib

MAGIC = b"\x89MCAP0\r\n"


def s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def strmap(d: dict[str, str]) -> bytes:
    body = b"".join(s(k) + s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def record(op: int, body: bytes, pad: int = 0) -> bytes:
    body += b"\x00" * pad
    return struct.pack("<BQ", op, len(body)) + body


def header(pad: int = 0) -> bytes:
    return record(0x01, s("edge") + s("handbuilt"), pad)


def schema(sid: int, name: str, encoding: str, data: bytes, pad: int = 0) -> bytes:
    return record(0x03, struct.pack("<H", sid) + s(name) + s(encoding) + struct.pack("<I", len(data)) + data, pad)


def channel(cid: int, sid: int, topic: str, encoding: str = "json", pad: int = 0) -> bytes:
    return record(0x04, struct.pack("<HH", cid, sid) + s(topic) + s(encoding) + strmap({}), pad)


def message(cid: int, seq: int, log_time: int, publish_time: int, data: bytes) -> bytes:
    return record(0x05, struct.pack("<HIQQ", cid, seq, log_time, publish_time) + data)


def build(messages: list[tuple[int, int, bytes]], *, pad: int = 0, index_pad: int = 0, inner_pad: int = 0,
          chunked: bool = True, private: bool = True) -> bytes:
    """A file with schema 1 ("A", jsonschema) on channel 1 (/a), schemaless channel 2 (/b),
    channel 3 (/c, schema 1, no messages); ``messages``: (channel, log time, data).
    ``pad`` trailing bytes on every top-level record that may grow, ``index_pad`` on message
    indexes, ``inner_pad`` on the schema and channel records inside the chunk."""
    out = bytearray(MAGIC + header(pad))

    def definitions(n: int) -> bytes:
        return schema(1, "A", "jsonschema", b"{}", n) + channel(1, 1, "/a", pad=n) + channel(2, 0, "/b", pad=n) \
            + channel(3, 1, "/c", pad=n)

    defs = definitions(pad)
    if private:
        out += record(0x80, b"private record, skipped by readers")
    recs = b"".join(message(c, k, t, t + 1, d) for k, (c, t, d) in enumerate(messages))
    chunk_index = b""
    stats_counts: dict[int, int] = {}
    for c, _, _ in messages:
        stats_counts[c] = stats_counts.get(c, 0) + 1
    times = [t for _, t, _ in messages]
    if chunked:
        inner = bytearray(definitions(inner_pad))
        offsets: dict[int, list[tuple[int, int]]] = {}
        for k, (c, t, d) in enumerate(messages):
            offsets.setdefault(c, []).append((t, len(inner)))
            inner += message(c, k, t, t + 1, d)
        start, end = min(times), max(times)
        body = struct.pack("<QQQI", start, end, len(inner), zlib.crc32(inner)) + s("") + struct.pack("<Q", len(inner)) \
            + bytes(inner)
        chunk_at = len(out)
        out += record(0x06, body, pad)
        chunk_len = len(out) - chunk_at
        index_at = len(out)
        index_offsets = {}
        for c, entries in offsets.items():
            index_offsets[c] = len(out)
            payload = b"".join(struct.pack("<QQ", t, o) for t, o in entries)
            out += record(0x07, struct.pack("<HI", c, len(payload)) + payload, index_pad)
        offs = b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets.items())
        chunk_index = record(0x08, struct.pack("<QQQQ", start, end, chunk_at, chunk_len) + struct.pack("<I", len(offs))
                             + offs + struct.pack("<Q", len(out) - index_at) + s("") + struct.pack("<QQ", len(body), len(inner)),
                             pad)
    else:
        out += defs + recs
    out += record(0x0F, struct.pack("<I", 0), pad)
    summary_start = len(out)
    counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(stats_counts.items()))
    stats = record(0x0B, struct.pack("<QHIIIIQQ", len(messages), 1, 3, 0, 0, 1 if chunked else 0,
                                     min(times) if times else 0, max(times) if times else 0)
                   + struct.pack("<I", len(counts)) + counts, pad)
    out += defs + stats + chunk_index
    footer = struct.pack("<BQQQ", 0x02, 20, summary_start, 0)
    crc = zlib.crc32(footer, zlib.crc32(bytes(out[summary_start:])))
    out += footer + struct.pack("<I", crc) + MAGIC
    return bytes(out)
