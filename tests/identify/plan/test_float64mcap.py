"""The plan's bulk MCAP writer against ``mcap_ros2``'s per-message writer: the same messages (topic,
log and publish time, sequence, value bit for bit) decoded by ``mcap_ros2``'s decoder, through the
summary and chunk indexes (seeking reader, CRCs checked) and record by record (streaming reader)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from servopneu.identify.plan.float64mcap import FLOAT64_MSGDEF, write_float64_topics

TOPICS = ["/lab/reference", "/lab/reference/v_ref", "/lab/reference/a_ref", "/lab/reference/j_ref"]
#: messages in one 1 MiB chunk: a Float64 Message record is 31 + 12 bytes; a chunk ends with the record that fills it
CHUNK_MESSAGES = -(-2**20 // 43)
CHUNK_SAMPLES = CHUNK_MESSAGES // len(TOPICS)



def _inputs(n, seed):
    rng = np.random.default_rng(seed)
    t = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(0, 2_000_000, n))   # repeated stamps included
    columns = [rng.normal(0.0, 10.0 ** k, n) for k in range(len(TOPICS))]
    columns[0][:3] = [0.0, -0.0, np.finfo(float).tiny]
    return t, columns


def _by_mcap_ros2(path, t, columns):
    with open(path, "wb") as fh:
        writer = Ros2Writer(fh)
        schema = writer.register_msgdef("std_msgs/msg/Float64", FLOAT64_MSGDEF)
        for k, ns in enumerate(t.tolist()):
            for topic, values in zip(TOPICS, columns):
                writer.write_message(topic, schema, {"data": float(values[k])}, log_time=ns, publish_time=ns, sequence=k)
        writer.finish()


def _decoded(reader):
    return [(channel.topic, message.log_time, message.publish_time, message.sequence, decoded.data)
            for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False)]


@pytest.mark.parametrize("n, seed", [(2 * CHUNK_SAMPLES + 17, 1), (5, 2), (CHUNK_SAMPLES, 3)])
def test_bulk_writer_decodes_as_mcap_ros2s_writer(tmp_path, n, seed):
    t, columns = _inputs(n, seed)
    ours, theirs = tmp_path / "bulk.mcap", tmp_path / "mcap_ros2.mcap"
    write_float64_topics(ours, t, TOPICS, columns)
    _by_mcap_ros2(theirs, t, columns)
    with open(theirs, "rb") as fh:
        expected = _decoded(SeekingReader(fh, decoder_factories=[DecoderFactory()]))
    with open(ours, "rb") as fh:
        reader = SeekingReader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        found = _decoded(reader)
        summary = reader.get_summary()
    assert len(found) == len(expected) == n * len(TOPICS)
    assert found == expected
    stats = summary.statistics
    assert stats.message_count == n * len(TOPICS) and stats.chunk_count == len(summary.chunk_indexes) == -(-n * len(TOPICS) // CHUNK_MESSAGES)
    assert sorted(stats.channel_message_counts.values()) == [n] * len(TOPICS)
    assert (stats.message_start_time, stats.message_end_time) == (int(t[0]), int(t[-1]))
    # record by record, as a recorder's stream: the message indexes and every record parse
    with open(ours, "rb") as fh:
        streamed = _decoded(NonSeekingReader(io.BytesIO(fh.read()), validate_crcs=True,
                                             decoder_factories=[DecoderFactory()]))
    assert streamed == expected
    # one topic through the message indexes
    with open(ours, "rb") as fh:
        one = [m.log_time for _, _, m in SeekingReader(fh).iter_messages(topics=[TOPICS[2]])]
    assert one == t.tolist()


def test_bad_columns_are_a_bug_of_the_caller(tmp_path):
    t, columns = _inputs(10, 4)
    with pytest.raises(ValueError, match="one column per distinct topic"):
        write_float64_topics(tmp_path / "x.mcap", t, TOPICS, columns[:3])
    with pytest.raises(ValueError, match="non-decreasing"):
        write_float64_topics(tmp_path / "x.mcap", t[::-1], TOPICS, columns)
    assert not (tmp_path / "x.mcap").exists()
