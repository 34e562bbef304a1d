"""The MCAP reader swallows no bugs (issue 7 item 7): damaged data is a clear LogError (or
salvageable damage), an unsupported compression says so, and anything else propagates (exit 1)."""

from __future__ import annotations

import pytest
from log_fixtures import frame_streams, json_rig_text, rig_toml, write_json_streams
from mcap.writer import CompressionType

from servopneu.identify import LogError, cli, read_logs
from servopneu.identify.logs import chunked, container, summary
from servopneu.identify.logs.compression import COMPRESSIONS, DecompressError, decompress, unsupported_compression
from servopneu.identify.logs.container import parse_chunk_header
from servopneu.identify.logs.summary import read_overview


@pytest.fixture()
def lz4_log(tmp_path, frame):
    """A JSON log in several lz4 chunks, and its rig file."""
    log = write_json_streams(tmp_path / "lz4.mcap", frame_streams(frame), compression=CompressionType.LZ4)
    return log, rig_toml(tmp_path, json_rig_text())


def test_unsupported_compression_is_its_own_error(tmp_path, frame, capsys):
    log = write_json_streams(tmp_path / "z.mcap", frame_streams(frame), compression=CompressionType.ZSTD)
    data = log.read_bytes()
    # same length, so every record stays framed: chunk headers and chunk indexes now say "lzma"
    assert data.count(b"\x04\x00\x00\x00zstd") >= 2
    bad = tmp_path / "lzma.mcap"
    bad.write_bytes(data.replace(b"\x04\x00\x00\x00zstd", b"\x04\x00\x00\x00lzma"))
    rig = rig_toml(tmp_path, json_rig_text())
    expected = "unsupported compression 'lzma' (supported: none, lz4, zstd)"
    for salvage in (False, True):  # not damage: salvaging cannot help
        with pytest.raises(LogError, match=r"log .*lzma\.mcap: the chunk at byte \d+: " + expected.replace("(", r"\(").replace(")", r"\)")):
            read_logs(bad, rig, salvage=salvage)
    assert cli.main(["inspect", str(bad), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "corrupt" not in err


def test_unsupported_compression_message():
    assert COMPRESSIONS == ("", "lz4", "zstd")
    assert unsupported_compression("zstd") is None and unsupported_compression("") is None
    assert unsupported_compression("bz2") == "unsupported compression 'bz2' (supported: none, lz4, zstd)"
    with pytest.raises(ValueError, match="unsupported compression 'bz2'"):
        decompress("bz2", b"x", 1)


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_damaged_compressed_data_is_a_decompress_error(compression):
    with pytest.raises(DecompressError):
        decompress(compression, b"\x00garbage, not a frame" * 4, 80)


def test_corrupt_lz4_chunk_is_damage_not_a_crash(tmp_path, lz4_log):
    log, rig = lz4_log
    chunks = read_overview(log).chunks
    assert len(chunks) >= 3
    data = bytearray(log.read_bytes())
    middle = chunks[1].offset + chunks[1].length // 2
    data[middle:middle + 16] = bytes(b ^ 0x5A for b in data[middle:middle + 16])
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogError, match=rf"chunk at byte {chunks[1].offset} .*is corrupt"):
        read_logs(bad, rig)


def test_a_bug_in_decompression_propagates(monkeypatch, lz4_log, capsys):
    """Not reported as a corrupt chunk: a TypeError in the reader is a bug (exit 1, traceback)."""
    log, rig = lz4_log

    def broken(*args, **kwargs):
        raise TypeError("a bug")

    monkeypatch.setattr(container, "decompress", broken)
    monkeypatch.setattr(chunked, "decompress", broken)  # the chunk-by-chunk reader's
    with pytest.raises(TypeError, match="a bug"):
        read_logs(log, rig)
    assert cli.main(["inspect", str(log), "--rig", str(rig), "--check"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_a_bug_in_the_summary_parser_is_no_silent_full_scan(monkeypatch, lz4_log):
    """A ValueError that is not damage (not SummaryDamage) propagates instead of quietly
    turning into a full scan."""
    log, _ = lz4_log
    assert read_overview(log).source == "summary"

    def broken(body):
        raise ValueError("a bug")

    monkeypatch.setattr(summary, "parse_chunk_index", broken)
    with pytest.raises(ValueError, match="a bug"):
        read_overview(log)


def test_a_damaged_summary_falls_back_to_a_scan(tmp_path, lz4_log):
    """A summary whose last record runs past its section (length field damaged, no CRC) is
    damage: the overview comes from a full scan, with the same message count."""
    log, _ = lz4_log
    good = read_overview(log)
    data = bytearray(log.read_bytes())
    footer = len(data) - 8 - summary.FOOTER_SIZE
    start = int.from_bytes(data[footer + 9:footer + 17], "little")
    data[footer + 25:footer + 29] = b"\x00\x00\x00\x00"  # no summary CRC
    data[start + 1:start + 9] = (len(data)).to_bytes(8, "little")  # first summary record: too long
    bad = tmp_path / "bad-summary.mcap"
    bad.write_bytes(bytes(data))
    overview = read_overview(bad)
    assert overview.source == "scan" and overview.message_count == good.message_count


def test_inspect_names_a_damaged_chunk_behind_a_sound_summary(tmp_path, lz4_log, capsys):
    """The summary is sound but the first chunk's data is not: inspect blames the chunk (one
    line, exit 2; issue 11), not the signals it holds; --salvage reports the rest."""
    log, rig = lz4_log
    first = read_overview(log).chunks[0]
    data = bytearray(log.read_bytes())
    head = parse_chunk_header(memoryview(bytes(data[first.offset + 9:first.offset + first.length])))
    frame_start = first.offset + 9 + head.data_offset  # the lz4 frame's magic number
    data[frame_start:frame_start + 4] = b"\x00\x00\x00\x00"
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert cli.main(["inspect", str(bad), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"chunk at byte {first.offset}" in err and "is corrupt" in err, err
    assert "--salvage" in err
    assert cli.main(["inspect", str(bad), "--rig", str(rig), "--salvage"]) == 0
    out = capsys.readouterr().out
    assert f"DAMAGED: chunk at byte {first.offset}" in out and "UNREADABLE" not in out


def test_absurd_uncompressed_size_blames_the_chunk(tmp_path, frame, capsys):
    """A zstd chunk header claiming 2**62 bytes: no MemoryError, no blame on the signals: the
    chunk, by byte offset, in one line (exit 2)."""
    log = write_json_streams(tmp_path / "z.mcap", frame_streams(frame), compression=CompressionType.ZSTD)
    rig = rig_toml(tmp_path, json_rig_text())
    first = read_overview(log).chunks[0]
    data = bytearray(log.read_bytes())
    data[first.offset + 9 + 16:first.offset + 9 + 24] = (1 << 62).to_bytes(8, "little")
    bad = tmp_path / "absurd.mcap"
    bad.write_bytes(bytes(data))
    assert cli.main(["inspect", str(bad), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"chunk at byte {first.offset}" in err, err
    assert f"expected {1 << 62}" in err
    with pytest.raises(LogError, match=rf"chunk at byte {first.offset} .*expected {1 << 62}"):
        read_logs(bad, rig)


def test_memory_error_while_decompressing_says_so(monkeypatch):
    from servopneu.identify.logs import compression

    def greedy(*_):
        raise MemoryError

    monkeypatch.setattr(compression, "_zstd", greedy)
    with pytest.raises(DecompressError, match=r"claims more memory than is available \(chunk header: 123 bytes"):
        decompress("zstd", b"x", 123)
