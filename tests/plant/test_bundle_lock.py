"""Two writers, one bundle, nothing lost; every byte outside the written section kept.

Without a lock, two ``-o`` writes finishing together lost a section: 15 of 15 tries when both created
the bundle, 25 of 80 writes reverted on an existing one. Here processes race for real (multiprocessing,
started together at a barrier), and the files written are compared byte for byte.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from pathlib import Path

import pytest

from servopneu.plant import Bundle, LuGre, write_bundle_section
from servopneu.plant.bundle_section import lock_path, top_level_spans

PAPER = Bundle.paper()
RIG, VALVE, FRICTION = PAPER.rig, PAPER.valve, PAPER.friction


def _friction(k: int) -> LuGre:
    return LuGre(sigma0=4000.0 + k, sigma1=80.0, sigma2=70.0, Fc=30.0, Fs=36.0, vs=0.015)


def _writer(path: str, section: str, tag: str, writes: int, barrier, out) -> None:
    """Write ``section`` ``writes`` times (source "TAG k"); after each, read the file back and report
    what it holds: (own source, the other section's source or None)."""
    other = "friction" if section == "valve" else "valve"
    seen = []
    barrier.wait()
    for k in range(writes):
        value = VALVE if section == "valve" else _friction(k)
        write_bundle_section(path, section, value, rig=RIG, source=f"{tag} {k}")
        sections = json.loads(Path(path).read_text(encoding="utf-8"))["provenance"]["sections"]
        seen.append((sections[section]["source"], sections.get(other, {}).get("source")))
    out.put((tag, seen))


def _context():
    # fork starts a writer in milliseconds; spawn (imports the package afresh) where there is no fork
    return multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")


def _race(path: Path, writes: int) -> dict[str, list]:
    ctx = _context()
    barrier, out = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_writer, args=(str(path), section, tag, writes, barrier, out))
             for section, tag in (("valve", "V"), ("friction", "F"))]
    for p in procs:
        p.start()
    results = dict(out.get(timeout=300) for _ in procs)
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    return results


def _counter(source: str | None) -> int:
    return -1 if source is None else int(source.split()[1])


@pytest.mark.parametrize("attempt", range(3))
def test_two_processes_creating_the_bundle_both_land(tmp_path, attempt):
    path = tmp_path / "b.json"
    _race(path, 1)
    bundle = Bundle.load(path)
    assert bundle.valve == VALVE and bundle.friction == _friction(0)
    assert {s["source"] for s in bundle.provenance["sections"].values()} == {"V 0", "F 0"}


def test_eighty_writes_on_an_existing_bundle_lose_nothing(tmp_path):
    """40 valve and 40 friction writes interleaved: each writer finds its own write in the file right
    after it, never sees the other's section go back to an older write, and the file ends with both
    last writes."""
    path = tmp_path / "b.json"
    write_bundle_section(path, "valve", VALVE, rig=RIG, source="V -1")
    results = _race(path, 40)
    for tag, seen in results.items():
        assert [own for own, _ in seen] == [f"{tag} {k}" for k in range(40)], tag
        others = [_counter(o) for _, o in seen]
        assert others == sorted(others), f"{tag} saw the other section revert: {others}"
    sections = Bundle.load(path).provenance["sections"]
    assert (sections["valve"]["source"], sections["friction"]["source"]) == ("V 39", "F 39")
    assert Bundle.load(path).friction == _friction(39)
    assert sorted(p.name for p in tmp_path.iterdir()) == [lock_path(path).name, "b.json"]


def test_a_held_lock_makes_the_write_wait_and_then_fail_cleanly(tmp_path, monkeypatch):
    from filelock import FileLock

    import servopneu.plant.bundle_section as module

    path = write_bundle_section(tmp_path / "b.json", "valve", VALVE, rig=RIG)
    before = path.read_bytes()
    monkeypatch.setattr(module, "LOCK_TIMEOUT", 0.2)
    ctx = _context()
    with FileLock(lock_path(path)):
        # another process: the lock is per process (a second FileLock in this one would re-enter)
        proc = ctx.Process(target=_write_with_short_timeout, args=(str(path),))
        proc.start()
        proc.join(timeout=120)
    assert proc.exitcode == 3
    assert path.read_bytes() == before


def _write_with_short_timeout(path: str) -> None:
    import servopneu.plant.bundle_section as module
    from servopneu.plant import BundleError

    module.LOCK_TIMEOUT = 0.2
    try:
        write_bundle_section(path, "friction", FRICTION, rig=RIG)
    except BundleError as exc:
        os._exit(3 if "another command has been writing this bundle" in str(exc) else 4)
    os._exit(0)


# ---------------------------------------------------------------------------------------------
# every byte outside the written section


