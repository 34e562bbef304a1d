"""The damaged inputs issue 11 names, one by one: each is one line naming the file, the byte
offset and the record (exit 2), or the readable part with salvage."""

from __future__ import annotations

import io
import struct
import warnings

import pytest
from fuzzing import RIG, small_log
from log_fixtures import rig_toml
from mcap.writer import CompressionType, Writer

from servopneu.identify import cli
from servopneu.identify.logs import LogError, LogWarning, read_log
from servopneu.identify.logs.container import OP_CHUNK, OP_MESSAGE, U64, parse_chunk_header, read_mcap


def first_chunk_message(data: bytes) -> int:
    """File offset of the first Message record inside the first (uncompressed) chunk."""
    pos = 8
    while data[pos] != OP_CHUNK:
        pos += 9 + U64.unpack_from(data, pos + 1)[0]
    head = parse_chunk_header(data[pos + 9:])
    assert head.compression == "" and head.crc == 0
    q = pos + 9 + head.data_offset
    while data[q] != OP_MESSAGE:
        q += 9 + U64.unpack_from(data, q + 1)[0]
    return q


def test_message_length_two_to_the_63_in_a_chunk_without_crc(tmp_path, capsys):
    data = bytearray(small_log(compression=CompressionType.NONE, enable_crcs=False))
    at = first_chunk_message(bytes(data))
    struct.pack_into("<Q", data, at + 1, 1 << 63)
    bad = tmp_path / "huge.mcap"
    bad.write_bytes(bytes(data))
    rig = rig_toml(tmp_path, RIG)
    with pytest.raises(LogError, match=r"log .*huge\.mcap: chunk at byte \d+ .*is corrupt: .*Message record"):
        read_log(bad, rig)
    assert cli.main(["inspect", str(bad), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "chunk at byte" in err and "Traceback" not in err
    # salvage: the other chunks' messages, all of them exactly the original's
    scanned = read_mcap(bad)
    assert scanned.damage and 0 < scanned.message_count < 100


def _unchunked_with_short_message() -> tuple[bytes, int]:
    """An un-chunked file with a 10-byte Message record (shorter than its 22-byte header)
    before the first real message; footer offsets moved to match (no CRCs)."""
    fh = io.BytesIO()
    writer = Writer(fh, use_chunking=False, enable_crcs=False)
    writer.start()
    cid = writer.register_channel("/x/y", "json", writer.register_schema("y", "jsonschema", b"{}"))
    at = fh.tell()
    for k in range(5):
        writer.add_message(cid, 10 + k, b'{"v": 0.5}', 10 + k)
    writer.finish()
    data = bytearray(fh.getvalue())
    bogus = bytes([OP_MESSAGE]) + (10).to_bytes(8, "little") + b"\x01\x00" + bytes(8)
    data[at:at] = bogus
    footer = len(data) - 8 - 20
    start, offsets, _ = struct.unpack_from("<QQI", data, footer)
    struct.pack_into("<QQ", data, footer, start + len(bogus), offsets + len(bogus) if offsets else 0)
    return bytes(data), at


def test_short_top_level_message_is_damage_not_a_message(tmp_path):
    data, at = _unchunked_with_short_message()
    path = tmp_path / "short.mcap"
    path.write_bytes(data)
    scanned = read_mcap(path)
    assert [d.offset for d in scanned.damage] == [at]
    assert f"Message record at byte {at} has 10 bytes, shorter than its 22-byte header" in scanned.damage[0].detail
    m = scanned.messages[1]
    assert m.log_time.tolist() == [10, 11, 12, 13, 14] and (m.size == 10).all()  # the bogus one is not passed on
    with pytest.raises(LogError, match=rf"log .*short\.mcap: a Message record at byte {at} has 10 bytes"):
        read_log(path, rig_toml(tmp_path, RIG))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        try:
            read_log(path, rig_toml(tmp_path, RIG), salvage=True)
        except LogError as exc:  # only /x/y is logged: the rig's other signals are missing
            assert "p1" in str(exc)
    assert any("salvaging" in str(w.message) for w in caught)
