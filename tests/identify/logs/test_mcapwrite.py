"""The bulk MCAP writer against the ``mcap`` library's own ``Writer``: the same records (messages with
channel, log and publish time, sequence and payload; schemas, channels, metadata, statistics) read back
by ``mcap``'s seeking reader through the summary and chunk indexes (CRCs checked) and by its streaming
reader record by record, for payloads of one size per channel and of any size, several chunks, and
each compression."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from servopneu.identify.logs.mcapwrite import Messages, write_mcap

SCHEMAS = [Schema(id=1, name="a", encoding="jsonschema", data=b"{}"), Schema(id=2, name="b", encoding="x", data=b"b")]
CHANNELS = [Channel(id=1, topic="/one", message_encoding="json", schema_id=1, metadata={}),
            Channel(id=2, topic="/two", message_encoding="cdr", schema_id=2, metadata={"k": "v"}),
            Channel(id=5, topic="/five", message_encoding="cdr", schema_id=2, metadata={})]
METADATA = [("first", {"x": "1", "y": "zwei"}), ("second", {})]
MCAP_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def _messages(n: int, seed: int) -> tuple[np.ndarray, list[bytes], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    channel = rng.choice([1, 2, 5], n)
    payloads = [rng.bytes(int(k)) for k in rng.integers(0, 90, n)]     # empty payloads included
    log_time = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(0, 3, n))  # repeated times included
    return channel, payloads, log_time, rng.integers(0, 2**32, n)


def _by_mcap(path, channel, payloads, log_time, sequence, compression, chunk_size):
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=chunk_size, compression=MCAP_COMPRESSION[compression])
        writer.start(profile="p", library="l")
        for s in SCHEMAS:
            writer.register_schema(s.name, s.encoding, s.data)
        ids = {c.id: writer.register_channel(c.topic, c.message_encoding, c.schema_id, c.metadata) for c in CHANNELS}
        for c, p, t, q in zip(channel.tolist(), payloads, log_time.tolist(), sequence.tolist()):
            writer.add_message(ids[c], t, p, t, sequence=q)
        for name, values in METADATA:
            writer.add_metadata(name, values)
        writer.finish()


def _read(reader) -> tuple[list, list, tuple]:
    messages = [(c.topic, c.message_encoding, c.metadata, s.name if s else None, m.log_time, m.publish_time,
                 m.sequence, m.data) for s, c, m in reader.iter_messages(log_time_order=False)]
    metadata = [(m.name, m.metadata) for m in reader.iter_metadata()] if hasattr(reader, "iter_metadata") else []
    stats = reader.get_summary().statistics if hasattr(reader, "get_summary") else None
    counts = (stats.message_count, stats.metadata_count, stats.message_start_time, stats.message_end_time,
              sorted(stats.channel_message_counts.values())) if stats else ()
    return messages, metadata, counts


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("n, chunk_size, seed", [(3000, 4096, 1), (1, 1024, 2), (400, 1 << 20, 3)])
def test_bulk_writer_reads_back_as_mcaps_writer(tmp_path, compression, n, chunk_size, seed):
    channel, payloads, log_time, sequence = _messages(n, seed)
    ours, theirs = tmp_path / "bulk.mcap", tmp_path / "mcap.mcap"
    write_mcap(ours, Messages.from_payloads(channel, payloads, log_time, sequence), schemas=SCHEMAS, channels=CHANNELS,
               profile="p", library="l", metadata=METADATA, compression=compression, chunk_size=chunk_size)
    _by_mcap(theirs, channel, payloads, log_time, sequence, compression, chunk_size)
    with open(theirs, "rb") as fh:
        expected = _read(SeekingReader(fh))
    with open(ours, "rb") as fh:
        reader = SeekingReader(fh, validate_crcs=True)
        found = _read(reader)
        chunks = reader.get_summary().chunk_indexes
    assert found == expected and len(found[0]) == n
    # chunks of about chunk_size: each ends with the record that fills it (records here are < 121 bytes)
    total = sum(31 + len(p) for p in payloads)
    assert sum(c.uncompressed_size for c in chunks) == total and len(chunks) >= total // (chunk_size + 121) + 1
    assert all(c.uncompressed_size < chunk_size + 121 for c in chunks)
    assert all(c.compression == ("" if compression == "none" else compression) for c in chunks)
    with open(ours, "rb") as fh:     # record by record: every record parses, CRCs hold
        streamed = [(c.topic, m.log_time, m.sequence, m.data)
                    for _, c, m in NonSeekingReader(io.BytesIO(fh.read()), validate_crcs=True).iter_messages()]
    assert streamed == [(e[0], e[4], e[6], e[7]) for e in expected[0]]
    with open(ours, "rb") as fh:     # one topic through the message indexes
        one = [m.data for _, _, m in SeekingReader(fh).iter_messages(topics=["/two"], log_time_order=False)]
    assert one == [p for c, p in zip(channel.tolist(), payloads) if c == 2]


def test_fixed_layout_blocks_are_the_rows_asked_for():
    blocks = [np.arange(6, dtype=np.uint8).reshape(2, 3), np.full((3, 1), 9, np.uint8)]
    m = Messages.from_blocks([4, 7], blocks, which=[1, 0, 1, 0], row=[2, 1, 0, 0], log_time=[5, 6, 6, 8])
    assert m.channel.tolist() == [7, 4, 7, 4] and m.sequence.tolist() == [2, 1, 0, 0]
    assert [m.payload[a:b].tolist() for a, b in zip(m.offsets[:-1], m.offsets[1:])] == [[9], [3, 4, 5], [9], [0, 1, 2]]


def test_bad_input_is_a_bug_of_the_caller(tmp_path):
    channel, payloads, log_time, sequence = _messages(4, 5)
    messages = Messages.from_payloads(channel, payloads, log_time, sequence)
    with pytest.raises(ValueError, match="every message's channel"):
        write_mcap(tmp_path / "x.mcap", messages, schemas=SCHEMAS, channels=CHANNELS[:1])
    with pytest.raises(ValueError, match="compression"):
        write_mcap(tmp_path / "x.mcap", messages, schemas=SCHEMAS, channels=CHANNELS, compression="gzip")
    with pytest.raises(ValueError, match="one more payload offset"):
        Messages(channel, log_time, log_time, sequence, messages.payload, messages.offsets[:-1])
    assert not (tmp_path / "x.mcap").exists()


def test_pieces_read_back_as_one_write(tmp_path):
    """A generator of pieces (each chunked on its own, memory one piece) gives the messages of one write."""
    channel, payloads, log_time, sequence = _messages(900, 6)
    whole = tmp_path / "whole.mcap"
    write_mcap(whole, Messages.from_payloads(channel, payloads, log_time, sequence), schemas=SCHEMAS,
               channels=CHANNELS, chunk_size=2048)
    cuts = [0, 1, 300, 301, 900]
    pieces = (Messages.from_payloads(channel[a:b], payloads[a:b], log_time[a:b], sequence[a:b])
              for a, b in zip(cuts[:-1], cuts[1:]))
    split = write_mcap(tmp_path / "pieces.mcap", pieces, schemas=SCHEMAS, channels=CHANNELS, chunk_size=2048)
    with open(whole, "rb") as a, open(split, "rb") as b:
        assert _read(SeekingReader(b, validate_crcs=True)) == _read(SeekingReader(a))
