"""A small MCAP file and seeded mutations of it for the reader's fuzz and damage tests (no test here: helpers).

A mutation is a truncation, byte flips, or a length/size field set to an extreme value; the
fields are found by walking the original file's records (top level and inside uncompressed
chunks), so the extremes hit real framing.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Iterator

import numpy as np
from mcap.writer import Writer

from servopneu.identify.logs.container import OP_CHUNK, OP_MESSAGE, U64, parse_chunk_header

EXTREMES = (0, 1, 21, 22, (1 << 31), (1 << 63), (1 << 64) - 1)
#: the small log's topics and values, and the rig file's [signals] for them
TOPICS = {"/x/y": 0.4, "/x/p1": 3.0e5, "/x/p2": 2.5e5, "/x/u": 0.5}
RIG = "".join(f'[signals.{t[3:]}]\ntopic = "{t}"\nfield = "v"\n' for t in TOPICS)


def small_log(**options) -> bytes:
    fh = io.BytesIO()
    writer = Writer(fh, chunk_size=700, **options)
    writer.start("fuzz", "servopneu tests")
    ids = {topic: writer.register_channel(topic, "json", writer.register_schema(topic[3:], "jsonschema", b"{}"))
           for topic in TOPICS}
    for k in range(25):
        for topic, value in TOPICS.items():
            t = 1_000_000_000 + k * 10_000_000
            writer.add_message(ids[topic], t, json.dumps({"v": value * (1 + 0.01 * k)}).encode(), t, sequence=k)
    writer.add_metadata("note", {"k": "v"})
    writer.finish()
    return fh.getvalue()



def length_fields(data: bytes) -> list[tuple[int, int]]:
    """(file offset, value) of every u64 length/size field: record lengths at the top level,
    chunk uncompressed and compressed sizes, record lengths inside uncompressed chunks."""
    out = []
    pos = 8
    while pos + 9 <= len(data):
        op, length = data[pos], U64.unpack_from(data, pos + 1)[0]
        out.append((pos + 1, length))
        if op == OP_CHUNK and pos + 9 + length <= len(data):
            body = data[pos + 9:pos + 9 + length]
            head = parse_chunk_header(body)
            out.append((pos + 9 + 16, head.uncompressed_size))
            out.append((pos + 9 + head.data_offset - 8, head.data_size))
            if head.compression == "":
                inner = pos + 9 + head.data_offset
                q = 0
                while q + 9 <= head.data_size:
                    n = U64.unpack_from(data, inner + q + 1)[0]
                    out.append((inner + q + 1, n))
                    if data[inner + q] == OP_MESSAGE:
                        out.append((inner + q + 1, n))  # messages twice: the case
                    q += 9 + n
        pos += 9 + length
    return out


def mutations(data: bytes, seed: int, count: int) -> Iterator[tuple[str, bytes]]:
    """``count`` seeded mutations of ``data``: (description, mutated bytes)."""
    rng = np.random.default_rng(seed)
    fields = length_fields(data)
    for _ in range(count):
        kind = rng.integers(4)
        if kind == 0:
            cut = int(rng.integers(0, len(data)))
            yield f"truncated at {cut}", data[:cut]
        elif kind == 1:
            out = bytearray(data)
            where = rng.integers(8, len(data), size=int(rng.integers(1, 5)))
            for w in where:
                out[int(w)] ^= 1 << int(rng.integers(8))
            yield f"bits flipped at {sorted(where.tolist())}", bytes(out)
        else:
            at, value = fields[int(rng.integers(len(fields)))]
            choices = EXTREMES + (max(value - 1, 0), value + 1, int(rng.integers(0, 1 << 62)))
            new = int(choices[int(rng.integers(len(choices)))])
            out = bytearray(data)
            struct.pack_into("<Q", out, at, new)
            yield f"u64 at {at}: {value} -> {new}", bytes(out)
