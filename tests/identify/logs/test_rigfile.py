"""Rig files: the docs/reference/rig-file.md example, defaults, and every error naming file and key."""

from __future__ import annotations

import pytest

from servopneu.identify import ControllerSettings, RigFileError, load_rig_file
from servopneu.identify.logs.rigfile import SignalSpec
from servopneu.plant.errors import InputError
from servopneu.plant.rig import RigGeometry

DESIGN_EXAMPLE = """
[rig]                       # SI units; missing keys fall back to the paper's rig
piston_area = 4.19e-4       # m^2
stroke = 1.0                # m
dead_volume_1 = 1.96e-6     # m^3
dead_volume_2 = 4.91e-6     # m^3
moving_mass = 2.9           # kg
supply_pressure = 7.0e5     # Pa absolute, used where no ps signal is logged
temperature = 293.15        # K

[signals.y]
topic = "/rig/cylinder/joint_states"
field = "position[0]"       # a field path: names, dots, and [index]
[signals.p1]
topic = "/rig/chamber1/pressure"
field = "fluid_pressure"
scale = 1e5
[signals.p2]
topic = "/rig/chamber2/pressure"
field = "fluid_pressure"
time = "header.stamp"
[signals.u]
topic = "/rig/valve/command"
field = "data"
offset = -5.0               # 0-10 V valve with its null at 5 V

[controller]                # the controller that ran on the rig (validation replays it)
KD = 40.0
lambda = 20.0
Kp = 150.0
K = 2.22e-6
kv = 1000.0                 # m(v) = (2/pi) v atan(kv v)
velocity_filter_tau = 0.005 # s, first-order low-pass on the backward difference of y
friction_compensation = true
"""

SIGNALS_OK = """
[signals.y]
topic = "/y"
field = "data"
[signals.p1]
topic = "/p1"
field = "data"
[signals.p2]
topic = "/p2"
field = "data"
[signals.u]
topic = "/u"
field = "data"
"""


def load(tmp_path, text):
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return load_rig_file(path)


def error(tmp_path, text) -> str:
    with pytest.raises(RigFileError) as info:
        load(tmp_path, text)
    message = str(info.value)
    assert "\n" not in message
    assert str(tmp_path / "rig.toml") in message
    return message


def test_design_example(tmp_path):
    rf = load(tmp_path, DESIGN_EXAMPLE)
    assert rf.rig == RigGeometry(piston_area=4.19e-4, stroke=1.0, dead_volume_1=1.96e-6, dead_volume_2=4.91e-6,
                                 moving_mass=2.9, supply_pressure=7.0e5, temperature=293.15)
    assert set(rf.signals) == {"y", "p1", "p2", "u"}
    y = rf.signals["y"]
    assert (y.topic, y.field, y.scale, y.offset, y.time) == ("/rig/cylinder/joint_states", "position[0]", 1.0, 0.0, "log_time")
    assert y.path.parts == ("position", 0)
    assert rf.signals["p1"].scale == 1e5
    assert rf.signals["u"].offset == -5.0
    assert rf.signals["p2"].time_path.parts == ("header", "stamp")
    assert rf.controller == ControllerSettings()
    assert rf.controller.lam == 20.0 and rf.controller.to_dict()["lambda"] == 20.0
    assert rf.path == tmp_path / "rig.toml"


def test_signal_spec_converts_to_si():
    spec = SignalSpec("/u", "data", scale=2.0, offset=-5.0)
    assert spec.to_si(3.5) == 2.0
    assert SignalSpec("/u", "data").to_si(3.5) == 3.5


def test_empty_file_gives_no_rig_and_no_mapping(tmp_path):
    rf = load(tmp_path, "# nothing\n")
    assert rf.rig_values == {} and rf.signals == {} and rf.controller is None
    with pytest.raises(RigFileError, match=r"rig\.toml: \[rig\] has no piston_area"):
        _ = rf.rig  # nothing filled in from the paper's rig


def test_controller_settings_match_the_cascade_controller(tmp_path):
    rf = load(tmp_path, "[controller]\nvelocity_filter_tau = 0\ninverse_blend = 0\n")
    assert rf.controller.velocity_filter_tau == 0.0 and rf.controller.inverse_blend == 0.0
    assert rf.controller.to_dict()["inverse_blend"] == 0.0
    assert ControllerSettings().to_dict()["inverse_blend"] == 5.0e5  # the controller's default, now always written
    assert ControllerSettings.from_dict(ControllerSettings(KD=12.0).to_dict()) == ControllerSettings(KD=12.0)


