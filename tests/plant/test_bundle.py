"""The parameter bundle: file format, validation, atomic save, the paper's values.

References
----------
* docs/reference/bundle.md: versioned JSON ``servopneu.bundle/1`` with sections rig,
  valve, friction, provenance; ``Bundle.load`` names the offending key; ``Bundle.save`` is atomic.
* paper, Experimental Results: A = 4.19e-4 m^2, r = 1.4, R = 286.9, T = 293.15 K, L = 1 m,
  V10 = 1.96e-6 m^3, V20 = 4.91e-6 m^3, M = 2.9 kg; sigma0 = 4500, sigma1 = 93.13, sigma2 = 89.86,
  vs = 0.02 m/s, Fc = 32.9 N, Fs = 38.5 N.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re

import pytest

import servopneu.plant.bundle as bundle_module
from servopneu.plant import FORMAT, Bundle, BundleError, ISO6358Valve, LuGre

PAPER = Bundle.paper()
ISO_BUNDLE = PAPER.replace(valve=ISO6358Valve.paper())


def test_paper_values():
    rig, fr = PAPER.rig, PAPER.friction
    assert rig.piston_area == 4.19e-4
    assert rig.heat_capacity_ratio == 1.4
    assert rig.gas_constant == 286.9
    assert rig.temperature == 293.15
    assert rig.stroke == 1.0
    assert rig.dead_volume_1 == 1.96e-6
    assert rig.dead_volume_2 == 4.91e-6
    assert rig.moving_mass == 2.9
    assert (fr.sigma0, fr.sigma1, fr.sigma2, fr.vs, fr.Fc, fr.Fs) == (4500.0, 93.13, 89.86, 0.02, 32.9, 38.5)
    assert PAPER.valve.model == "perondi-guenther"
    assert PAPER.to_dict()["format"] == FORMAT == "servopneu.bundle/1"


# ---------------------------------------------------------------------------------------------
# round trip and atomic save


@pytest.mark.parametrize("bundle", [PAPER, ISO_BUNDLE], ids=["pg", "iso"])
def test_round_trip(tmp_path, bundle):
    path = bundle.save(tmp_path / "sub" / "bundle.json")
    assert path.exists()
    written = json.loads(path.read_text(encoding="utf-8"))
    loaded = Bundle.load(path)
    assert loaded.to_dict() == written
    assert loaded == bundle
    expected = bundle.to_dict()
    expected["provenance"]["created"] = written["provenance"]["created"]  # stamped by save
    assert written == expected
    assert written["provenance"]["created"]  # ISO timestamp
    assert bundle.provenance["created"] is None  # save does not mutate the bundle
    # and again: load -> save -> load is a fixed point, byte for byte
    again = loaded.save(tmp_path / "again.json")
    assert again.read_bytes() == path.read_bytes()


def test_round_trip_keeps_stderr_and_fit(tmp_path):
    fr = LuGre(sigma0=4400.0, sigma1=90.0, sigma2=88.0, Fc=32.0, Fs=38.0, vs=0.021,
               stderr={"sigma0": 120.0, "Fs": 0.4}, fit={"rmse_N": 1.25, "logs": ["a.mcap"]})
    b = PAPER.replace(friction=fr, provenance={"created": "2024-01-01T00:00:00+00:00", "software": "servopneu test",
                                               "logs": [{"path": "a.mcap", "sha256": "0" * 64}]})
    loaded = Bundle.load(b.save(tmp_path / "b.json"))
    assert loaded.friction.stderr == {"sigma0": 120.0, "Fs": 0.4}
    assert loaded.friction.fit == {"rmse_N": 1.25, "logs": ["a.mcap"]}
    assert loaded.to_dict() == b.to_dict()


def _assert_untouched(path, original):
    assert path.read_bytes() == original
    leftovers = [p.name for p in path.parent.iterdir() if p.name != path.name]
    assert leftovers == [], leftovers


def test_failed_save_leaves_existing_file_identical(tmp_path, monkeypatch):
    path = PAPER.save(tmp_path / "bundle.json")
    original = path.read_bytes()

    # 1. an object that cannot be serialised (provenance is free-form)
    bad = PAPER.replace(provenance={"created": "x", "note": object()})
    with pytest.raises(TypeError):
        bad.save(path)
    _assert_untouched(path, original)

    # 2. a non-finite number is refused by the writer (allow_nan=False)
    with pytest.raises(ValueError):
        PAPER.replace(provenance={"created": "x", "score": math.nan}).save(path)
    _assert_untouched(path, original)

    # 3. a section whose to_dict raises
    def boom(self):
        raise RuntimeError("to_dict failed")

    with monkeypatch.context() as m:
        m.setattr(type(ISO_BUNDLE.valve), "to_dict", boom)
        with pytest.raises(RuntimeError):
            ISO_BUNDLE.save(path)
    _assert_untouched(path, original)

    # 4. the disk fails after the temporary file was written: the temporary file is removed
    def failing_fsync(fd):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as m:
        m.setattr(bundle_module.os, "fsync", failing_fsync)
        with pytest.raises(OSError):
            ISO_BUNDLE.save(path)
    _assert_untouched(path, original)

    # 5. the rename fails
    def failing_replace(src, dst):
        raise OSError(13, "Permission denied")

    with monkeypatch.context() as m:
        m.setattr(bundle_module.os, "replace", failing_replace)
        with pytest.raises(OSError):
            ISO_BUNDLE.save(path)
    _assert_untouched(path, original)

    # and a save that works does replace it
    ISO_BUNDLE.save(path)
    assert path.read_bytes() != original
    assert Bundle.load(path) == ISO_BUNDLE


# ---------------------------------------------------------------------------------------------
# validation: one BundleError naming the key


def _write(tmp_path, data_or_text):
    path = tmp_path / "bundle.json"
    text = data_or_text if isinstance(data_or_text, str) else json.dumps(data_or_text, allow_nan=True)
    path.write_text(text, encoding="utf-8")
    return path


def _load_error(tmp_path, data_or_text):
    path = _write(tmp_path, data_or_text)
    with pytest.raises(BundleError) as info:
        Bundle.load(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": "), message  # names the file
    assert "\n" not in message  # one line
    assert info.value.__cause__ is None and info.value.__suppress_context__  # one error, not a chain
    return message


def _edit(base, path, value):
    data = copy.deepcopy(base)
    node = data
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()
BASE = PAPER.to_dict()
ISO_BASE = ISO_BUNDLE.to_dict()


@pytest.mark.parametrize(
    "path, value, expected",
    [
        (("format",), "servopneu.bundle/2", "format: expected 'servopneu.bundle/1', found 'servopneu.bundle/2'"),
        (("format",), _DELETE, "format: missing"),
        (("rig",), _DELETE, "rig: missing"),
        # an absent optional section is an absent key, not null
        (("valve",), None, "valve: expected an object, found NoneType"),
        (("friction",), None, "friction: expected an object, found NoneType"),
        (("rig", "moving_mass"), 0.0, "rig.moving_mass: expected a positive finite number"),
        (("rig", "moving_mass"), -2.9, "rig.moving_mass: expected a positive finite number"),
        (("rig", "piston_area"), 0.0, "rig.piston_area: expected a positive finite number"),
        (("rig", "piston_area"), -4.19e-4, "rig.piston_area: expected a positive finite number"),
        (("rig", "stroke"), "1 m", "rig.stroke: expected a positive finite number"),
        (("rig", "supply_pressure"), 5e4, "rig.supply_pressure"),
        (("friction", "parameters", "Fs", "value"), 30.0, "friction.parameters.Fs: expected Fs >= Fc"),
        (("friction", "parameters", "sigma0", "value"), -1.0, "friction.parameters.sigma0"),
        (("friction", "parameters", "vs"), _DELETE, "friction.parameters.vs: missing"),
        (("friction", "parameters", "sigma0", "unit"), "N/mm", "friction.parameters.sigma0.unit"),
        (("friction", "model"), "dahl", "friction.model"),
        (("valve", "model"), "spool", "valve.model"),
        (("valve", "conditions", "supply_pressure"), _DELETE, "valve.conditions.supply_pressure: missing"),
        (("provenance",), [1, 2], "provenance: expected an object"),
        # non-finite numbers, written as the NaN / Infinity that Python's json emits and accepts
        (("rig", "moving_mass"), math.nan, "rig.moving_mass: expected a finite number"),
        (("rig", "stroke"), math.inf, "rig.stroke: expected a finite number"),
        (("friction", "parameters", "sigma1", "value"), -math.inf, "friction.parameters.sigma1.value"),
        (("valve", "conditions", "supply_pressure"), math.nan, "valve.conditions.supply_pressure"),
        (("valve", "pressure_branches", "supply_to_chamber_1", 2), math.nan,
         "valve.pressure_branches.supply_to_chamber_1[2]"),
        # unknown keys
        (("calibration",), {}, "unknown section 'calibration'"),
        (("rig", "bore"), 0.025, "rig: unknown key 'bore'"),
        (("friction", "parameters", "sigma3"), {"value": 1.0}, "friction.parameters: unknown key 'sigma3'"),
    ],
)
def test_defect_gives_one_bundle_error_naming_the_key(tmp_path, path, value, expected):
    message = _load_error(tmp_path, _edit(BASE, path, value))
    assert expected in message


@pytest.mark.parametrize(
    "base, path, key",
    [
        (BASE, ("valve", "spool_gain"), "valve"),
        (BASE, ("valve", "conditions", "humidity"), "valve.conditions"),
        (BASE, ("valve", "opening", "hysteresis"), "valve.opening"),
        (BASE, ("valve", "pressure_branches", "supply_to_chamber_3"), "valve.pressure_branches"),
        (ISO_BASE, ("valve", "paths", "supply_to_chamber_1", "beta"), "valve.paths.supply_to_chamber_1"),
        (BASE, ("friction", "sigma3"), "friction"),
        (BASE, ("friction", "parameters", "sigma0", "stdev"), "friction.parameters.sigma0"),
    ],
)
def test_unknown_keys_in_valve_and_friction_sections_are_rejected(tmp_path, base, path, key):
    """BUG: unknown keys are rejected at the top level, in rig and in friction.parameters, but
    silently ignored in the valve section (every level), at the friction section's top level and
    inside a parameter object ({"value", "stderr", "unit"}). A misspelt key ("stdev", "humidity")
    must be an error naming it (docs/reference/bundle.md: the loader names the offending key)."""
    message = _load_error(tmp_path, _edit(base, path, 1.0))
    assert key in message and repr(path[-1]) in message


@pytest.mark.parametrize("section", ["valve", "friction"])
def test_fit_that_is_not_an_object_is_rejected_naming_the_key(tmp_path, section):
    """BUG: "valve.fit": [1, 2] gives "cannot convert dictionary update sequence element #0 to a
    sequence" (no key named); "friction.fit": [1, 2] is silently replaced by {}."""
    message = _load_error(tmp_path, _edit(BASE, (section, "fit"), [1, 2]))
    assert f"{section}.fit" in message


