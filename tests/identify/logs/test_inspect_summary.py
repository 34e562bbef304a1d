"""``identify inspect`` never reports from a damaged summary index: a summary that
contradicts itself is replaced by a full scan (or the log is refused, exit 2, one line)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import pytest
from log_fixtures import frame_streams, json_rig_text, rig_toml, write_json_streams

from servopneu.identify import cli
from servopneu.identify.logs import inspection as inspect_module
from servopneu.identify.logs.inspection import inspect_log
from servopneu.identify.logs.summary_check import check_summary

_FOOTER = 1 + 8 + 20


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records up to the footer."""
    out, pos = [], 8
    while pos < len(data) - 8:
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        out.append((pos, op, length))
        if op == 0x02:
            break
        pos += 9 + length
    return out


def flipped(data: bytes, offset: int, n: int = 64) -> bytes:
    out = bytearray(data)
    out[offset:offset + n] = bytes(b ^ 0xFF for b in out[offset:offset + n])
    return bytes(out)


def without_summary_crc(data: bytes) -> bytes:
    out = bytearray(data)
    struct.pack_into("<I", out, len(out) - 8 - 4, 0)
    return bytes(out)


def run(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return status, out, err


def numbers(report: str) -> list[str]:
    """The counted lines: messages/topics/span and the topic table."""
    lines = report.splitlines()
    head = lines[1].split(" (")[0]
    return [head] + [line for line in lines if line.startswith("  /x/")]


@pytest.fixture(scope="module")
def intact(tmp_path_factory, frame) -> tuple[Path, Path, str]:
    tmp = tmp_path_factory.mktemp("summary")
    log = write_json_streams(tmp / "ok.mcap", frame_streams(frame), chunk_size=32 * 1024)
    rig = rig_toml(tmp, json_rig_text())
    return log, rig, inspect_log(log, rig)


def test_intact_file_is_read_from_the_summary_unchanged(intact, workbench_log, ros2_log, monkeypatch):
    log, rig, report = intact
    assert "read from the summary index" in report and not report.problems
    for path in (log, workbench_log, ros2_log[0]):
        assert check_summary(path)[0] == []
    # the same report as without the checks
    monkeypatch.setattr(inspect_module, "check_summary", lambda *a, **k: ([], None))
    assert inspect_log(log, rig) == report


def test_damaged_message_index_times_fall_back_to_a_full_scan(capsys, tmp_path, intact):
    """Index log times with 64 bytes flipped (after the last chunk, not covered by any CRC):
    the report said a span of ~1e10 s and rates of ~1e-6 Hz."""
    log, rig, report = intact
    data = log.read_bytes()
    index = [pos for pos, op, _ in records(data) if op == 0x07][-1]
    bad = tmp_path / "bad-index.mcap"
    bad.write_bytes(flipped(data, index + 15 + 16 * 10))
    status, out, err = run(capsys, "inspect", bad, "--rig", rig)
    assert status == 0 and err == "", err
    assert "summary index inconsistent: " in out and "; read by a full scan)" in out
    assert "outside the chunks'" in out and "e+0" not in out and "e-0" not in out
    assert numbers(out) == numbers(report)
    status, out, _ = run(capsys, "inspect", bad, "--rig", rig, "--check")
    assert status == 0 and "check: ok: 3000 rows" in out  # the chunks are intact: their CRCs say so


def test_damaged_statistics_without_summary_crc(capsys, tmp_path, intact):
    """Without a summary CRC the statistics are checked against the chunk indexes."""
    log, rig, report = intact
    data = without_summary_crc(log.read_bytes())
    stats = next(pos for pos, op, _ in records(data) if op == 0x0B)
    for name, start, n in [("span", stats + 9 + 26, 16), ("counts", stats + 9 + 46, 30)]:
        bad = tmp_path / f"bad-{name}.mcap"
        bad.write_bytes(flipped(data, start, n))
        assert check_summary(bad)[0], name
        status, out, err = run(capsys, "inspect", bad, "--rig", rig)
        assert status == 0 and err == "", err
        assert "summary index inconsistent: the statistics " in out and "read by a full scan" in out
        assert numbers(out) == numbers(report)


def test_summary_crc_is_checked(tmp_path, intact):
    log, _, _ = intact
    data = log.read_bytes()
    start = struct.unpack_from("<Q", data, len(data) - 8 - _FOOTER + 9)[0]
    crc = zlib.crc32(data[start:len(data) - 8 - 4])  # the summary and the footer up to its CRC field
    assert struct.unpack_from("<I", data, len(data) - 8 - 4)[0] == crc
    bad = tmp_path / "bad-crc.mcap"
    bad.write_bytes(flipped(data, start + 100, 1))
    assert check_summary(bad) == ([f"the summary CRC does not match (footer 0x{crc:08x})"], None)


@pytest.mark.parametrize("crc", [True, False], ids=["summary-crc", "no-summary-crc"])
def test_any_64_bytes_flipped_in_the_index_region(capsys, tmp_path, intact, crc):
    """Anywhere from the last chunk's message indexes to the footer: correct numbers, or
    exit status 2 with one line naming the file; never numbers read from the damage."""
    log, rig, report = intact
    data = log.read_bytes() if crc else without_summary_crc(log.read_bytes())
    recs = records(data)
    last_chunk = max(pos for pos, op, _ in recs if op == 0x06)
    begin, end = next(pos for pos, op, _ in recs if pos > last_chunk), len(data) - 8 - 4 - 64
    bad = tmp_path / "bad.mcap"
    outcomes = set()
    for offset in range(begin, end, max(1, (end - begin) // 40)):
        bad.write_bytes(flipped(data, offset))
        status, out, err = run(capsys, "inspect", bad, "--rig", rig)
        if status == 2:
            assert err.count("\n") == 1 and str(bad) in err and "Traceback" not in err, (offset, err)
            outcomes.add("refused")
        else:
            assert status == 0 and numbers(out) == numbers(report), (offset, out)
            outcomes.add("summary" if "read from the summary index" in out else "scan")
    assert "scan" in outcomes
