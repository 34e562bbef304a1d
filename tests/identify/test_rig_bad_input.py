"""A lab's rig-file and bundle mistakes: one line, exit status 2, nothing written, and the fix named.

- a value in the wrong unit (``piston_area = 4.19``: cm^2 meant) was fitted silently with flows 1e4 x too
  large; ``identify plan`` planned for a 7e9 Pa supply and a 2.9e6 kg carriage;
- a bundle whose rig lacks ``piston_area`` loaded with the paper's 4.19e-4 m^2 without a word;
- a typo in a key names the closest valid one.
"""

from __future__ import annotations

import json

import pytest

from servopneu.datasets.logformat import example_frame, ros2_rig_toml, write_ros2_log
from servopneu.identify.cli import main
from servopneu.plant import Bundle, RigGeometry

RIG = RigGeometry(piston_area=3.5e-4, stroke=1.0, dead_volume_1=2.2e-6, dead_volume_2=4.0e-6, moving_mass=3.6,
                  supply_pressure=6.5e5, temperature=293.15)
SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A 1 s ROS 2 log (plausible signals, not a calibration experiment: every error here comes first)."""
    return write_ros2_log(tmp_path_factory.mktemp("log") / "run.mcap", example_frame(1.0, seed=3), seed=3)


def _rig_text(**rig) -> str:
    values = {**RIG.to_dict(), **rig}
    return ("[rig]\n" + "".join(f"{k} = {v!r}\n" for k, v in values.items() if v is not None) + "\n"
            + ros2_rig_toml(SIGNALS))


def _refused(args, capsys) -> str:
    status = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("identify: error: "), err
    return err.removeprefix("identify: error: ")


@pytest.mark.parametrize("key, value, hint", [
    ("piston_area", 4.19, "4.19 m^2 is not plausible (a cylinder bore's area is 1e-06 ... 0.2 m^2); is it in cm^2? "
                          "(4.19 cm^2 = 0.000419 m^2)"),
    ("stroke", 700.0, "700 m is not plausible (a pneumatic cylinder's stroke is 0.001 ... 10 m); is it in mm? "
                      "(700 mm = 0.7 m)"),
    ("dead_volume_1", 2.2, "is it in cm^3? (2.2 cm^3 = 2.2e-06 m^3)"),
    ("moving_mass", 3600.0, "3600 kg is not plausible (a pneumatic axis' moving mass is 0.01 ... 2000 kg); is it in g? "
                            "(3600 g = 3.6 kg)"),
    ("supply_pressure", 6.5, "expected an absolute pressure above atmospheric (101325 Pa), found 6.5 Pa; is it in "
                             "bar? (6.5 bar = 650000 Pa)"),
    ("supply_pressure", 3.0e6, "3e+06 Pa is not plausible (an absolute supply pressure is 110000 ... 2.5e+06 Pa)"),
    ("temperature", 20.0, "is it in degC? (20 degC = 293.15 K)"),
])
def test_a_value_in_another_unit_is_refused_naming_the_unit_it_is_probably_in(log, tmp_path, capsys, key, value, hint):
    rig = tmp_path / "rig.toml"
    rig.write_text(_rig_text(**{key: value}))
    bundle = tmp_path / "b.json"
    message = _refused(["valve", log, "--rig", rig, "-o", bundle], capsys)
    assert message.startswith(f"rig file {rig}: [rig].{key}: ") and hint in message, message
    assert not bundle.exists()


@pytest.mark.parametrize("key, value, expected", [
    ("supply_pressure", 7e9, "[rig].supply_pressure: 7e+09 Pa is not plausible (an absolute supply pressure is 110000 "
                             "... 2.5e+06 Pa); rig values are in SI units (Pa)"),
    ("moving_mass", 2.9e6, "[rig].moving_mass: 2.9e+06 kg is not plausible (a pneumatic axis' moving mass is 0.01 ... "
                           "2000 kg)"),
    ("piston_area", 4.19, "[rig].piston_area: 4.19 m^2 is not plausible"),
])
def test_identify_plan_refuses_an_implausible_rig(tmp_path, capsys, key, value, expected):
    rig = tmp_path / "rig.toml"
    rig.write_text(_rig_text(**{key: value}))
    message = _refused(["plan", "--rig", rig, "--out", tmp_path / "plan"], capsys)
    assert message.startswith(f"rig file {rig}: {expected}"), message
    assert not (tmp_path / "plan").exists()


def test_identify_plan_names_a_key_the_rig_file_lacks(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(_rig_text(supply_pressure=None))
    message = _refused(["plan", "--rig", rig, "--out", tmp_path / "plan"], capsys)
    assert message.startswith(f"rig file {rig}: [rig] has no supply_pressure: the supply pressure ps [Pa absolute]")
    assert message.endswith("needed for identify plan (the clamp volumes, the forces and the speeds); add "
                            "supply_pressure to [rig]")


@pytest.mark.parametrize("key", ["piston_area", "moving_mass"])
def test_writing_onto_a_bundle_whose_rig_lacks_a_key_is_refused_and_the_bundle_kept(log, tmp_path, capsys, key):
    data = Bundle.paper().replace(rig=RIG).to_dict()
    del data["rig"][key]
    bundle = tmp_path / "b.json"
    bundle.write_text(json.dumps(data, indent=2))
    before = bundle.read_bytes()
    rig = tmp_path / "rig.toml"
    rig.write_text(_rig_text())
    message = _refused(["valve", log, "--rig", rig, "-o", bundle], capsys)
    # -o is checked when the arguments are parsed: argparse names the option first
    assert message.startswith(f"argument -o/--output: {bundle}: rig: missing key '{key}': "), message
    assert bundle.read_bytes() == before
    message = _refused(["validate", log, "--bundle", bundle, "--rig", rig, "--out", tmp_path / "v"], capsys)
    assert message.startswith(f"{bundle}: rig: missing key '{key}': ")


def test_friction_first_with_no_supply_anywhere_names_the_key(tmp_path, capsys):
    """No ps mapped, none in [rig], no bundle yet: the bundle's rig would need a supply nobody gave."""
    frame = example_frame(1.0, seed=4).drop(columns=["ps"])
    log = write_ros2_log(tmp_path / "motion.mcap", frame, seed=4)
    rig = tmp_path / "rig.toml"
    rig.write_text("[rig]\n" + "".join(f"{k} = {v!r}\n" for k, v in RIG.to_dict().items() if k != "supply_pressure")
                   + ros2_rig_toml(("y", "p1", "p2", "u", "y_ref")))
    message = _refused(["friction", log, "--rig", rig, "-o", tmp_path / "b.json", "--quiet"], capsys)
    assert message.startswith(f"rig file {rig}: [rig] has no supply_pressure and no log has a ps signal: ")
    assert not (tmp_path / "b.json").exists()


