"""Partial bundles and the one-section write (issue 7, item 2; docs/reference/bundle.md and ``-o B``).

* a bundle needs its ``rig``; ``valve`` and ``friction`` are each optional, absent keys in JSON;
* what needs a missing section fails with one line naming it and the command that makes it;
* ``write_bundle_section`` creates a bundle or replaces only its own section (and provenance
  entry), the rest byte-for-byte the same; a rig that disagrees is an error and the file stays.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import servopneu.plant.bundle_section as bundle_section_module
from servopneu.plant import (
    Bundle,
    BundleError,
    InputError,
    ISO6358Valve,
    LuGre,
    MissingSectionError,
    sha256_file,
    simulate,
    simulate_mechanics,
    write_bundle_section,
)
from servopneu.plant.bundle_section import top_level_spans

PAPER = Bundle.paper()
RIG, VALVE, FRICTION = PAPER.rig, PAPER.valve, PAPER.friction
OTHER_FRICTION = LuGre(sigma0=4000.0, sigma1=80.0, sigma2=70.0, Fc=30.0, Fs=36.0, vs=0.015,
                       stderr={"sigma0": 50.0})


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _section_text(path: Path, key: str) -> str:
    text = path.read_text(encoding="utf-8")
    start, end = top_level_spans(text)[key]
    return text[start:end]


# ---------------------------------------------------------------------------------------------
# partial bundles


@pytest.mark.parametrize("section", ["valve", "friction"])
def test_partial_bundle_round_trip(tmp_path, section):
    bundle = Bundle(RIG, **{section: getattr(PAPER, section)}, provenance={"created": "2026-01-01T00:00:00+00:00"})
    path = bundle.save(tmp_path / "b.json")
    data = json.loads(path.read_text(encoding="utf-8"))
    missing = "friction" if section == "valve" else "valve"
    assert missing not in data  # absent, not null
    assert list(data) == ["format", "rig", section, "provenance"]
    loaded = Bundle.load(path)
    assert loaded == bundle and getattr(loaded, missing) is None
    assert loaded.to_dict() == data
    assert Bundle.from_dict(bundle.to_dict()) == bundle
    assert loaded.save(tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_rig_only_bundle_loads_but_a_bundle_without_rig_does_not(tmp_path):
    assert Bundle.from_dict({"format": "servopneu.bundle/1", "rig": RIG.to_dict()}) == Bundle(RIG)
    with pytest.raises(BundleError, match=r"^bundle: rig: missing key 'piston_area'"):
        Bundle.from_dict({"format": "servopneu.bundle/1", "rig": {}})
    with pytest.raises(BundleError, match=r"^bundle: rig: missing section"):
        Bundle.from_dict({"format": "servopneu.bundle/1", "valve": VALVE.to_dict()})


def test_valve_conditions_checked_only_with_a_valve():
    rig = RIG.replace(atmospheric_pressure=9.5e4)
    assert Bundle(rig, friction=FRICTION).valve is None  # no valve: nothing to disagree with
    with pytest.raises(BundleError, match=r"valve\.conditions\.atmospheric_pressure: expected the rig's"):
        Bundle(rig, VALVE)
    # the supply the map was characterised at is the valve section's own condition
    assert Bundle(RIG.replace(supply_pressure=8.0e5), VALVE).valve.supply_pressure == VALVE.supply_pressure


def test_require_names_the_section_and_the_command():
    rig_valve = Bundle(RIG, VALVE)
    assert rig_valve.require("valve", "simulate") is VALVE
    with pytest.raises(MissingSectionError) as info:
        rig_valve.require("friction", "simulate")
    assert str(info.value) == ("bundle has no 'friction' section (needed to simulate); "
                               "make it with 'identify friction LOGS... -o BUNDLE'")
    assert isinstance(info.value, InputError)  # exit 2 in the command
    with pytest.raises(MissingSectionError, match=r"no 'valve' section \(needed to validate\); "
                                                  r"make it with 'identify valve LOGS\.\.\. -o BUNDLE'"):
        Bundle(RIG, friction=FRICTION).require("valve", "validate")
    with pytest.raises(ValueError, match="section: expected one of"):
        PAPER.require("rig", "x")


def test_simulate_on_a_rig_valve_bundle_says_friction_is_missing_and_how_to_make_it(tmp_path):
    path = Bundle(RIG, VALVE).save(tmp_path / "rv.json")
    bundle = Bundle.load(path)
    with pytest.raises(MissingSectionError, match=r"^bundle has no 'friction' section \(needed to simulate\); "
                                                  r"make it with 'identify friction LOGS\.\.\. -o BUNDLE'$"):
        simulate(bundle, np.zeros(10))
    with pytest.raises(MissingSectionError, match="no 'valve' section"):
        simulate(Bundle(RIG, friction=FRICTION), np.zeros(10))
    with pytest.raises(InputError, match="identify friction"):
        simulate_mechanics(bundle.friction, 2.9, np.zeros(11), 0.01)


# ---------------------------------------------------------------------------------------------
# write_bundle_section


def test_create_writes_rig_and_the_section_with_provenance(tmp_path):
    log = tmp_path / "run1.mcap"
    log.write_bytes(b"not really an mcap, but hashed all the same")
    path = write_bundle_section(tmp_path / "new" / "b.json", "valve", VALVE, rig=RIG, logs=[log],
                                source="identify valve")
    data = json.loads(path.read_text(encoding="utf-8"))
    assert list(data) == ["format", "rig", "valve", "provenance"]
    entry = data["provenance"]["sections"]["valve"]
    assert entry["source"] == "identify valve" and entry["created"] and entry["software"].startswith("servopneu")
    assert entry["logs"] == [{"path": str(log), "sha256": sha256_file(log)}]
    assert sha256_file(log) == hashlib.sha256(log.read_bytes()).hexdigest()
    loaded = Bundle.load(path)
    assert loaded == Bundle(RIG, VALVE) and loaded.friction is None
    assert sorted(p.name for p in path.parent.iterdir()) == [".b.json.lock", "b.json"]  # no temporary left


def test_replace_valve_in_full_bundle_leaves_friction_and_rig_byte_identical(tmp_path):
    path = PAPER.save(tmp_path / "b.json")
    before = path.read_text(encoding="utf-8")
    iso = ISO6358Valve.paper()
    write_bundle_section(path, "valve", iso, rig=RIG, logs=[{"path": "a.mcap", "sha256": "a" * 64}],
                         source="identify valve")
    after = path.read_text(encoding="utf-8")
    for key in ("format", "rig", "friction"):
        assert _section_text(path, key) == before[slice(*top_level_spans(before)[key])]
    # the text before the valve value (format, rig) is the same prefix, byte for byte
    v0 = top_level_spans(before)["valve"][0]
    assert after[:v0] == before[:v0]
    loaded = Bundle.load(path)
    assert loaded.valve == iso and loaded.friction == FRICTION
    prov = loaded.provenance
    # the old top-level provenance is kept; the section's entry is added
    assert (prov["source"], prov["created"]) == (PAPER.provenance["source"], json.loads(before)["provenance"]["created"])
    assert prov["sections"]["valve"]["logs"] == [{"path": "a.mcap", "sha256": "a" * 64}]
    # the layout is still the one save() writes
    assert after == json.dumps(json.loads(after), indent=2) + "\n"


def test_writing_friction_into_rig_valve_bundle_leaves_valve_byte_identical(tmp_path):
    path = write_bundle_section(tmp_path / "b.json", "valve", VALVE, rig=RIG, source="identify valve")
    before = path.read_text(encoding="utf-8")
    valve_text = _section_text(path, "valve")
    write_bundle_section(path, "friction", OTHER_FRICTION, rig=RIG, source="identify friction")
    after = path.read_text(encoding="utf-8")
    assert _section_text(path, "valve") == valve_text
    assert _section_text(path, "rig") == before[slice(*top_level_spans(before)["rig"])]
    end_valve = top_level_spans(before)["valve"][1]
    assert after[:end_valve] == before[:end_valve]  # everything up to the valve's end unchanged
    data = json.loads(after)
    assert list(data) == ["format", "rig", "valve", "friction", "provenance"]
    assert set(data["provenance"]["sections"]) == {"valve", "friction"}
    assert data["provenance"]["sections"]["valve"] == json.loads(before)["provenance"]["sections"]["valve"]
    loaded = Bundle.load(path)
    assert loaded.friction == OTHER_FRICTION and loaded.friction.stderr == {"sigma0": 50.0}
    # and replacing friction again keeps the valve section still
    write_bundle_section(path, "friction", FRICTION, rig=RIG)
    assert _section_text(path, "valve") == valve_text


def test_untouched_sections_stay_byte_identical_in_a_hand_formatted_file(tmp_path):
    """Byte identity does not depend on the file being in save()'s layout: the edit is a splice."""
    data = PAPER.to_dict()
    compact = ('{"format":"servopneu.bundle/1",  "rig" : ' + json.dumps(data["rig"]) + ',\n"valve":'
               + json.dumps(data["valve"], indent=4) + ', "friction": ' + json.dumps(data["friction"])
               + ', "provenance": {"created": "2020-01-01T00:00:00+00:00"}}\n')
    path = tmp_path / "b.json"
    path.write_text(compact, encoding="utf-8")
    write_bundle_section(path, "friction", OTHER_FRICTION, rig=RIG)
    after = path.read_text(encoding="utf-8")
    end_valve = top_level_spans(compact)["valve"][1]
    assert after[:end_valve] == compact[:end_valve]
    assert Bundle.load(path).friction == OTHER_FRICTION


