"""Closed-loop tracking of the paper's Experimental Results, in simulation.

Controller and plant are both ``Bundle.paper()`` (parameters known exactly, the Theorem's "ideal
case"); gains are the paper's (KD = 40, lambda = 20, Kp = 150, K = 2.22e-6) with kv = 1000 s/m and the
5 ms velocity filter (docs/reference/rig-file.md [controller] defaults). Trajectories: the polynomial of eqs 55-56
(normalised, 8 s period) and the sine 0.5 + 0.45 sin(2t) m, both 16 s.

Tolerances (paper Figs 4-6, 8-10 show errors of a few mm with compensation and a steady error several
times larger without): with compensation the polynomial's RMS error over the second cycle and its mean
error while holding at 0.95 m are < 2 mm, the sine's RMS after the first 2 s < 3 mm; without
compensation the holding error is >= 3x the compensated one. The same limits hold with
``SensorNoise.typical()`` (seeded).
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import CascadeController, SensorNoise, closed_loop, tracking_error
from servopneu.identify.metrics import rms as rms_of
from servopneu.identify.metrics import tracking_errors
from servopneu.plant import Bundle, StabilityWarning

T_END = 16.0
NOISE_SEED = 12345

RMS_POLY_LIMIT = 2e-3     # m, second cycle 8 <= t < 16
HOLD_LIMIT = 2e-3         # m, |mean| over 10 <= t < 12 (holding at 0.95 m)
RMS_SINE_LIMIT = 3e-3     # m, t >= 2 s
NO_COMP_FACTOR = 3.0      # holding error without compensation / with


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


@pytest.fixture(scope="module")
def runs(bundle):
    """Each closed loop once: (reference, compensation, noisy) -> DataFrame."""
    out = {}
    for ref in ("paper-polynomial", "paper-sine"):
        for comp in (True, False):
            for noisy in (False, True):
                c = CascadeController(bundle, friction_compensation=comp)
                noise = SensorNoise.typical(bundle.rig.stroke) if noisy else None
                out[ref, comp, noisy] = closed_loop(bundle, c, ref, T_END, noise=noise, seed=NOISE_SEED,
                                                    check_stability=False)
    return out


def window(frame, t0, t1):
    t = frame["t"].to_numpy()
    return (t >= t0 - 1e-9) & (t < t1 - 1e-9)


def rms(frame, t0, t1):
    """RMS of y - y_ref over [t0, t1) s (servopneu.identify.metrics, the one tracking-error definition)."""
    return tracking_errors(frame["t"], frame["y"], frame["y_ref"], window=(t0, t1)).rms


def hold_mean(frame, t0=10.0, t1=12.0):
    return float(np.mean(tracking_error(frame)[window(frame, t0, t1)]))


def test_runs_have_the_expected_shape(runs, bundle):
    """16 s at 1 kHz; y_ref is the requested reference; the piston stays inside the stroke."""
    for (ref, comp, noisy), f in runs.items():
        assert len(f) == 16000
        assert f.attrs["reference"] == ref and f.attrs["friction_compensation"] is comp
        assert np.all(np.isfinite(f.to_numpy()))
        assert f["y"].between(0.0, bundle.rig.stroke).all()
        assert f["u"].abs().max() <= 5.0


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
def test_polynomial_with_compensation_tracks_within_2mm(runs, noisy):
    """Polynomial, friction compensation (eqs 21, 23): RMS over the second cycle < 2 mm and the mean
    error holding at 0.95 m (10-12 s) < 2 mm (paper Fig. 4/6). Also the worst error stays < 5 mm."""
    f = runs["paper-polynomial", True, noisy]
    assert rms(f, 8.0, 16.0) < RMS_POLY_LIMIT
    assert abs(hold_mean(f)) < HOLD_LIMIT
    assert abs(hold_mean(f, 14.0, 16.0)) < HOLD_LIMIT          # the low hold at 0.05 m as well
    assert np.max(np.abs(tracking_error(f)[window(f, 8.0, 16.0)])) < 5e-3


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
def test_polynomial_without_compensation_has_a_larger_steady_error(runs, noisy):
    """Without the observer the holding error is set by friction against KD lambda (F/(KD lambda) up to
    Fs/800 N/m = 48 mm): several times the compensated one (paper Fig. 5/6)."""
    comp = abs(hold_mean(runs["paper-polynomial", True, noisy]))
    no_comp = abs(hold_mean(runs["paper-polynomial", False, noisy]))
    assert no_comp >= NO_COMP_FACTOR * comp
    assert no_comp > 10e-3
    # on the rise to 0.95 m the uncompensated piston lags: holding error below the target
    assert hold_mean(runs["paper-polynomial", False, noisy]) < 0
    assert rms(runs["paper-polynomial", False, noisy], 8.0, 16.0) > NO_COMP_FACTOR * rms(
        runs["paper-polynomial", True, noisy], 8.0, 16.0)


def test_no_compensation_steady_state_is_the_predicted_one(runs, bundle):
    """Without the observer, at rest (v = v_d = a_d = j_d = 0) eq. 26 gives A p_delta_d = -KD lambda e,
    and the nominal acceleration (A p_delta - 0)/M (no friction estimate) feeds
    dp_delta_d = -(M lambda + KD) p_delta / M into eq. 35. The pressure loop (eq. 31) then settles with the
    valve closed where Kp p_delta_d = (Kp + (M lambda + KD)/M) p_delta + u_res, |u_res| below the
    inverse's blend band (the valve is in its dead zone there). So the piston stops at
    e = -(1 + (M lambda + KD)/(M Kp)) F_held/(KD lambda) (+- the blend band): 22.5 % more than F/(KD lambda),
    with F_held = A p_delta <= Fs the friction holding the piston."""
    f = runs["paper-polynomial", False, False]
    c = CascadeController(bundle, friction_compensation=False)
    M, A = bundle.rig.moving_mass, bundle.rig.piston_area
    i = int(np.argmax(f["t"].to_numpy() >= 11.9))       # end of the high hold, piston at rest
    row = f.iloc[i]
    assert abs(row.v) < 1e-5
    e = row.y - row.y_ref
    p_delta = row.p1 - row.p2
    np.testing.assert_allclose(A * p_delta, row.friction, rtol=1e-3)  # static balance, eq. 6
    assert bundle.friction.Fc * 0.9 < A * p_delta < bundle.friction.Fs
    p_delta_d = -c.KD * c.lam * e / A
    np.testing.assert_allclose(row.p_delta_d, p_delta_d, rtol=1e-3)
    u_res = c.Kp * p_delta_d - (c.Kp + (M * c.lam + c.KD) / M) * p_delta
    assert abs(u_res) <= c.inverse_blend
    bound = ((1 + (M * c.lam + c.KD) / (M * c.Kp)) * bundle.friction.Fs + A * c.inverse_blend / c.Kp) / (c.KD * c.lam)
    assert abs(hold_mean(f)) <= bound   # 59.7 mm for the paper's numbers


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
def test_sine_with_compensation_tracks_within_3mm(runs, noisy):
    """Sine, friction compensation: RMS error after the first 2 s < 3 mm (paper Fig. 8/10)."""
    f = runs["paper-sine", True, noisy]
    assert rms(f, 2.0, T_END) < RMS_SINE_LIMIT
    assert rms(f, np.pi, T_END) < RMS_SINE_LIMIT  # after the first period


def test_sine_without_compensation_is_worse(runs):
    """Without compensation the sine's RMS error is several times larger (paper Fig. 9/10)."""
    assert rms(runs["paper-sine", False, False], 2.0, T_END) > NO_COMP_FACTOR * rms(
        runs["paper-sine", True, False], 2.0, T_END)


