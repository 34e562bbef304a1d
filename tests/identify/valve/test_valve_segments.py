"""Clamp check, step detection and noise estimates (segments.py) on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.datasets.rigs import quantise
from servopneu.identify.valve.segments import (
    ValveDataError,
    check_clamped,
    check_not_saturated,
    find_steps,
    noise_std,
)


def test_noise_std_ignores_a_ramp():
    rng = np.random.default_rng(1)
    t = np.arange(20000) * 1e-3
    x = 1e5 + 5e5 * t + rng.normal(0.0, 300.0, t.size)
    assert noise_std(x) == pytest.approx(300.0, rel=0.05)


def test_steps_split_only_at_real_changes_of_a_noisy_quantised_command():
    rng = np.random.default_rng(2)
    levels = [0.0, -5.0, 0.7, 5.0, -0.7]
    u = np.repeat(levels, 400) + rng.normal(0.0, 0.002, 2000)
    u = quantise(u + 10.0, 20.0 / 2**12, 20.0) - 10.0   # a 12-bit +-10 V DAC reading
    t = np.arange(u.size) * 1e-3
    steps, tol = find_steps(t, u, 0)
    assert [round(s.u, 2) for s in steps] == levels
    assert [s.i0 for s in steps] == [0, 400, 800, 1200, 1600]
    assert tol < 0.1
    # 30 dropped samples inside the third stretch split it in two (no derivative across a gap)
    keep = np.ones(u.size, dtype=bool)
    keep[1000:1030] = False
    steps, _ = find_steps(t[keep], u[keep], 0)
    assert [round(s.u, 2) for s in steps] == [0.0, -5.0, 0.7, 0.7, 5.0, -0.7]
    assert steps[3].t0 == pytest.approx(1.030)


def test_a_clamped_piston_passes_and_a_moving_one_is_named():
    rng = np.random.default_rng(3)
    t = np.arange(5000) * 1e-3
    y = quantise(0.25 + rng.normal(0.0, 2e-5, t.size), 1 / 2**16, 1.0)
    info = check_clamped(t, y, 1.0, "log a")
    assert info["y_clamp"] == pytest.approx(0.25, abs=2e-5)
    moved = y + np.where(t > 3.0, 0.5e-3, 0.0)  # slips 0.5 mm at t = 3 s
    with pytest.raises(ValveDataError, match=r"log b: the piston is not clamped: y moves 0\.\d+ mm from its initial 0\.25\d+ m, first at t = 3\.0\d\d s"):
        check_clamped(t, moved, 1.0, "log b")
    with pytest.raises(ValveDataError, match="motion log"):
        check_clamped(t, 0.1 + 0.1 * t, 1.0, "log c")


def test_a_pinned_pressure_sensor_is_saturated():
    rng = np.random.default_rng(4)
    t = np.arange(3000) * 1e-3
    p = quantise(np.linspace(1e5, 7e5, t.size) + rng.normal(0.0, 300.0, t.size), 1e6 / 2**16, 1e6)
    check_not_saturated("p1", p, t, "log a")   # noisy: never 15 equal readings at the top
    with pytest.raises(ValveDataError, match=r"p1 is saturated: it stays at its maximum 6\.0000 bar"):
        check_not_saturated("p1", np.minimum(p, 6e5), t, "log a")


def test_a_chamber_settled_at_supply_on_a_coarse_sensor_is_not_saturated():
    # a 0.01 bar sensor reads exactly 7.00 bar for seconds once the chamber has filled: physics, not a pinned sensor
    t = np.arange(3000) * 1e-3
    p = np.round(np.minimum(1e5 + 1e6 * t, 7e5) / 1e3) * 1e3
    check_not_saturated("p1", p, t, "log a", ends=(101325.0, 7e5))
    with pytest.raises(ValveDataError, match="saturated"):
        check_not_saturated("p1", np.minimum(p, 6e5), t, "log a", ends=(101325.0, 7e5))