def test_non_finite_numbers_in_json_text(tmp_path):
    text = json.dumps(BASE, indent=2).replace('"moving_mass": 2.9', '"moving_mass": NaN')
    assert "NaN" in text
    assert "rig.moving_mass: expected a finite number" in _load_error(tmp_path, text)
    text = json.dumps(BASE, indent=2).replace('"value": 4500.0', '"value": Infinity')
    assert "friction.parameters.sigma0.value: expected a finite number" in _load_error(tmp_path, text)


def test_invalid_json_names_line_and_column(tmp_path):
    text = json.dumps(BASE, indent=2)
    lines = text.splitlines()
    # break line 5 by dropping its trailing comma
    i = 4
    assert lines[i].endswith(",")
    lines[i] = lines[i][:-1]
    message = _load_error(tmp_path, "\n".join(lines))
    with pytest.raises(json.JSONDecodeError) as info:
        json.loads("\n".join(lines))
    assert f"line {info.value.lineno} column {info.value.colno}" in message
    assert "not valid JSON" in message
    assert "not valid JSON at line 1 column 1" in _load_error(tmp_path, "")
    assert "expected a JSON object" in _load_error(tmp_path, "[1, 2, 3]")


def test_missing_file_and_undecodable_file(tmp_path):
    with pytest.raises(BundleError, match="no such bundle file"):
        Bundle.load(tmp_path / "nope.json")
    path = tmp_path / "latin1.json"
    path.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(BundleError, match="cannot read"):
        Bundle.load(path)


