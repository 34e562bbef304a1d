"""Every valid MCAP variant inventoried right (issue 11 item 1): files from ``mcap``'s own
Writer over its options, and hand-built edge files (padded records, message indexes with
trailing bytes, private records, schemaless channels, empty files). ``inspect --json``
counts and spans must equal what ``mcap.reader.NonSeekingReader`` sees, and the reader's
messages must equal its iteration byte for byte."""

from __future__ import annotations

import io
import json
from itertools import product

import pytest
from handbuilt import build
from mcap.reader import NonSeekingReader
from mcap.records import Channel as McapChannel
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from servopneu.identify import cli
from servopneu.identify.logs import LogError, inspect_logs
from servopneu.identify.logs.sources import read_source

INDEXES = (IndexType.ALL, IndexType.NONE, IndexType.CHUNK, IndexType.MESSAGE, IndexType.CHUNK | IndexType.MESSAGE)
COMPRESSIONS = (CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD)
MATRIX = list(product((True, False), (True, False), (True, False), (True, False), INDEXES))


def matrix_options(k: int) -> dict:
    chunking, statistics, channels, schemas, index = MATRIX[k]
    # the pairs above in full; compression, CRCs and summary offsets cycle through them
    return dict(use_chunking=chunking, use_statistics=statistics, repeat_channels=channels, repeat_schemas=schemas,
                index_types=index, compression=COMPRESSIONS[k % 3], enable_crcs=bool(k % 2),
                use_summary_offsets=bool((k // 2) % 2), chunk_size=600)


def writer_log(**options) -> bytes:
    """/a (schema A) 60 messages, /b schemaless 30, /c (schema A) none; some log times out of
    order and repeated; an attachment and a metadata record."""
    fh = io.BytesIO()
    w = Writer(fh, **options)
    w.start("matrix", "servopneu tests")
    sid = w.register_schema("A", "jsonschema", b'{"type": "object"}')
    a, b = w.register_channel("/a", "json", sid), w.register_channel("/b", "json", 0)
    w.register_channel("/c", "json", sid)
    for k in range(60):
        t = 5_000_000_000 + k * 1_000_000 - (3_000_000 if k % 17 == 5 else 0)
        w.add_message(a, t, json.dumps({"v": k}).encode(), t + 7, sequence=k)
        if k % 2:
            w.add_message(b, t, json.dumps({"w": -k}).encode(), t, sequence=k)
        if k == 30:
            w.add_attachment(t, t, "note.txt", "text/plain", b"hello")
    w.add_metadata("rig", {"name": "matrix"})
    w.finish()
    return fh.getvalue()


def reference(data: bytes) -> tuple[dict, dict]:
    """mcap's view: channel id -> (topic, schema name or None, schema encoding or None,
    message encoding), and channel id -> [(log time, publish time, data)] in file order."""
    schemas, channels = {}, {}
    for rec in StreamReader(io.BytesIO(data)).records:  # channels without messages too
        if isinstance(rec, McapSchema):
            schemas[rec.id] = rec
        elif isinstance(rec, McapChannel):
            channels[rec.id] = rec
    info = {cid: (c.topic, schemas[c.schema_id].name if c.schema_id else None,
                  schemas[c.schema_id].encoding if c.schema_id else None, c.message_encoding)
            for cid, c in channels.items()}
    messages: dict[int, list] = {}
    for _, channel, m in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages(log_time_order=False):
        messages.setdefault(channel.id, []).append((m.log_time, m.publish_time, m.data))
    return info, messages


def check_against_mcap(tmp_path, data: bytes, name: str, capsys) -> dict:
    path = tmp_path / name
    path.write_bytes(data)
    info, messages = reference(data)
    assert cli.main(["inspect", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "servopneu.inspect/1" and len(doc["logs"]) == 1
    log = doc["logs"][0]
    assert log["path"] == str(path) and log["size"] == len(data) and log["problems"] == []
    assert log["messages"] == sum(len(v) for v in messages.values()), name
    expected = sorted((topic, schema, schema_enc, enc, len(messages.get(cid, [])),
                       min(m[0] for m in messages[cid]) if cid in messages else None,
                       max(m[0] for m in messages[cid]) if cid in messages else None)
                      for cid, (topic, schema, schema_enc, enc) in info.items())
    got = sorted(tuple(t[k] for k in ("topic", "schema", "schema_encoding", "message_encoding", "messages",
                                      "first_log_time", "last_log_time")) for t in log["topics"])
    assert got == expected, name
    scanned = read_source(path)  # message iteration, byte for byte, per channel in file order
    assert not scanned.damage
    ours = {}
    for cid, m in scanned.messages.items():
        pub = scanned.publish_time(cid)
        ours[cid] = [(int(m.log_time[k]), int(pub[k]), scanned.payload(cid, k)) for k in range(len(m))]
    assert ours == messages, name
    return log


@pytest.mark.parametrize("k", range(len(MATRIX)), ids=lambda k: "-".join(
    f"{key}={getattr(v, 'name', v)}" for key, v in matrix_options(k).items() if key != "chunk_size"))
def test_writer_matrix_inventory_equals_mcap(tmp_path, k, capsys):
    check_against_mcap(tmp_path, writer_log(**matrix_options(k)), f"m{k}.mcap", capsys)


MESSAGES = [(1, 10, b'{"v": 1}'), (2, 11, b'{"w": 2}'), (1, 9, b'{"v": 3}'), (1, 12, b'{"v": 4}')]


@pytest.mark.parametrize("options", [dict(), dict(pad=5), dict(index_pad=3), dict(pad=6, index_pad=2),
                                     dict(chunked=False), dict(chunked=False, pad=4), dict(private=False)],
                         ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "plain")
def test_handbuilt_edge_files(tmp_path, options, capsys):
    log = check_against_mcap(tmp_path, build(MESSAGES, **options), "edge.mcap", capsys)
    by_topic = {t["topic"]: t for t in log["topics"]}
    assert by_topic["/b"]["schema"] is None and by_topic["/b"]["messages"] == 1
    assert (by_topic["/a"]["first_log_time"], by_topic["/a"]["last_log_time"]) == (9, 12)
    text = str(inspect_logs(tmp_path / "edge.mcap"))
    assert "inconsistent" not in text and "DAMAGED" not in text
    if options.get("chunked", True):  # statistics + message indexes hold everything
        assert "read from the summary index" in text


def test_padded_records_inside_a_chunk(tmp_path):
    """Schema and Channel records padded inside a chunk (records may grow fields). mcap's own
    Python reader (1.6) loses the chunk's messages here, so the truth is the list written."""
    path = tmp_path / "inner.mcap"
    path.write_bytes(build(MESSAGES, inner_pad=5))
    scanned = read_source(path)
    assert not scanned.damage
    got = sorted((scanned.channels[cid].topic, int(m.log_time[k]), scanned.payload(cid, k))
                 for cid, m in scanned.messages.items() for k in range(len(m)))
    assert got == sorted(({1: "/a", 2: "/b"}[c], t, d) for c, t, d in MESSAGES)


def test_empty_logs(tmp_path, capsys):
    """An MCAP with no channels and no messages is inventoried (0 messages); a 0-byte file is
    a one-line problem."""
    log = check_against_mcap(tmp_path, _empty(),
                             "empty.mcap", capsys)
    assert log["messages"] == 0 and log["topics"] == []
    zero = tmp_path / "zero.mcap"
    zero.write_bytes(b"")
    assert cli.main(["inspect", str(zero), "--json"]) == 2
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["logs"][0]["problems"] == [f"log {zero}: the file is empty (0 bytes); expected an MCAP log"]
    assert captured.err.count("\n") == 1
    with pytest.raises(LogError, match="the file is empty"):
        read_source(zero)


def _empty() -> bytes:
    fh = io.BytesIO()
    w = Writer(fh)
    w.start()
    w.finish()
    return fh.getvalue()