def test_rig_mismatch_is_an_error_and_the_file_is_unchanged(tmp_path):
    path = PAPER.save(tmp_path / "b.json")
    digest = _sha(path)
    other = RIG.replace(moving_mass=3.5, stroke=0.5)
    with pytest.raises(BundleError) as info:
        write_bundle_section(path, "friction", OTHER_FRICTION, rig=other)
    message = str(info.value)
    assert message.startswith(f"{path}: rig.stroke: ")  # the first differing key, in field order
    assert "1.0" in message and "0.5" in message and "\n" not in message
    assert _sha(path) == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == [".b.json.lock", "b.json"]


@pytest.mark.parametrize("text, expected", [
    ('{"format": "servopneu.bundle/1", "rig": {"stroke": -1}}', "rig.stroke: expected a positive finite number"),
    ('{"format": "servopneu.bundle/1", "rig": {}, ', "not valid JSON at line 1"),
    ('{"format": "servopneu.bundle/2", "rig": {}}', "format: expected"),
    ("[]", "expected a JSON object"),
])
def test_invalid_existing_file_is_an_error_and_unchanged(tmp_path, text, expected):
    path = tmp_path / "b.json"
    path.write_text(text, encoding="utf-8")
    digest = _sha(path)
    with pytest.raises(BundleError, match=expected):
        write_bundle_section(path, "valve", VALVE, rig=RIG)
    assert _sha(path) == digest