def test_from_dict_names_the_source():
    with pytest.raises(BundleError, match=r"^my-rig: rig\.moving_mass"):
        Bundle.from_dict(_edit(BASE, ("rig", "moving_mass"), -1.0), "my-rig")
    with pytest.raises(BundleError, match=r"^bundle: format"):
        Bundle.from_dict({})


@pytest.mark.parametrize("key", ["piston_area", "moving_mass", "stroke", "dead_volume_2", "supply_pressure",
                                 "temperature"])
def test_a_rig_key_missing_from_a_bundle_is_an_error_naming_it(tmp_path, key):
    """A bundle whose rig lacks a value the user must give does not load with the paper's value: the
    error names the file, the key and what it is."""
    rig = dict(BASE["rig"])
    del rig[key]
    path = _write(tmp_path, _edit(BASE, ("rig",), rig))
    with pytest.raises(BundleError, match=rf"^{re.escape(str(path))}: rig: missing key '{key}': the "):
        Bundle.load(path)


def test_the_gas_constants_may_be_left_out_of_a_bundle(tmp_path):
    """Atmospheric pressure, heat capacity ratio and gas constant are not the user's to give: absent, they are
    dry air at the standard atmosphere (101325 Pa, 1.4, 286.9 J/(kg K))."""
    rig = {k: v for k, v in BASE["rig"].items()
           if k not in ("atmospheric_pressure", "heat_capacity_ratio", "gas_constant")}
    loaded = Bundle.load(_write(tmp_path, _edit(BASE, ("rig",), rig)))
    assert (loaded.rig.atmospheric_pressure, loaded.rig.heat_capacity_ratio, loaded.rig.gas_constant) == \
        (101325.0, 1.4, 286.9)


