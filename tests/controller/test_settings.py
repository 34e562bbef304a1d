"""Controller settings are strict and their defaults live in one place (controller/settings.py).

The paper's Experimental Results: KD = 40 N s/m, lambda = 20 1/s, Kp = 150 1/s, K = 2.22e-6;
docs/reference/rig-file.md's [controller] example adds kv = 1000 s/m, velocity_filter_tau = 0.005 s,
friction_compensation = true.
"""

from __future__ import annotations

import dataclasses
import types

import pytest

from servopneu.controller import CascadeController, ControllerSettings, _kernel, settings
from servopneu.identify import RigFileError, load_rig_file
from servopneu.plant import Bundle, ParameterError

GAIN_FIELDS = ("KD", "lam", "Kp", "K", "kv", "velocity_filter_tau", "friction_compensation", "inverse_blend",
               "complementary_tau")


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


# ---------------------------------------------------------------------------- unknown keys


@pytest.mark.parametrize("data, wrong, closest", [
    ({"Kd": 80.0, "lamda": 5.0}, "Kd", "KD"),          # the example: the first in sorted order
    ({"lamda": 5.0}, "lamda", "lambda"),
    ({"KD": 40.0, "velocity_filter": 0.01}, "velocity_filter", "velocity_filter_tau"),
    ({"lam": 5.0}, "lam", "lambda"),                   # a mapping uses the rig file's key
    ({"modelbundle": "nominal.json"}, "modelbundle", "model_bundle"),
])
def test_unknown_key_in_a_mapping_names_the_closest_valid_key(bundle, data, wrong, closest):
    """Before: {"Kd": 80, "lamda": 5} silently ran with KD = 40, lambda = 20."""
    with pytest.raises(ParameterError) as info:
        CascadeController.from_settings(bundle, data)
    message = str(info.value)
    assert f"unknown key {wrong!r}" in message and f"did you mean {closest!r}?" in message
    assert "\n" not in message
    with pytest.raises(ParameterError, match=f"did you mean {closest!r}"):
        ControllerSettings.from_dict(data)


def test_unknown_attribute_of_an_object_names_the_closest_valid_key(bundle):
    with pytest.raises(ParameterError, match=r"unknown key 'Kd'; did you mean 'KD'\?"):
        CascadeController.from_settings(bundle, types.SimpleNamespace(Kd=80.0))

    @dataclasses.dataclass
    class Gains:
        KD: float = 80.0
        lamda: float = 5.0

    with pytest.raises(ParameterError, match=r"unknown key 'lamda'; did you mean 'lambda'\?"):
        CascadeController.from_settings(bundle, Gains())
    with pytest.raises(ParameterError, match="both 'lam' and 'lambda'"):
        CascadeController.from_settings(bundle, types.SimpleNamespace(**{"lam": 5.0, "lambda": 6.0}))
    with pytest.raises(ParameterError, match="expected a mapping or ControllerSettings, found int"):
        CascadeController.from_settings(bundle, 3)


def test_objects_with_valid_attributes_are_read(bundle):
    c = CascadeController.from_settings(bundle, types.SimpleNamespace(KD=80.0, lam=5.0))
    assert (c.KD, c.lam) == (80.0, 5.0)
    assert CascadeController.from_settings(bundle, ControllerSettings(KD=80.0, lam=5.0)) == c
    assert CascadeController.from_settings(bundle, c) == c
    assert CascadeController.from_settings(bundle, c.controller_settings()) == c