def test_a_partial_rig_is_what_it_states_and_the_controller_takes_its_defaults(tmp_path):
    rf = load(tmp_path, "[rig]\nstroke = 0.5\n[controller]\nKD = 55\nfriction_compensation = false\n")
    assert dict(rf.rig_values) == {"stroke": 0.5}
    with pytest.raises(RigFileError, match=r"\[rig\] has no piston_area: the piston area A \[m\^2\]"):
        _ = rf.rig
    assert rf.controller.KD == 55.0 and rf.controller.Kp == 150.0 and rf.controller.friction_compensation is False


@pytest.mark.parametrize(
    "text, expected",
    [
        ("[rigg]\nstroke = 1\n", ["unknown section [rigg]", "[rig]", "[signals]", "[controller]"]),
        ("[rig]\nstrok = 1\n", ["[rig]", "unknown key 'strok'", "stroke"]),
        ("[rig]\nstroke = -1\n", ["[rig].stroke", "positive", "-1"]),
        ("[rig]\nstroke = 'long'\n", ["[rig].stroke", "'long'"]),
        (SIGNALS_OK + "[signals.x]\ntopic = '/x'\nfield = 'data'\n", ["unknown signal [signals.x]", "y, p1, p2, ps, u, y_ref, T"]),
        (SIGNALS_OK + "[signals.ps]\nfield = 'data'\n", ["[signals.ps]", "missing key 'topic'"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\n", ["[signals.ps]", "missing key 'field'"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\nscale = 'bar'\n", ["[signals.ps] scale", "expected a number", "'bar'"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\nscale = 0\n", ["[signals.ps] scale", "non-zero"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\nscale = nan\n", ["[signals.ps] scale", "finite"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\nunit = 'bar'\n", ["[signals.ps]", "unknown key 'unit'", "topic, field, scale, offset, time"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = ''\nfield = 'data'\n", ["[signals.ps] topic", "non-empty"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'position[x]'\n", ["[signals.ps] field", "position[x]", "character 9"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'a..b'\n", ["[signals.ps] field", "character 3"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\ntime = 'header.'\n", ["[signals.ps] time", "ends with '.'"]),
        (SIGNALS_OK + "[signals.ps]\ntopic = '/ps'\nfield = 'data'\ntime = 3\n", ["[signals.ps] time", "header.stamp"]),
        ("[signals.y]\ntopic = '/y'\nfield = 'data'\n", ["[signals] has no [signals.p1], [signals.p2], [signals.u]", "required"]),
        ("[signals]\ny = '/y'\n", ["[signals.y]", "expected a table"]),
        ("[controller]\nlambda = 0\n", ["[controller] lambda", "positive"]),
        ("[controller]\nvelocity_filter_tau = -0.1\n", ["[controller] velocity_filter_tau", "non-negative"]),
        ("[controller]\ninverse_blend = -1\n", ["[controller] inverse_blend", "non-negative"]),
        ("[controller]\nKD = 40\nKi = 3\n", ["[controller]", "unknown key 'Ki'", "lambda"]),
        ("[controller]\nfriction_compensation = 1\n", ["[controller] friction_compensation", "true or false"]),
        ("rig = 3\n", ["rig must be a table"]),
        ("[rig]\nstroke = 1.0\nstroke = 2.0\n", ["not valid TOML", "line 3"]),
        ("[signals.y\ntopic = '/y'\n", ["not valid TOML", "line 1"]),
    ],
)
def test_errors_name_file_and_key(tmp_path, text, expected):
    message = error(tmp_path, text)
    for part in expected:
        assert part in message, (part, message)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(RigFileError, match="no such file"):
        load_rig_file(tmp_path / "absent.toml")
    with pytest.raises(RigFileError, match="is a directory"):
        load_rig_file(tmp_path)


def test_rig_file_error_is_input_error():
    assert issubclass(RigFileError, InputError) and issubclass(RigFileError, ValueError)


def test_not_utf8(tmp_path):
    (tmp_path / "rig.toml").write_bytes(b"[rig]\nstroke = 1 # \xff\n")
    with pytest.raises(RigFileError, match="not UTF-8"):
        load_rig_file(tmp_path / "rig.toml")
