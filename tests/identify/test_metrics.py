"""Metrics against analytic results: RMS of a sine, fit % of perfect and mean predictions, the
whiteness band of seeded white noise (binomial tolerance), holds of the paper's polynomial."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servopneu.controller.references import PaperPolynomial
from servopneu.identify.metrics import (
    Z99,
    Hold,
    MetricsError,
    TrackingErrors,
    fit_percent,
    fraction_outside_band,
    nrmse,
    residual_autocorrelation,
    rms,
    steady_state_errors,
    tracking_errors,
)
from servopneu.plant.errors import InputError


def test_rms_of_a_sine_is_amplitude_over_sqrt2():
    """Over whole periods, uniformly sampled (end excluded): exact up to rounding."""
    t = np.arange(4000) * 1e-3          # 4 s = 4 periods of 1 Hz
    assert rms(0.3 * np.sin(2 * np.pi * t + 0.4)) == pytest.approx(0.3 / math.sqrt(2), rel=1e-12)
    assert rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5), rel=1e-15)


def test_fit_percent_perfect_mean_and_half():
    y = np.sin(np.linspace(0, 7, 500)) + 0.2
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full_like(y, y.mean())) == pytest.approx(0.0, abs=1e-12)
    # yhat = mean + (y - mean)/2 leaves half the deviation: NRMSE 0.5, fit 50 %
    assert nrmse(y, y.mean() + 0.5 * (y - y.mean())) == pytest.approx(0.5, rel=1e-12)
    assert fit_percent(y, y.mean() + 0.5 * (y - y.mean())) == pytest.approx(50.0, rel=1e-12)
    assert fit_percent(y, -y) < 0          # worse than the mean


def test_fit_percent_rejects_constant_and_mismatched():
    with pytest.raises(MetricsError, match=r"measured: expected a signal that varies, found all 3 samples equal to 2.0"):
        fit_percent([2.0, 2.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(MetricsError, match=r"predicted: expected 3 samples \(as the first argument\), found 2"):
        fit_percent([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(MetricsError, match=r"predicted: expected finite values, found nan at index 1"):
        fit_percent([1.0, 2.0, 3.0], [1.0, math.nan, 3.0])
    assert issubclass(MetricsError, InputError)


def test_tracking_errors_over_a_stated_window():
    t = np.arange(16000) * 1e-3
    y_ref = 0.5 + 0.45 * np.sin(2 * t)
    e = np.where(t < 8.0, 0.01, 0.002 * np.sin(2 * np.pi * t))        # start-up error, then a 1 Hz sine
    te = tracking_errors(t, y_ref + e, y_ref, window=(8.0, 16.0))
    assert isinstance(te, TrackingErrors)
    assert te.n == 8000 and te.window == (8.0, 16.0)
    assert te.rms == pytest.approx(0.002 / math.sqrt(2), rel=1e-9)
    assert te.max_abs == pytest.approx(0.002, rel=1e-6)
    assert te.mean == pytest.approx(0.0, abs=1e-12)
    # windows are [t0, t1): two halves share no sample and together give the whole
    a = tracking_errors(t, y_ref + e, y_ref, window=(0.0, 8.0))
    assert a.n + te.n == 16000 and a.rms == pytest.approx(0.01, rel=1e-12)
    assert tracking_errors(t, y_ref + e, y_ref, window=(8.0, math.inf)).n == 8000
    # closed="both" includes the end sample
    assert tracking_errors(t, y_ref + e, y_ref, window=(8.0, 15.999), closed="both").n == 8000
    assert tracking_errors(t, y_ref + e, y_ref, window=(8.0, 15.999)).n == 7999
    # the sign is y - y_ref: a lagging piston below the reference is a negative mean
    assert tracking_errors(t, y_ref - 0.001, y_ref, window=(0.0, 1.0)).mean == pytest.approx(-0.001)


@pytest.mark.parametrize("window, match", [
    ((20.0, 30.0), r"window \[20, 30\) s: contains no samples \(samples span 0 to 9.999 s\)"),
    ((5.0, 5.0), r"window end: expected a finite number in \(5, inf\) \[s\], found 5.0"),
    ((math.nan, 5.0), r"window start: expected a finite number \[s\], found nan"),
    (5.0, r"window: expected \(t0, t1\) \[s\], found 5.0"),
])
def test_tracking_window_errors(window, match):
    t = np.arange(10000) * 1e-3
    with pytest.raises(MetricsError, match=match):
        tracking_errors(t, t, t, window=window)


def test_tracking_errors_reject_nan_samples():
    t = np.arange(10) * 0.1
    y = np.zeros(10)
    y[4] = math.nan
    with pytest.raises(MetricsError, match=r"y: expected finite values, found nan at index 4 \(1 in all\)"):
        tracking_errors(t, y, np.zeros(10), window=(0.0, 1.0))


def test_steady_state_errors_at_the_paper_polynomial_holds():
    """Eq. 55-56 (normalised): holds at 0.95 m from 2 s and at 0.05 m from 6 s, every 8 s. The smooth
    step's first three derivatives vanish at its ends, so within 1 µm the hold begins ~20 ms early."""
    t = np.arange(16000) * 1e-3
    y_ref = PaperPolynomial().evaluate(t)[0]
    # a known error: +1 mm while the reference is high, -2 mm while it is low
    e = np.where(y_ref > 0.5, 1e-3, -2e-3)
    holds = steady_state_errors(t, y_ref + e, y_ref)
    assert [round(h.y_ref, 6) for h in holds] == [0.95, 0.05, 0.95, 0.05]
    for h, start in zip(holds, (2.0, 6.0, 10.0, 14.0)):
        assert isinstance(h, Hold)
        assert start - 0.05 < h.t0 <= start and h.t1 >= min(start + 2.0, 15.999) - 1e-9
        assert h.mean_error == pytest.approx(1e-3 if h.y_ref > 0.5 else -2e-3, rel=1e-9)
        assert h.n == int(round((h.t1 - h.t0 - 0.25) / 1e-3)) + 1     # settle 0.25 s left out