def test_unknown_key_in_a_rig_file_names_the_file_and_the_closest_key(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text("[controller]\nKD = 80.0\nlamda = 5.0\n")
    with pytest.raises(RigFileError) as info:
        load_rig_file(path)
    message = str(info.value)
    assert str(path) in message and "[controller]" in message
    assert "unknown key 'lamda'; did you mean 'lambda'?" in message


def test_value_errors_name_the_key_as_written(bundle, tmp_path):
    """lambda in a rig file or mapping, lam as the CascadeController argument."""
    with pytest.raises(ParameterError, match=r"^lambda: expected a positive finite number \[1/s\], found 0"):
        ControllerSettings(lam=0)
    with pytest.raises(ParameterError, match=r"^\[controller\] lambda: expected a positive finite number"):
        CascadeController.from_settings(bundle, {"lambda": -5.0})
    with pytest.raises(ParameterError, match=r"^lam: expected a positive finite number \[1/s\], found -5.0"):
        CascadeController(bundle, lam=-5.0)
    path = tmp_path / "rig.toml"
    path.write_text("[controller]\nlambda = -5.0\n")
    with pytest.raises(RigFileError, match=r"\[controller\] lambda: expected a positive finite number"):
        load_rig_file(path)


@pytest.mark.parametrize("value", [True, "40", float("nan"), float("inf"), 0.0, -1.0])
def test_every_gain_is_a_positive_finite_number(value):
    for key in ("KD", "lambda", "Kp", "K", "kv"):
        with pytest.raises(ParameterError, match=rf"\[controller\] {key}: expected a positive finite number"):
            ControllerSettings.from_dict({key: value})


# ---------------------------------------------------------------------------- defaults in one place


def test_defaults_are_the_papers_values():
    """The published gains, written out here independently of the module."""
    assert (settings.DEFAULT_KD, settings.DEFAULT_LAMBDA, settings.DEFAULT_KP, settings.DEFAULT_K) == (
        40.0, 20.0, 150.0, 2.22e-6)
    assert (settings.DEFAULT_KV, settings.DEFAULT_VELOCITY_FILTER_TAU, settings.DEFAULT_FRICTION_COMPENSATION) == (
        1000.0, 0.005, True)
    assert (settings.DEFAULT_INVERSE_BLEND, settings.DEFAULT_COMPLEMENTARY_TAU) == (5.0e5, 0.0)
    assert dict(settings.PAPER_GAINS) == {"KD": 40.0, "lam": 20.0, "Kp": 150.0, "K": 2.22e-6}


def test_controller_and_rig_file_defaults_are_the_settings_constants(bundle):
    constants = {"KD": settings.DEFAULT_KD, "lam": settings.DEFAULT_LAMBDA, "Kp": settings.DEFAULT_KP,
                 "K": settings.DEFAULT_K, "kv": settings.DEFAULT_KV,
                 "velocity_filter_tau": settings.DEFAULT_VELOCITY_FILTER_TAU,
                 "friction_compensation": settings.DEFAULT_FRICTION_COMPENSATION,
                 "inverse_blend": settings.DEFAULT_INVERSE_BLEND,
                 "complementary_tau": settings.DEFAULT_COMPLEMENTARY_TAU}
    c = CascadeController(bundle)
    assert {name: getattr(c, name) for name in GAIN_FIELDS} == constants
    assert ControllerSettings().gains() == constants
    assert CascadeController.from_settings(bundle, {}) == c
    assert c.controller_settings() == ControllerSettings()
    # and the class defaults themselves, not only their values after construction
    declared = {f.name: f.default for f in dataclasses.fields(CascadeController) if f.name in GAIN_FIELDS}
    assert declared == constants
    assert {f.name: f.default for f in dataclasses.fields(ControllerSettings) if f.name in GAIN_FIELDS} == constants


def test_identify_keeps_exporting_controller_settings():
    import servopneu.identify
    import servopneu.identify.logs.rigfile

    assert servopneu.identify.ControllerSettings is ControllerSettings
    assert servopneu.identify.logs.rigfile.ControllerSettings is ControllerSettings


# ---------------------------------------------------------------------------- model_bundle


def test_model_bundle_is_kept_as_a_string(bundle, tmp_path):
    s = ControllerSettings.from_dict({"KD": 30.0, "model_bundle": "nominal.json"})
    assert s.model_bundle == "nominal.json"
    assert s.to_dict()["model_bundle"] == "nominal.json"
    assert ControllerSettings.from_dict(s.to_dict()) == s
    assert "model_bundle" not in ControllerSettings().to_dict()
    # it names the controller's bundle, not a gain: the controller is the same without it
    assert CascadeController.from_settings(bundle, s) == CascadeController(bundle, KD=30.0)
    path = tmp_path / "rig.toml"
    path.write_text('[controller]\nmodel_bundle = "../bundles/nominal.json"\n')
    assert load_rig_file(path).controller.model_bundle == "../bundles/nominal.json"


@pytest.mark.parametrize("value", [3, 1.5, True, "", ["nominal.json"]])
def test_model_bundle_other_than_a_path_string_is_refused(value, tmp_path):
    with pytest.raises(ParameterError, match=r"\[controller\] model_bundle: expected the path of a bundle file"):
        ControllerSettings.from_dict({"model_bundle": value})
    path = tmp_path / "rig.toml"
    path.write_text("[controller]\nmodel_bundle = 3\n")
    with pytest.raises(RigFileError, match=r"\[controller\] model_bundle: expected .*found 3"):
        load_rig_file(path)


# ---------------------------------------------------------------------------- the kernel's record


def test_kernel_record_holds_each_value_under_its_name(bundle):
    c = CascadeController(bundle, KD=55.0, lam=12.0, complementary_tau=0.01, friction_compensation=False)
    rec = c.kernel_params()
    assert rec.shape == (1,) and rec.dtype == _kernel.CONTROLLER_DTYPE
    r, fr = bundle.rig, bundle.friction
    expected = {"KD": 55.0, "lam": 12.0, "Kp": c.Kp, "K": c.K, "kv": c.kv, "velocity_filter_tau": c.velocity_filter_tau,
                "friction_compensation": False, "inverse_blend": c.inverse_blend, "complementary_tau": 0.01,
                "M": r.moving_mass, "A": r.piston_area, "L": r.stroke, "V10": r.dead_volume_1, "V20": r.dead_volume_2,
                "r": r.heat_capacity_ratio, "rRT": r.heat_capacity_ratio * r.gas_constant * r.temperature,
                "sigma0": fr.sigma0, "sigma1": fr.sigma1, "sigma2": fr.sigma2, "Fc": fr.Fc, "Fs": fr.Fs, "vs": fr.vs}
    assert set(expected) == set(rec.dtype.names)
    for name, value in expected.items():
        assert rec[0][name] == value, name
    with pytest.raises(KeyError, match="missing"):
        _kernel.controller_record(KD=1.0)


def test_output_column_numbers_name_their_columns():
    """controller/loop.py reads kernel output columns by these names; each must point at its own column."""
    for i, name in enumerate(_kernel.OUTPUT_COLUMNS):
        assert getattr(_kernel, f"COL_{name.upper()}") == i