def test_a_crlf_bundle_stays_crlf_and_only_its_section_changes(tmp_path):
    path = tmp_path / "b.json"
    write_bundle_section(path, "valve", VALVE, rig=RIG, source="identify valve")
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    before = path.read_bytes()
    write_bundle_section(path, "friction", FRICTION, rig=RIG, source="identify friction")
    after = path.read_bytes()
    assert b"\r\n" in after and after.count(b"\n") == after.count(b"\r\n")   # no bare LF
    # valve, rig, format and the valve's provenance entry: the same bytes
    old, new = before.decode(), after.decode()
    for key in ("format", "rig", "valve"):
        assert new[slice(*top_level_spans(new)[key])] == old[slice(*top_level_spans(old)[key])]
    assert new.startswith(old[:top_level_spans(old)["valve"][1]])
    data = json.loads(new)
    assert data["provenance"]["sections"]["valve"] == json.loads(old)["provenance"]["sections"]["valve"]
    assert Bundle.load(path).friction == FRICTION
    # and replacing friction again changes only the friction value and its provenance entry's text
    write_bundle_section(path, "friction", _friction(7), rig=RIG, source="again")
    third = path.read_bytes().decode()
    assert third.count("\n") == third.count("\r\n")
    assert new[:top_level_spans(new)["friction"][0]] == third[:top_level_spans(third)["friction"][0]]


HAND_MADE = """{
    "format": "servopneu.bundle/1",
    "rig": RIG,
    "friction": FRICTION,
    "provenance": {
        "created": "2026-01-05T09:00:00+00:00",   "software": "servopneu 0.1",
        "sections": {
            "friction": {"created": "2026-01-05T09:00:00+00:00", "software": "servopneu 0.1",
                         "source": "identify friction",
                         "logs": [{"path": "/data/Prüfstand/läufe/µ-run 1.mcap", "sha256": "%s"}]}
        }
    }
}
"""


def _hand_made() -> str:
    data = PAPER.to_dict()
    return (HAND_MADE.replace("RIG", json.dumps(data["rig"], indent=8))
            .replace("FRICTION", json.dumps(data["friction"])) % ("0" * 64))


def test_other_provenance_is_not_reserialised_and_non_ascii_paths_stay(tmp_path):
    """A hand-formatted bundle (4-space indent, a compact friction section, two provenance keys on one
    line, non-ASCII log paths): writing the valve inserts its section and its provenance entry and
    leaves every other byte; the new text is indented as the file is and keeps non-ASCII as it is."""
    text = _hand_made()
    path = tmp_path / "b.json"
    path.write_bytes(text.encode("utf-8"))
    Bundle.load(path)
    log = tmp_path / "Ventil-Kennlinie ä.mcap"
    log.write_bytes(b"x")
    write_bundle_section(path, "valve", VALVE, rig=RIG, logs=[log], source="identify valve")
    after = path.read_bytes().decode("utf-8")
    assert "Prüfstand/läufe/µ-run 1.mcap" in after and str(log) in after and "\\u" not in after
    # what was inserted: the valve member and the valve provenance entry; the rest is the old text
    decoder = json.JSONDecoder()
    valve_start = after.index(',\n    "valve": ')
    valve_end = decoder.raw_decode(after, valve_start + len(',\n    "valve": '))[1]
    entry_start = after.index(',\n            "valve": ')
    entry_end = decoder.raw_decode(after, entry_start + len(',\n            "valve": '))[1]
    assert after[:valve_start] + after[valve_end:entry_start] + after[entry_end:] == text
    data = json.loads(after)
    assert list(data) == ["format", "rig", "valve", "friction", "provenance"]
    assert data["provenance"]["sections"]["valve"]["logs"][0]["path"] == str(log)
    assert after[valve_start:valve_end].splitlines()[2].startswith('        "')   # indented as the file
    assert Bundle.load(path).valve == VALVE


def test_a_one_line_bundle_gets_a_one_line_edit(tmp_path):
    path = tmp_path / "b.json"
    path.write_text(json.dumps(Bundle(RIG, friction=FRICTION).to_dict(), ensure_ascii=False), encoding="utf-8")
    write_bundle_section(path, "valve", VALVE, rig=RIG)
    after = path.read_text(encoding="utf-8")
    assert "\n" not in after
    assert Bundle.load(path).valve == VALVE and Bundle.load(path).friction == FRICTION


def test_a_new_bundle_keeps_non_ascii_paths_unescaped(tmp_path):
    log = tmp_path / "mesures été.mcap"
    log.write_bytes(b"x")
    path = write_bundle_section(tmp_path / "b.json", "valve", VALVE, rig=RIG, logs=[log])
    text = path.read_text(encoding="utf-8")
    assert "mesures été.mcap" in text and "\\u00e9" not in text