def test_steady_state_settle_excludes_the_transient():
    t = np.arange(3000) * 1e-3
    y_ref = np.where(t < 1.0, 0.0, 0.5)
    y = y_ref + np.where(t < 1.0, 0.0, 0.01 * np.exp(-(t - 1.0) / 0.02))   # 10 mm decaying, tau 20 ms
    late = steady_state_errors(t, y, y_ref, min_hold=0.9, settle=0.5)
    assert [(h.t0, h.t1) for h in late] == [(0.0, 0.999), (1.0, 2.999)]
    assert abs(late[1].mean_error) < 0.01 * math.exp(-25) * 1.01
    early = steady_state_errors(t, y, y_ref, settle=0.0)
    # mean of 10 mm exp(-t/20 ms) over 2 s sampled at 1 ms: ~ 10 mm * 20 ms / 2 s (= 0.1 mm)
    assert early[1].mean_error == pytest.approx(0.01 * (1 / (1 - math.exp(-0.05))) / 2000, rel=1e-6)
    # a hold shorter than min_hold is not one
    assert steady_state_errors(t, y, y_ref, min_hold=1.5, settle=0.0)[0].t0 == 1.0


def test_steady_state_bad_settings():
    t = np.arange(100) * 0.01
    with pytest.raises(MetricsError, match=r"settle: expected a finite number in \[0, 0.5\) \[s\], found 0.5"):
        steady_state_errors(t, t, t, settle=0.5)
    with pytest.raises(MetricsError, match=r"t: expected increasing sample times, found t\[3\] = 0.01 after 0.02"):
        steady_state_errors(np.r_[0.0, 0.01, 0.02, 0.01], np.zeros(4), np.zeros(4))


def test_white_noise_is_inside_the_99_percent_band_about_99_percent_of_the_time():
    """Seeded N(0, 1), N = 20000, lags 1..2000: the number outside ±2.576/√N is Binomial(2000, 0.01)
    (mean 20, sd 4.45); accepted within 4 sd: 2..37 lags."""
    e = np.random.default_rng(20261216).standard_normal(20000)
    lags, acf, band = residual_autocorrelation(e, 2000)
    np.testing.assert_array_equal(lags, np.arange(2001))
    assert acf[0] == 1.0
    assert band == pytest.approx(Z99 / math.sqrt(20000), rel=1e-15) and Z99 == pytest.approx(2.576, abs=5e-4)
    outside = fraction_outside_band(acf, band) * 2000
    assert 20 - 4 * 4.45 <= outside <= 20 + 4 * 4.45
    # the FFT estimate equals the direct sum (1/N) Σ e(t) e(t+k) / R(0)
    direct = np.array([e[: e.size - k] @ e[k:] for k in (1, 7, 2000)]) / (e @ e)
    np.testing.assert_allclose(acf[[1, 7, 2000]], direct, rtol=1e-9, atol=1e-14)


def test_coloured_residual_fails_the_whiteness_test():
    """AR(1) with phi = 0.6: acf[k] = 0.6^k; far more than 1 % of the first lags lie outside the band."""
    rng = np.random.default_rng(5)
    w = rng.standard_normal(20000)
    e = np.empty_like(w)
    e[0] = w[0]
    for i in range(1, w.size):
        e[i] = 0.6 * e[i - 1] + w[i]
    lags, acf, band = residual_autocorrelation(e, 20)
    assert acf[1] == pytest.approx(0.6, abs=3 / math.sqrt(20000))
    assert acf[2] == pytest.approx(0.36, abs=4 / math.sqrt(20000))
    assert fraction_outside_band(acf, band) > 0.2


def test_autocorrelation_bad_input():
    with pytest.raises(MetricsError, match=r"max_lag: expected an integer in \[1, 9\] \(the residual has 10 samples\), found 10"):
        residual_autocorrelation(np.ones(10), 10)
    with pytest.raises(MetricsError, match=r"residual: expected a non-zero residual"):
        residual_autocorrelation(np.zeros(10), 3)
    with pytest.raises(MetricsError, match=r"acf: expected lags 0..max_lag"):
        fraction_outside_band([1.0], 0.1)