def test_result_that_is_not_a_valid_bundle_is_not_written(tmp_path):
    """A valve whose atmosphere differs from the rig's would make the bundle invalid: error, file kept."""
    path = Bundle(RIG, friction=FRICTION).save(tmp_path / "b.json")
    digest = _sha(path)
    bad_valve = ISO6358Valve.paper().__class__(VALVE.opening, VALVE.supply_pressure, 9.5e4,
                                               VALVE.supply_temperature, VALVE.command_range,
                                               paths=ISO6358Valve.paper().paths)
    with pytest.raises(BundleError, match=r"valve\.conditions\.atmospheric_pressure"):
        write_bundle_section(path, "valve", bad_valve, rig=RIG)
    assert _sha(path) == digest
    with pytest.raises(BundleError, match=r"friction: expected a LuGre, found PerondiGuenther"):
        write_bundle_section(path, "friction", VALVE, rig=RIG)
    with pytest.raises(BundleError, match=r"section: expected one of \['valve', 'friction'\], found 'rig'"):
        write_bundle_section(path, "rig", RIG, rig=RIG)
    with pytest.raises(BundleError, match=r"logs: expected a path or an object with 'path' and 'sha256'"):
        write_bundle_section(path, "friction", FRICTION, rig=RIG, logs=[{"path": "a.mcap"}])
    with pytest.raises(BundleError, match="cannot read the log"):
        write_bundle_section(path, "friction", FRICTION, rig=RIG, logs=[tmp_path / "missing.mcap"])
    assert _sha(path) == digest