def test_constructor_type_checks():
    with pytest.raises(BundleError, match="^rig:"):
        Bundle(rig={}, valve=PAPER.valve, friction=PAPER.friction)
    with pytest.raises(BundleError, match="^valve:"):
        Bundle(rig=PAPER.rig, valve=PAPER.friction, friction=PAPER.friction)
    with pytest.raises(BundleError, match="^friction:"):
        Bundle(rig=PAPER.rig, valve=PAPER.valve, friction=PAPER.valve)


def test_no_stray_files_after_save(tmp_path):
    PAPER.save(tmp_path / "b.json")
    assert sorted(os.listdir(tmp_path)) == ["b.json"]


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
def test_save_keeps_ordinary_file_permissions(tmp_path):
    """BUG (plant/bundle.py, atomic_write_text): the temporary file comes from tempfile.mkstemp,
    which creates it with mode 0600, and os.replace keeps that mode; so every save turns the bundle
    into an owner-only file, also when it replaces an existing 0644 bundle (other users, CI
    artefacts, a web server serving report folders can no longer read it). Expected: an existing
    file keeps its mode; a new one gets the umask's default (0666 & ~umask)."""
    path = tmp_path / "bundle.json"
    path.write_text("{}", encoding="utf-8")
    os.chmod(path, 0o644)
    PAPER.save(path)
    assert path.stat().st_mode & 0o777 == 0o644
    umask = os.umask(0)
    os.umask(umask)
    fresh = PAPER.save(tmp_path / "new.json")
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask


def test_rig_and_valve_atmosphere_must_agree(tmp_path):
    """The valve map and the rig share one atmosphere; a bundle whose valve says otherwise is rejected,
    naming both keys. The supply the map was characterised at is the valve's own condition and may differ
    from the rig's (a logged supply against a nominal one)."""
    data = Bundle.paper().to_dict()
    data["valve"]["conditions"]["atmospheric_pressure"] = 9.0e4
    path = tmp_path / "b.json"
    path.write_text(json.dumps(data))
    with pytest.raises(BundleError, match=r"valve\.conditions\.atmospheric_pressure: expected the rig's "
                                          r"atmospheric_pressure"):
        Bundle.load(path)
    data = Bundle.paper().to_dict()
    data["valve"]["conditions"]["supply_pressure"] = 6.5e5
    path.write_text(json.dumps(data))
    loaded = Bundle.load(path)
    assert (loaded.rig.supply_pressure, loaded.valve.supply_pressure) == (7.0e5, 6.5e5)


def test_opening_above_one_and_overflowing_numbers_are_rejected(tmp_path):
    data = Bundle.paper().to_dict()
    data["valve"]["opening"]["chamber_1"] = [7.0, 0.0, 0.0, 7.0]
    path = tmp_path / "b.json"
    path.write_text(json.dumps(data))
    with pytest.raises(BundleError, match=r"valve\.opening\.chamber_1: expected normalised openings in \[0, 1\]"):
        Bundle.load(path)
    text = json.dumps(Bundle.paper().to_dict()).replace('"moving_mass": 2.9', '"moving_mass": 1' + "0" * 400)
    path.write_text(text)
    with pytest.raises(BundleError):
        Bundle.load(path)
