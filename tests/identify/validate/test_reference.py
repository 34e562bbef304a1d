"""The reference rebuilt from logged y_ref samples, and the sensor model estimated from a log,
against analytic signals with known noise (seeded)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from servopneu.identify.validate.reference import fit_reference, white_noise_std
from servopneu.identify.validate.replay import estimate_sensors, quantisation_step, to_grid

T = np.arange(8000) * 1e-3


def _sine(t):
    """The paper's sine, 0.5 + 0.45 sin(2 t) m, and its three derivatives."""
    a, w = 0.45, 2.0
    return np.array([0.5 + a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t),
                     -a * w**3 * np.cos(w * t)])


def test_clean_reference_derivatives_match_the_analytic_ones():
    ref = fit_reference(T, _sine(T)[0], T, "log x")
    truth = _sine(T)
    inner = slice(100, -100)
    err = np.sqrt(np.mean((ref.samples[:, inner] - truth[:, inner]) ** 2, axis=1))
    # velocity to 1e-6 of its 0.9 m/s peak, acceleration to 1e-4 of 1.8 m/s^2
    assert err[1] < 1e-6 and err[2] < 2e-4 and err[3] < 1e-2
    assert ref.warnings == ()


@pytest.mark.parametrize("sigma", [5e-5, 5e-3])
def test_noisy_reference_is_smoothed_and_its_error_stated(sigma):
    rng = np.random.default_rng(3)
    noisy = _sine(T)[0] + rng.normal(0.0, sigma, T.size)
    ref = fit_reference(T, noisy, T, "log x")
    assert ref.noise == pytest.approx(sigma, rel=0.1)
    true_err = np.sqrt(np.mean((ref.samples[:, 200:-200] - _sine(T)[:, 200:-200]) ** 2, axis=1))
    # raw differences would give sigma * sqrt(2) / 1 ms = 1400 sigma [m/s]; the spline does ~100x better
    assert true_err[1] < 14 * sigma
    # the stated error (all samples vs every second one) is of the order of the true one: 0.5-6x
    for k in (1, 2):
        assert 0.5 * true_err[k] <= ref.errors[k] <= 6 * true_err[k], (k, true_err[k], ref.errors[k])


def test_very_noisy_reference_warns():
    rng = np.random.default_rng(4)
    noisy = _sine(T)[0] + rng.normal(0.0, 5e-2, T.size)
    ref = fit_reference(T, noisy, T, "log x")
    assert any("too noisy or too coarse" in w and w.startswith("log x") for w in ref.warnings)
    assert fit_reference(T, _sine(T)[0] + rng.normal(0.0, 5e-5, T.size), T, "log x").warnings == ()


def test_held_reference_warns_coarse():
    held = _sine(np.floor(T / 0.02) * 0.02)[0]      # updated at 50 Hz, logged at 1 kHz
    ref = fit_reference(T, held, T, "log x")
    assert any("coarse" in w for w in ref.warnings)


def test_too_few_samples_is_bad_input():
    with pytest.raises(ValueError, match="log x: y_ref: expected at least 12 samples"):
        fit_reference(T[:5], _sine(T[:5])[0], T[:5], "log x")


def test_white_noise_estimate_on_a_smooth_signal():
    rng = np.random.default_rng(5)
    x = 4e5 + 1e5 * np.sin(3 * T) + rng.normal(0.0, 300.0, T.size)
    assert white_noise_std(x, 11) == pytest.approx(300.0, rel=0.05)


def test_sensor_model_recovers_noise_and_adc_steps():
    rng = np.random.default_rng(6)
    q_y, q_p = 1.0 / 2**16, 1e6 / 2**16

    def adc(x, q):
        return q * np.floor(x / q + 0.5)

    frame = pd.DataFrame({"t": T, "y": adc(0.5 + 0.3 * np.sin(T) + rng.normal(0, 2e-5, T.size), q_y),
                          "p1": adc(4e5 + 5e4 * np.sin(2 * T) + rng.normal(0, 300, T.size), q_p),
                          "p2": adc(4e5 - 5e4 * np.sin(2 * T) + rng.normal(0, 300, T.size), q_p)})
    noise, numbers = estimate_sensors(frame)
    assert numbers["position_lsb"] == pytest.approx(q_y, rel=1e-9)
    assert numbers["pressure_lsb"] == pytest.approx(q_p, rel=1e-9)
    assert noise.position_std == pytest.approx(2e-5, rel=0.1)
    assert noise.pressure_std == pytest.approx(300.0, rel=0.1)


def test_unquantised_signal_has_no_adc_step():
    rng = np.random.default_rng(7)
    assert quantisation_step(rng.normal(0.0, 1.0, 1000)) == 0.0


def test_grid_interpolates_a_jittered_log_onto_the_control_ticks():
    rng = np.random.default_rng(8)
    t = np.sort(T + rng.uniform(-3e-4, 3e-4, T.size))
    t -= t[0]
    frame = pd.DataFrame({"t": t, "y": 0.5 + 0.1 * t, "p1": 4e5, "p2": 4e5, "u": 0.0, "y_ref": 0.5 + 0.1 * t})
    grid = to_grid(frame, 1e-3)
    assert np.allclose(np.diff(grid.t), 1e-3)
    assert np.allclose(grid.signals["y"], 0.5 + 0.1 * grid.t, atol=1e-12)