def test_noise_is_seeded_and_reproducible(bundle, runs):
    """Same seed -> identical run; another seed -> a different noise realisation, same tracking limits."""
    c = CascadeController(bundle)
    noise = SensorNoise.typical(bundle.rig.stroke)
    again = closed_loop(bundle, c, "paper-polynomial", T_END, noise=noise, seed=NOISE_SEED, check_stability=False)
    np.testing.assert_array_equal(again.to_numpy(), runs["paper-polynomial", True, True].to_numpy())
    other = closed_loop(bundle, c, "paper-polynomial", T_END, noise=noise, seed=NOISE_SEED + 1,
                        check_stability=False)
    assert not np.array_equal(other["y_meas"].to_numpy(), again["y_meas"].to_numpy())
    assert rms(other, 8.0, 16.0) < RMS_POLY_LIMIT and abs(hold_mean(other)) < HOLD_LIMIT


def test_noise_reaches_the_measurements_only(runs, bundle):
    """The controller sees y_meas, p_meas with the typical noise (20 um, 300 Pa, 16-bit quantisation);
    the clean run's measurements equal the truth."""
    clean, noisy = runs["paper-polynomial", True, False], runs["paper-polynomial", True, True]
    np.testing.assert_array_equal(clean["y_meas"], clean["y"])
    np.testing.assert_array_equal(clean["p1_meas"], clean["p1"])
    dy = (noisy["y_meas"] - noisy["y"]).to_numpy()
    assert 1.5e-5 < dy.std() < 2.5e-5
    dp = (noisy["p1_meas"] - noisy["p1"]).to_numpy()
    assert 250 < dp.std() < 350
    lsb = bundle.rig.stroke / 2**16
    np.testing.assert_allclose(noisy["y_meas"] / lsb, np.round(noisy["y_meas"] / lsb), atol=1e-6)


def test_observer_tracks_the_true_friction(runs):
    """With exact parameters the observer's F_hat (eq. 21) follows the plant's friction during motion:
    RMS(F_hat - F) over the second cycle well below Fc (here < 10 % of Fc = 3.3 N)."""
    f = runs["paper-polynomial", True, False]
    w = window(f, 8.0, 16.0)
    err = (f["F_hat"] - f["friction"]).to_numpy()[w]
    assert rms_of(err) < 0.1 * 32.9


def test_paper_gains_emit_stability_warning_for_eq47(bundle):
    """The paper's gains break the sufficient condition (47) at the polynomial's 0.984 m/s (KD would have
    to exceed ~6.3e3 N s/m with g = Fc): closed_loop warns, naming (47), and tracks well anyway."""
    with pytest.warns(StabilityWarning, match=r"\(47\)"):
        f = closed_loop(bundle, CascadeController(bundle), "paper-polynomial", 2.5)
    assert np.max(np.abs(tracking_error(f))) < 5e-3