def test_os_error_while_writing_leaves_the_file(tmp_path, monkeypatch):
    path = PAPER.save(tmp_path / "b.json")
    digest = _sha(path)

    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("servopneu.plant.files.os.replace", failing_replace)
    with pytest.raises(OSError):
        write_bundle_section(path, "friction", OTHER_FRICTION, rig=RIG)
    assert _sha(path) == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == [".b.json.lock", "b.json"]
    assert bundle_section_module.atomic_write_text  # the write goes through the atomic writer


def _floats(obj) -> list[float]:
    if isinstance(obj, dict):
        return [x for k in sorted(obj) for x in _floats(obj[k])]
    if isinstance(obj, (list, tuple)):
        return [x for v in obj for x in _floats(v)]
    return [float(obj)] if isinstance(obj, float) else []


def _without_floats(obj):
    if isinstance(obj, dict):
        return {k: _without_floats(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_without_floats(v) for v in obj]
    return None if isinstance(obj, float) else obj


def test_bundle_written_by_main_still_loads_and_takes_a_section(tmp_path):
    """tests/plant/data/bundle_main_0d004ed.json is ``Bundle.paper().save()`` from main at 0d004ed
    (all three sections, free-form valve fit, top-level-only provenance)."""
    src = Path(__file__).parent / "data" / "bundle_main_0d004ed.json"
    old = Bundle.load(src)
    # Bundle.paper()'s valve is a least-squares fit made at import: another LAPACK build moves its
    # coefficients in their last bits (~1e-13 relative with numpy 2.4.6), by how much depends on the
    # fit's conditioning; what the map fixes is its mass flow, compared over the whole map to 1e-9
    assert old.rig == PAPER.rig and old.friction == PAPER.friction
    p = np.linspace(RIG.atmospheric_pressure, RIG.supply_pressure, 41)[:, None]
    u = np.linspace(-5.0, 5.0, 81)[None, :]
    for chamber in (1, 2):
        np.testing.assert_allclose(old.valve.mass_flow(chamber, p, u), PAPER.valve.mass_flow(chamber, p, u),
                                   rtol=1e-9, atol=1e-9 * float(np.abs(PAPER.valve.mass_flow(1, p, u)).max()))
    assert _floats(old.valve.to_dict()) == pytest.approx(_floats(PAPER.valve.to_dict()), rel=1e-6, abs=1e-12)
    assert _without_floats(old.valve.to_dict()) == _without_floats(PAPER.valve.to_dict())
    assert old.valve.fit["method"].startswith("least squares")
    assert old.provenance["source"] == "Bundle.paper()" and "sections" not in old.provenance
    # and a section written into it keeps everything else
    path = tmp_path / "old.json"
    path.write_bytes(src.read_bytes())
    valve_text = _section_text(path, "valve")
    write_bundle_section(path, "friction", OTHER_FRICTION, rig=RIG, source="identify friction")
    assert _section_text(path, "valve") == valve_text
    prov = Bundle.load(path).provenance
    assert prov["created"] == "2026-12-16T00:00:00+00:00" and set(prov["sections"]) == {"friction"}


def test_provenance_sections_are_validated(tmp_path):
    data = PAPER.to_dict()
    data["provenance"]["sections"] = {"valv": {}}
    with pytest.raises(BundleError, match=r"provenance\.sections: unknown key 'valv'; did you mean 'valve'"):
        Bundle.from_dict(data)
    data["provenance"]["sections"] = {"valve": {"logs": [{"path": "a"}]}}
    with pytest.raises(BundleError, match=r"provenance\.sections\.valve\.logs\[0\]: expected an object with"):
        Bundle.from_dict(data)
