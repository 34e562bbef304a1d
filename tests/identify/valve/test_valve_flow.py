"""The differentiator and q = V/(r R T) dp/dt (flow.py) against analytic values."""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.identify.valve.flow import Differentiator, mass_flow_from_pressure, savgol_noise_gain
from servopneu.plant.errors import InputError


def test_derivative_is_exact_and_centred_on_a_cubic():
    # a local cubic reproduces a cubic exactly: no lag, no bias (interior samples)
    d = Differentiator.from_time(0.021, 1e-3, polyorder=3)
    t = np.arange(500) * 1e-3
    p = 2e5 + 3e5 * t - 4e5 * t**2 + 1e5 * t**3
    dp = d.derivative(p)
    exact = 3e5 - 8e5 * t + 3e5 * t**2
    np.testing.assert_allclose(dp[d.half:-d.half], exact[d.half:-d.half], rtol=1e-9, atol=1e-6)
    assert d.window == 21 and d.half == 10 and d.to_dict()["lag_s"] == 0.0


def test_noise_gain_matches_monte_carlo():
    # std of the dp/dt estimate of white noise / its std: the stated gain within 3 % (20000 samples)
    d = Differentiator.from_time(0.015, 1e-3, polyorder=2)
    noise = np.random.default_rng(7).normal(0.0, 300.0, 20000)
    measured = np.std(d.derivative(noise)[d.half:-d.half]) / 300.0
    assert measured == pytest.approx(d.noise_gain, rel=0.03)
    # local quadratic slope at the centre = local line: gain sqrt(12 / (N (N^2 - 1))) / dt
    n = 15
    assert savgol_noise_gain(n, 2, 1e-3) == pytest.approx(np.sqrt(12 / (n * (n * n - 1))) / 1e-3, rel=1e-9)


def test_mass_flow_of_a_closed_chamber():
    # eq. 2 at y' = 0: 1 bar/s in 1 L with r R T = 1.4 * 286.9 * 293.15 J/kg
    rRT = 1.4 * 286.9 * 293.15
    assert mass_flow_from_pressure(1e5, 1e-3, rRT) == pytest.approx(1e5 * 1e-3 / rRT, rel=1e-12)


def test_window_must_fit_the_polynomial():
    with pytest.raises(InputError, match="odd number"):
        Differentiator(20, 3, 1e-3)
    with pytest.raises(InputError, match="window"):
        Differentiator.from_time(-1.0, 1e-3)