@pytest.mark.parametrize("edit, expected", [
    (lambda t: t.replace("[signals.p2]", "[signals.p3]"), "unknown signal [signals.p3] (did you mean [signals.p1] or "
                                                           "[signals.p2] or [signals.ps]?)"),
    (lambda t: t.replace('field = "data"', 'feild = "data"', 1), "unknown key 'feild' (did you mean 'field'?)"),
    (lambda t: t.replace("piston_area", "pistonarea"), "unknown key 'pistonarea'; did you mean 'piston_area'?"),
    (lambda t: t.replace("[rig]", "[rgi]"), "unknown section [rgi] (did you mean [rig]?)"),
    (lambda t: t + "[controller]\nlamda = 20.0\n", "unknown key 'lamda'; did you mean 'lambda'?"),
])
def test_a_typo_in_a_rig_file_names_the_closest_valid_key(log, tmp_path, capsys, edit, expected):
    rig = tmp_path / "rig.toml"
    rig.write_text(edit(_rig_text()))
    message = _refused(["inspect", log, "--rig", rig], capsys)
    assert message.startswith(f"rig file {rig}: ") and expected in message, message


@pytest.mark.parametrize("edit, expected", [
    (lambda d: d.update(frction=d.pop("friction")), "unknown section 'frction'; did you mean 'friction'?"),
    (lambda d: d["rig"].update(moving_mas=d["rig"].pop("moving_mass")), "rig: unknown key 'moving_mas'; did you mean "
                                                                        "'moving_mass'?"),
])
def test_a_typo_in_a_bundle_names_the_closest_valid_key(log, tmp_path, capsys, edit, expected):
    data = Bundle.paper().to_dict()
    edit(data)
    bundle = tmp_path / "b.json"
    bundle.write_text(json.dumps(data))
    rig = tmp_path / "rig.toml"
    rig.write_text(_rig_text())
    message = _refused(["validate", log, "--bundle", bundle, "--rig", rig, "--out", tmp_path / "v"], capsys)
    assert message.startswith(f"{bundle}: ") and expected in message, message
