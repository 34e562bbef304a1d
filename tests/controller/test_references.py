"""Reference trajectories of the paper's Experimental Results (eqs 55-56 and the sine).

Eq. 55 as printed peaks at 0.3; docs/explanation/pitfalls.md#in-the-paper) normalises it so that the
trajectory is continuous from 0.05 m to 0.95 m: y_d = 0.05 + 0.9 s(t/2) with the 7th-order
smooth step s(tau) = -20 tau^7 + 70 tau^6 - 84 tau^5 + 35 tau^4 (= eq. 55 / 0.3).
The stability assumption (paper, "Stability Analysis") needs y_d and its derivatives up to
3rd order bounded, so the first three derivatives must also be continuous at the joints.
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import PaperPolynomial, PaperSine, make_reference, smooth_step
from servopneu.plant import InputError

#: Relative tolerance of a derivative against a central finite difference of the level below.
FD_RTOL = 1e-4


def eq55_printed(t):
    """Eq. 55 exactly as printed in the paper [m]: -6 t^7 + 21 t^6 - 25.2 t^5 + 10.5 t^4."""
    return -6 * t**7 + 21 * t**6 - 25.2 * t**5 + 10.5 * t**4


def central_difference(f, t, h):
    """(f(t + h) - f(t - h)) / 2h for a function returning the (4, N) derivative stack."""
    return (f(t + h) - f(t - h)) / (2 * h)


# ---------------------------------------------------------------------------- smooth step


def test_smooth_step_is_eq55_divided_by_0_3():
    """s(tau) = eq. 55 / 0.3 on [0, 1] (docs/explanation/pitfalls.md#in-the-paper pitfall: the printed eq. 55 peaks at 0.3)."""
    tau = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(smooth_step(tau)[0], eq55_printed(tau) / 0.3, rtol=1e-12, atol=1e-14)
    assert eq55_printed(1.0) == pytest.approx(0.3)


def test_smooth_step_end_values_and_flat_ends():
    """s(0) = 0, s(1) = 1, derivatives 1-3 vanish at both ends and outside (clipped) [-]."""
    s = smooth_step(np.array([-0.5, 0.0, 1.0, 1.5]))
    np.testing.assert_array_equal(s[0], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(s[1:], np.zeros((3, 4)))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_smooth_step_derivatives_match_finite_differences(order):
    """d^k s/dtau^k against central differences of d^(k-1) s (relative 1e-4 of the derivative's peak)."""
    tau = np.linspace(0.01, 0.99, 197)
    h = 1e-5
    fd = central_difference(smooth_step, tau, h)[order - 1]
    exact = smooth_step(tau)[order]
    np.testing.assert_allclose(exact, fd, rtol=0, atol=FD_RTOL * np.max(np.abs(exact)))


def test_smooth_step_peak_slope_is_35_over_16():
    """max ds/dtau = 140 tau^3 (1 - tau)^3 at tau = 1/2 is 35/16 [-]."""
    tau = np.linspace(0.0, 1.0, 100001)
    d1 = smooth_step(tau)[1]
    assert d1.max() == pytest.approx(35 / 16, rel=1e-9)
    assert tau[np.argmax(d1)] == pytest.approx(0.5, abs=1e-5)


# ---------------------------------------------------------------------------- polynomial


@pytest.fixture(scope="module")
def poly():
    return make_reference("paper-polynomial", 1.0)


def test_polynomial_name_and_type(poly):
    assert isinstance(poly, PaperPolynomial)
    assert poly.name == "paper-polynomial"
    assert poly.period == 8.0


@pytest.mark.parametrize("t, expected", [
    (0.0, 0.05), (1.0, 0.5), (2.0, 0.95), (3.0, 0.95), (3.999, 0.95), (5.0, 0.5), (6.0, 0.05),
    (7.0, 0.05), (7.999, 0.05), (8.0, 0.05), (10.0, 0.95), (14.0, 0.05),
])
def test_polynomial_levels(poly, t, expected):
    """Eq. 56: 0.05 m at t = 0, 0.95 m at 2 s held until 4 s, back to 0.05 m at 6 s, period 8 s [m]."""
    assert poly.evaluate(t)[0, 0] == pytest.approx(expected, abs=1e-12)


def test_polynomial_rise_is_normalised_eq55(poly):
    """On 0 <= t < 2: y_d = 0.05 + eq55(t/2)/0.3 * 0.9 [m]; on 4 <= t < 6 the mirror image (eq. 56)."""
    t = np.linspace(0.0, 1.999, 400)
    np.testing.assert_allclose(poly.evaluate(t)[0], 0.05 + 0.9 * eq55_printed(t / 2) / 0.3, atol=1e-12)
    np.testing.assert_allclose(poly.evaluate(t + 4.0)[0], 0.95 - 0.9 * eq55_printed(t / 2) / 0.3, atol=1e-12)


def test_polynomial_is_periodic(poly):
    """y_d(t + 8 s) = y_d(t) with all derivatives (eq. 56, "and so on")."""
    t = np.linspace(0.0, 7.99, 800)
    np.testing.assert_allclose(poly.evaluate(t + 8.0), poly.evaluate(t), atol=1e-9)
    np.testing.assert_allclose(poly.evaluate(t + 16.0), poly.evaluate(t), atol=1e-9)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_polynomial_derivatives_match_finite_differences(poly, order):
    """d^k y_d/dt^k against central differences of d^(k-1) y_d over two periods, across all joints
    (t = 0, 2, 4, 6, 8 ... s); relative 1e-4 of the derivative's peak [m/s^k]."""
    t = np.linspace(0.0005, 15.9995, 16000)
    h = 1e-5
    fd = central_difference(poly.evaluate, t, h)[order - 1]
    exact = poly.evaluate(t)[order]
    np.testing.assert_allclose(exact, fd, rtol=0, atol=FD_RTOL * np.max(np.abs(exact)))


@pytest.mark.parametrize("joint", [2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0])
def test_polynomial_continuous_at_joints(poly, joint):
    """y_d and its first three derivatives are continuous at each joint of eq. 56 (assumption of the
    Stability Analysis: y_d bounded up to 3rd order): left and right limits agree."""
    eps = 1e-7
    left = poly.evaluate(joint - eps)[:, 0]
    right = poly.evaluate(joint + eps)[:, 0]
    at = poly.evaluate(joint)[:, 0]
    # per-order scale: peak of |d^k y_d/dt^k| over a period (m, m/s, m/s^2, m/s^3)
    peak = np.max(np.abs(poly.evaluate(np.arange(0.0, 8.0, 1e-3))), axis=1)
    for k in range(4):
        assert abs(left[k] - right[k]) <= 1e-5 * peak[k], (k, left[k], right[k])
        assert abs(at[k] - left[k]) <= 1e-5 * peak[k], (k, at[k], left[k])
    np.testing.assert_array_equal(at[1:], 0.0)  # the joints are rest points: flat to 3rd order


def test_polynomial_peak_velocity(poly):
    """max |dy_d/dt| = 0.9 m * (35/16) / 2 s = 0.984 m/s at mid-transition (t = 1, 5 s).

    (0.9 * 35/16 is the peak of dy_d/dtau; the chain rule through tau = t/2 halves it.)"""
    t = np.arange(0.0, 8.0, 1e-4)
    v = poly.evaluate(t)[1]
    assert np.max(np.abs(v)) == pytest.approx(0.9 * 35 / 16 / 2, rel=1e-9)
    assert poly.evaluate(1.0)[1, 0] == pytest.approx(0.9 * 35 / 32, rel=1e-12)
    assert poly.evaluate(5.0)[1, 0] == pytest.approx(-0.9 * 35 / 32, rel=1e-12)


def test_polynomial_scales_with_stroke():
    """make_reference keeps the paper's 5 % / 95 % of the stroke for another rig (here L = 0.5 m)."""
    ref = make_reference("paper-polynomial", 0.5)
    np.testing.assert_allclose(ref.evaluate([0.0, 2.0])[0], [0.025, 0.475], atol=1e-12)


# ---------------------------------------------------------------------------- sine


@pytest.fixture(scope="module")
def sine():
    return make_reference("paper-sine", 1.0)


def test_sine_parameters(sine):
    """Paper: y_max = 0.45 m, omega = 2 rad/s; centred at mid-stroke (0.5 m) so it stays in the stroke."""
    assert isinstance(sine, PaperSine)
    assert (sine.amplitude, sine.omega, sine.centre) == (0.45, 2.0, 0.5)
    t = np.linspace(0.0, 2 * np.pi, 10001)
    y = sine.evaluate(t)[0]
    assert y.max() == pytest.approx(0.95, abs=1e-6)
    assert y.min() == pytest.approx(0.05, abs=1e-6)
    np.testing.assert_allclose(y, 0.5 + 0.45 * np.sin(2 * t), atol=1e-12)


def test_sine_derivatives_closed_form(sine):
    """dy = a w cos(w t), ddy = -a w^2 sin(w t), dddy = -a w^3 cos(w t) [m/s^k]."""
    t = np.linspace(0.0, 10.0, 1001)
    a, w = 0.45, 2.0
    expected = np.array([0.5 + a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t),
                         -a * w**3 * np.cos(w * t)])
    np.testing.assert_allclose(sine.evaluate(t), expected, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_sine_derivatives_match_finite_differences(sine, order):
    t = np.linspace(0.0, 10.0, 1001)
    fd = central_difference(sine.evaluate, t, 1e-5)[order - 1]
    exact = sine.evaluate(t)[order]
    np.testing.assert_allclose(exact, fd, rtol=0, atol=FD_RTOL * np.max(np.abs(exact)))


def test_reference_shapes():
    """evaluate returns (4, N) for an array and (4, 1) for a scalar."""
    for ref in (PaperPolynomial(), PaperSine()):
        assert ref.evaluate(np.zeros(7)).shape == (4, 7)
        assert ref.evaluate(0.3).shape == (4, 1)


@pytest.mark.parametrize("make, key", [
    (lambda: PaperPolynomial(rise=0.0), "rise"), (lambda: PaperPolynomial(hold=-1.0), "hold"),
    (lambda: PaperPolynomial(low=float("nan")), "low"), (lambda: PaperSine(amplitude=-0.1), "amplitude"),
    (lambda: PaperSine(omega=float("inf")), "omega"), (lambda: PaperSine(centre="0.5"), "centre"),
])
def test_reference_parameters_are_checked_when_made(make, key):
    """A zero rise time used to divide by zero only when sampled; now the parameter is named at once."""
    with pytest.raises(InputError, match=rf"^reference\.{key}: expected"):
        make()


# ---------------------------------------------------------------------------- step train (presliding steps)

@pytest.mark.parametrize("order", [1, 2, 3])
def test_step_train_derivatives_match_finite_differences(order):
    """Each step is amplitude s((t - t0)/rise) (eq. 55's smooth step): its derivatives against central
    differences of the level below, relative 1e-4 of the derivative's peak."""
    from servopneu.controller import StepTrain

    ref = StepTrain(0.5, 3e-4, rise=0.02, hold=0.1, steps=4, lead=0.05)
    t = np.linspace(0.0, ref.duration, 20001)[1:-1]
    exact = ref.evaluate(t)[order]
    fd = central_difference(ref.evaluate, t, 1e-7)[order - 1]
    np.testing.assert_allclose(exact, fd, rtol=0, atol=FD_RTOL * np.max(np.abs(exact)))


def test_step_train_levels_and_timing():
    """Up to centre + amplitude and back, alternately; each step takes rise, then holds; peak speed
    35/16 amplitude/rise (the smooth step's peak slope)."""
    from servopneu.controller import StepTrain

    ref = StepTrain(0.4, 2e-4, rise=0.01, hold=0.2, steps=3, lead=0.5)
    assert ref.duration == pytest.approx(0.5 + 3 * 0.21)
    y = ref.evaluate(np.array([0.0, 0.5, 0.51, 0.71, 0.72, 0.92, 0.93, 2.0]))[0]
    np.testing.assert_allclose(y, [0.4, 0.4, 0.4002, 0.4002, 0.4, 0.4, 0.4002, 0.4002], atol=1e-15)
    v = ref.evaluate(np.linspace(0.5, 0.51, 1001))[1]
    assert v.max() == pytest.approx(35 / 16 * 2e-4 / 0.01, rel=1e-6)


@pytest.mark.parametrize("kwargs, key", [({"amplitude": -1e-4}, "reference.amplitude"),
                                         ({"rise": 0.0}, "reference.rise"), ({"steps": 0}, "reference.steps"),
                                         ({"hold": float("nan")}, "reference.hold")])
def test_step_train_rejects_bad_values(kwargs, key):
    from servopneu.controller import StepTrain

    with pytest.raises(InputError, match=key):
        StepTrain(**{"centre": 0.5, "amplitude": 3e-4, **kwargs})
