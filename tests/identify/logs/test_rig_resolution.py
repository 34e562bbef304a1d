"""One rig for every command (resolve_rig): the rig file, the logs' ps and T, the existing bundle.

The frames here are what the reader gives (``attrs["rig"]`` the values a rig file or log record states,
columns ps [Pa] and T [K] where logged), built by hand with seeded noise: the rules are about where each
value comes from, not about reading.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from servopneu.identify import RigFileError
from servopneu.identify.logs.rig_resolution import DEFAULT_TEMPERATURE, resolve_rig
from servopneu.identify.logs.rigfile import parse_rig_dict
from servopneu.plant import Bundle, BundleError, RigGeometry
from servopneu.plant.errors import InputError

#: a rig that is not the paper's: 21 mm bore, 0.7 m stroke, 3.6 kg
GEOMETRY = {"piston_area": 3.5e-4, "stroke": 0.7, "dead_volume_1": 2.2e-6, "dead_volume_2": 4.0e-6, "moving_mass": 3.6}


def rig_file(**extra):
    return parse_rig_dict({"rig": {**GEOMETRY, **extra}}, "lab/rig.toml")


def frame(name: str, ps: float | None = None, T: float | None = None, seed: int = 0, rig: dict | None = None,
          noise: float = 500.0) -> pd.DataFrame:
    """A log of 2000 samples: ps with white noise of ``noise`` Pa about ``ps`` (a regulator and its sensor)."""
    rng = np.random.default_rng(seed)
    data = {"t": np.arange(2000) * 1e-3, "y": np.full(2000, 0.3)}
    if ps is not None:
        data["ps"] = ps + noise * rng.standard_normal(2000)
    if T is not None:
        data["T"] = T + 0.05 * rng.standard_normal(2000)
    out = pd.DataFrame(data)
    out.attrs.update(source=name, rig=dict(rig or {}), rig_sources={})
    return out


def test_a_logged_supply_is_the_rig_supply_and_two_log_sets_of_one_regulator_agree(tmp_path):
    """6.5 bar logged with a 500 Pa sensor: the medians of two log sets differ in the fourth digit, which is no
    conflict: the valve writes the bundle, the friction run onto it resolves its own supply silently."""
    valve_logs = [frame("valve-1.mcap", 6.5e5, seed=1), frame("valve-2.mcap", 6.5e5, seed=2)]
    friction_logs = [frame("motion-1.mcap", 6.5e5 * (1 + 2e-4), seed=3)]
    first = resolve_rig(rig_file(), valve_logs, purpose="test")
    assert first.geometry.supply_pressure == pytest.approx(6.5e5, rel=1e-4)
    assert first.sources["supply_pressure"] == "logged ps (median of 2 logs)"
    assert first.logged["supply_pressure"] == first.geometry.supply_pressure
    bundle = Bundle(first.geometry).save(tmp_path / "b.json")
    second = resolve_rig(rig_file(), friction_logs, bundle, purpose="test")
    assert second.geometry.supply_pressure == pytest.approx(6.5e5 * (1 + 2e-4), rel=1e-4)
    assert not [n for n in second.notes if "supply" in n]
    assert second.geometry.identity_difference(Bundle.load(bundle).rig) is None


@pytest.mark.parametrize("off, noted", [(0.02, True), (-0.02, True), (0.005, False)])
def test_a_nominal_supply_away_from_the_logged_one_is_a_note_naming_both(off, noted):
    nominal = 6.5e5 * (1 + off)
    resolved = resolve_rig(rig_file(supply_pressure=nominal), [frame("valve.mcap", 6.5e5, seed=4)], purpose="test")
    assert resolved.geometry.supply_pressure == pytest.approx(6.5e5, rel=1e-4)  # the logged one is used
    notes = [n for n in resolved.notes if "supply_pressure" in n]
    assert bool(notes) == noted
    if noted:
        assert notes[0].startswith("rig file lab/rig.toml: [rig] supply_pressure = ")
        assert f"{nominal:.6g} Pa" in notes[0] and f"{abs(off) * 100:.1f} %" in notes[0]
        logged = resolved.geometry.supply_pressure
        assert f"{logged:.6g} Pa" in notes[0] and "the logged value is used" in notes[0]


def test_a_stated_supply_within_the_sensor_noise_of_the_logged_one_stands():
    """6.5 bar stated, 6.5 bar logged by a 500 Pa sensor (its median 20 Pa off): one value, the stated one,
    whichever log set of the rig is read; the logged median is kept as the measured condition."""
    resolved = resolve_rig(rig_file(supply_pressure=6.5e5), [frame("valve.mcap", 6.5e5 + 300.0, seed=6)],
                           purpose="test")
    assert resolved.geometry.supply_pressure == 6.5e5 and not [n for n in resolved.notes if "supply" in n]
    assert resolved.sources["supply_pressure"].startswith("rig file lab/rig.toml (the logged ps agrees within 3 x its "
                                                          "noise, ")
    assert resolved.logged["supply_pressure"] == pytest.approx(6.5e5 + 300.0, abs=50.0)


def test_without_a_logged_supply_the_rig_file_then_the_bundle_give_it(tmp_path):
    stated = resolve_rig(rig_file(supply_pressure=6.2e5), [frame("motion.mcap")], purpose="test")
    assert (stated.geometry.supply_pressure, stated.sources["supply_pressure"]) == (6.2e5, "rig file lab/rig.toml")
    bundle = Bundle(stated.geometry).save(tmp_path / "b.json")
    inherited = resolve_rig(rig_file(), [frame("motion.mcap")], bundle, purpose="test")
    assert (inherited.geometry.supply_pressure, inherited.sources["supply_pressure"]) == (6.2e5, f"bundle {bundle}")


def test_no_supply_anywhere_is_an_error_naming_the_file_and_the_key():
    with pytest.raises(RigFileError, match=r"^rig file lab/rig\.toml: \[rig\] has no supply_pressure and no log has a ps "
                                           r"signal: the supply pressure ps \[Pa absolute\].*needed for identify "
                                           r"friction; add supply_pressure to \[rig\] or map \[signals\.ps\]$"):
        resolve_rig(rig_file(), [frame("motion.mcap")], purpose="identify friction")


@pytest.mark.parametrize("key", ["piston_area", "moving_mass", "stroke", "dead_volume_1"])
def test_a_missing_geometry_key_is_an_error_and_no_bundle_fills_it_in(tmp_path, key):
    """A mass is weighed, not inherited: the bundle being written is checked, not used to fill a rig file in."""
    bundle = Bundle(RigGeometry(**GEOMETRY, supply_pressure=6.5e5, temperature=293.15)).save(tmp_path / "b.json")
    partial = parse_rig_dict({"rig": {k: v for k, v in GEOMETRY.items() if k != key}}, "lab/rig.toml")
    with pytest.raises(RigFileError, match=rf"^rig file lab/rig\.toml: \[rig\] has no {key}: "):
        resolve_rig(partial, [frame("valve.mcap", 6.5e5)], bundle, purpose="identify valve")


def test_no_rig_file_and_logs_without_a_rig_record_is_an_error():
    with pytest.raises(InputError, match=r"^log motion\.mcap: no rig piston_area \(the logs carry no rig record and no "
                                         r"rig file was given\)"):
        resolve_rig(None, [frame("motion.mcap", 6.5e5)], purpose="identify friction")


def test_the_temperature_is_logged_stated_or_assumed_with_a_note():
    logged = resolve_rig(rig_file(temperature=300.0), [frame("a.mcap", 6.5e5, T=296.0)], purpose="test")
    assert logged.geometry.temperature == pytest.approx(296.0, abs=0.01)
    assert any(n.startswith("rig file lab/rig.toml: [rig] temperature = 300 K differs from the logged T 29")
               and "by 1.3 %; the logged value is used" in n for n in logged.notes)
    stated = resolve_rig(rig_file(temperature=300.0), [frame("a.mcap", 6.5e5)], purpose="test")
    assert stated.geometry.temperature == 300.0 and not stated.notes
    assumed = resolve_rig(rig_file(), [frame("a.mcap", 6.5e5)], purpose="test")
    assert assumed.geometry.temperature == DEFAULT_TEMPERATURE == 293.15
    assert assumed.sources["temperature"] == "assumed"
    assert assumed.notes == ("temperature: no T logged and none stated: 293.15 K assumed (ISO 8778 reference air; "
                             "10 K off is 3.4 % in the mass flows); give [rig] temperature or log T",)


def test_a_rig_file_that_contradicts_the_target_bundle_fails_before_any_fit(tmp_path):
    bundle = Bundle(RigGeometry.paper()).save(tmp_path / "b.json")
    with pytest.raises(InputError, match=rf"^bundle {tmp_path / 'b.json'}: rig\.piston_area: the bundle's rig has "
                                         r"0\.000419, rig file lab/rig\.toml 0\.00035; a bundle describes one rig"):
        resolve_rig(rig_file(), [frame("valve.mcap", 6.5e5)], bundle, purpose="test")


def test_a_supply_far_from_the_target_bundles_is_a_note_not_an_error(tmp_path):
    bundle = Bundle(RigGeometry(**GEOMETRY, supply_pressure=6.5e5, temperature=293.15)).save(tmp_path / "b.json")
    resolved = resolve_rig(rig_file(), [frame("motion.mcap", 5.0e5)], bundle, purpose="test")
    assert resolved.geometry.supply_pressure == pytest.approx(5.0e5, rel=1e-4)
    assert any(n.startswith(f"bundle {bundle}: the bundle's rig supply_pressure is 6.5000 bar") and "23.1 % apart" in n
               for n in resolved.notes)


def test_for_validation_the_bundle_is_the_plant_and_differences_are_notes():
    """The bundle under validation gives every value; a log recorded at a supply 4 % below the valve map's
    conditions, or a rig file with another mass, is said, not refused."""
    plant = Bundle.paper()
    resolved = resolve_rig(parse_rig_dict({"rig": {"moving_mass": 3.0}}, "run.rig.toml"),
                           [frame("tracking.mcap", 6.72e5)], plant, purpose="validate", bundle_role="plant")
    assert resolved.geometry == plant.rig
    assert any("the valve map's supply_pressure (valve.conditions) is 7.0000 bar" in n and "4.0 % apart" in n
               and "the replay uses the bundle's" in n for n in resolved.notes)
    assert any("moving_mass 3 (bundle 2.9)" in n for n in resolved.notes)
    quiet = resolve_rig(None, [frame("tracking.mcap", 7.0e5)], plant, purpose="validate", bundle_role="plant")
    assert quiet.notes == ()


def test_logs_whose_rig_records_disagree_are_refused():
    a = frame("a.mcap", 6.5e5, rig={**GEOMETRY})
    b = frame("b.mcap", 6.5e5, rig={**GEOMETRY, "stroke": 0.5})
    with pytest.raises(InputError, match=r"^log b\.mcap: rig stroke = 0\.5 m, but log a\.mcap has 0\.7 m; these logs are "
                                         r"not of one rig"):
        resolve_rig(None, [a, b], purpose="test")


def test_an_implausible_logged_supply_is_an_error_naming_the_signal():
    with pytest.raises(InputError, match=r"^valve\.mcap: the logged ps has a median of 7 Pa, not plausible as an "
                                         r"absolute supply pressure .*\[signals\.ps\]"):
        resolve_rig(rig_file(), [frame("valve.mcap", 7.0, noise=0.0)], purpose="test")


def test_an_unreadable_target_bundle_fails_before_any_fit(tmp_path):
    (tmp_path / "b.json").write_text('{"format": "servopneu.bundle/1", "rig": {"stroke": 1.0}}')
    with pytest.raises(BundleError, match=r"b\.json: rig: missing key 'piston_area'"):
        resolve_rig(rig_file(), [frame("valve.mcap", 6.5e5)], tmp_path / "b.json", purpose="test")
