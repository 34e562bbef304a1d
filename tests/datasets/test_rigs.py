"""Synthetic rigs and their sensor model (datasets/rigs.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from servopneu.controller import CascadeController, closed_loop
from servopneu.datasets.rigs import RIGS, SensorModel, SyntheticRig, get_rig, quantise
from servopneu.plant import Bundle, ISO6358Valve
from servopneu.plant.errors import InputError
from servopneu.plant.valve import PAPER_NOMINAL_FLOW, PATHS, sonic_conductance_from_nominal_flow

N = 200_000  # samples for the noise statistics: relative std error of a std estimate ~ 1/sqrt(2N) = 0.16 %


def _frame(n: int, seed: int = 1) -> pd.DataFrame:
    """True signals spread over the ranges so that quantisation errors are uniform."""
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"t": np.arange(n) * 1e-3, "y": rng.uniform(0.05, 0.95, n),
                         "p1": rng.uniform(1.1e5, 6.9e5, n), "p2": rng.uniform(1.1e5, 6.9e5, n),
                         "ps": np.full(n, 7.0e5), "u": rng.uniform(-5, 5, n), "y_ref": rng.uniform(0, 1, n)})


@pytest.mark.parametrize("stroke", [1.0, 0.5])
def test_position_quantisation_step_is_stroke_over_65536(stroke):
    sensors = SensorModel.typical(stroke, position_std=0.0)
    assert sensors.position_lsb == stroke / 65536
    true = _frame(10_000).assign(y=lambda f: f.y * stroke)
    logged = sensors.apply(true, np.random.default_rng(0))
    codes = logged["y"].to_numpy() / sensors.position_lsb
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-6)      # readings sit on the ADC grid
    err = logged["y"].to_numpy() - true["y"].to_numpy()
    assert np.max(np.abs(err)) <= sensors.position_lsb / 2 * (1 + 1e-9)  # rounding, not truncation
    steps = np.unique(np.round(np.diff(np.sort(np.unique(logged["y"].to_numpy()))) / sensors.position_lsb))
    assert steps.min() == 1.0                                            # adjacent codes one lsb apart


def test_pressure_quantisation_is_16_bit_over_10_bar():
    sensors = SensorModel.typical(pressure_std=0.0, supply_std=0.0)
    assert sensors.pressure_lsb == pytest.approx(1e6 / 65536)
    true = _frame(10_000)
    logged = sensors.apply(true, np.random.default_rng(0))
    for name in ("p1", "p2", "ps"):
        err = logged[name].to_numpy() - true[name].to_numpy()
        assert np.max(np.abs(err)) <= sensors.pressure_lsb / 2 * (1 + 1e-9)


def test_adc_clips_at_its_range():
    x = np.array([-1e-3, 0.0, 0.5, 1.0, 1.2])
    out = quantise(x, 1 / 65536, 1.0)
    assert out[0] == 0.0 and out[-1] == out[-2] == 65535 / 65536


def test_noise_std_matches_the_settings_within_5_percent():
    sensors = SensorModel.typical(1.0)
    true = _frame(N)
    logged = sensors.apply(true, np.random.default_rng(42))
    for name, setting, lsb in (("y", sensors.position_std, sensors.position_lsb),
                               ("p1", sensors.pressure_std, sensors.pressure_lsb),
                               ("p2", sensors.pressure_std, sensors.pressure_lsb),
                               ("ps", sensors.supply_std, sensors.pressure_lsb)):
        err = logged[name].to_numpy() - true[name].to_numpy()
        std = float(np.std(err))
        assert abs(std / setting - 1) < 0.05, (name, std, setting)
        # and closer still to noise (+) uniform quantisation error, sqrt(sigma^2 + lsb^2/12)
        assert std == pytest.approx(math.sqrt(setting**2 + lsb**2 / 12), rel=0.01), name
        assert abs(float(np.mean(err))) < 5 * setting / math.sqrt(N), name


def test_command_and_reference_are_not_measured():
    true = _frame(1000)
    logged = SensorModel.typical().apply(true, np.random.default_rng(0))
    np.testing.assert_array_equal(logged["u"], true["u"])
    np.testing.assert_array_equal(logged["y_ref"], true["y_ref"])
    np.testing.assert_array_equal(logged["t"], true["t"])


def test_apply_is_seeded():
    true = _frame(1000)
    s = SensorModel.typical(pressure_offset_std=500.0)
    a = s.apply(true, np.random.default_rng(7))
    b = s.apply(true, np.random.default_rng(7))
    c = s.apply(true, np.random.default_rng(8))
    pd.testing.assert_frame_equal(a, b)
    assert not np.array_equal(a["p1"], c["p1"])


def test_slow_pressure_offset_is_a_gauss_markov_process():
    """Stationary std and exp(-lag/tau) correlation, over many independent sensors."""
    s = SensorModel.typical(pressure_offset_std=1000.0, pressure_offset_tau=2.0)
    dt = 1e-3
    t = np.arange(2001) * dt
    b = s.pressure_offsets(t, np.random.default_rng(3), sensors=3000)  # std estimates to ~1.3 %
    assert np.std(b[:, 0]) == pytest.approx(1000.0, rel=0.05)
    assert np.std(b[:, -1]) == pytest.approx(1000.0, rel=0.05)
    rho = np.corrcoef(b[:, 0], b[:, -1])[0, 1]  # one correlation time apart
    assert rho == pytest.approx(math.exp(-1.0), abs=0.06)
    # increments: sigma sqrt(1 - exp(-2 dt/tau)) per sample (31.6 Pa here; 5.8 Pa for the 60 s default)
    assert np.std(np.diff(b, axis=1)) == pytest.approx(1000.0 * math.sqrt(-math.expm1(-2 * dt / 2.0)), rel=0.05)
    assert not SensorModel.typical().pressure_offsets(t, np.random.default_rng(0)).any()


def test_sensor_model_rejects_bad_settings():
    with pytest.raises(InputError, match=r"^sensors.position_std: expected a non-negative finite number \[m\], found -1.0$"):
        SensorModel(position_std=-1.0)
    with pytest.raises(InputError, match=r"^sensors.supply_std: expected a non-negative finite number \[Pa\], found nan$"):
        SensorModel(supply_std=float("nan"))
    with pytest.raises(InputError, match=r"^sensors.pressure_full_scale: expected a positive finite number \[Pa\], found 0.0$"):
        SensorModel(pressure_full_scale=0.0)
    with pytest.raises(InputError, match=r"^sensors.pressure_offset_tau: expected a positive finite number \[s\], found '60'$"):
        SensorModel(pressure_offset_tau="60")
    with pytest.raises(InputError, match="position_bits"):
        SensorModel(position_bits=0)


def test_closed_loop_log_is_what_the_controller_read():
    rig = get_rig("paper")
    ctrl = CascadeController(rig.controller_bundle, friction_compensation=False)
    result = closed_loop(rig.truth, ctrl, "paper-sine", 0.5, noise=rig.sensors.closed_loop_noise(), seed=3)
    logged = rig.sensors.log_closed_loop(result, rig.truth.rig.supply_pressure, np.random.default_rng(0))
    assert list(logged.columns) == ["t", "y", "p1", "p2", "ps", "u", "y_ref"]
    for name in ("y", "p1", "p2"):
        np.testing.assert_array_equal(logged[name], result[f"{name}_meas"])
    assert np.std(logged["ps"] - 7e5) == pytest.approx(rig.sensors.supply_std, rel=0.15)


def test_rig_registry():
    assert set(RIGS) == {"paper", "iso-valve", "sticky"}
    for name, factory in RIGS.items():
        rig = factory()
        assert isinstance(rig, SyntheticRig) and rig.name == name
        assert rig.sensors.position_lsb == rig.truth.rig.stroke / 65536
    with pytest.raises(TypeError):
        RIGS["other"] = RIGS["paper"]  # type: ignore[index]
    with pytest.raises(InputError, match="known rigs: paper, iso-valve, sticky"):
        get_rig("nope")


def test_paper_rig_truth_is_the_paper_bundle():
    rig = get_rig("paper")
    assert rig.truth == Bundle.paper()
    assert rig.controller_bundle == Bundle.paper()


def test_iso_valve_rig_differs_in_the_valve_only():
    rig = get_rig("iso-valve")
    paper = Bundle.paper()
    assert isinstance(rig.truth.valve, ISO6358Valve)
    assert rig.truth.rig == paper.rig and rig.truth.friction == paper.friction
    C = sonic_conductance_from_nominal_flow(PAPER_NOMINAL_FLOW, 0.4)
    ratios = [rig.truth.valve.paths[p]["C"].value / C for p in PATHS]
    np.testing.assert_allclose(ratios, [1.1, 0.9, 0.9, 1.1], rtol=1e-12)
    assert all(rig.truth.valve.paths[p]["b"].value == 0.4 for p in PATHS)
    assert rig.controller_bundle == paper  # the lab runs the nominal valve map


def test_sticky_rig_friction_and_mass():
    rig = get_rig("sticky")
    paper = Bundle.paper().friction
    f = rig.truth.friction
    for name in ("Fc", "Fs", "sigma2"):
        assert getattr(f, name) == pytest.approx(1.3 * getattr(paper, name), rel=1e-9)
    assert f.vs == 0.01 and f.is_passive()
    assert rig.truth.rig.moving_mass == 4.4
    # the lab knows its geometry and mass, not its friction or valve
    assert rig.controller_bundle.rig == rig.truth.rig
    assert rig.controller_bundle.friction == paper
    assert rig.sensors.pressure_offset_std > 0
