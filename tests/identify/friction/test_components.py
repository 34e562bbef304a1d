"""Unit checks of the friction pipeline's parts against analytic results and known truths."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from servopneu.identify.friction.dynamic import Window, initial_bristle, simulate_window, window_error
from servopneu.identify.friction.segments import find_segments, signals_from_frame
from servopneu.identify.friction.static import fit_static
from servopneu.identify.friction.uncertainty import cluster_covariance
from servopneu.plant import LuGre, RigGeometry, simulate_mechanics
from servopneu.plant.errors import InputError

STIFF = LuGre(sigma0=15000.0, sigma1=120.0, sigma2=70.0, Fc=25.0, Fs=31.0, vs=0.015)

RIG = RigGeometry.paper()


def _frame(t: np.ndarray, y: np.ndarray, force: np.ndarray) -> pd.DataFrame:
    p2 = np.full(t.size, 4e5)
    return pd.DataFrame({"t": t, "y": y, "p1": p2 + force / RIG.piston_area, "p2": p2})


def test_force_balance_recovers_friction_of_a_known_motion() -> None:
    # y = 0.5 + 0.01 sin(2 pi t): a = -(2 pi)^2 0.01 sin; with A pD = 30 N + M a the friction is 30 N (eq. 12)
    t = np.arange(0, 4, 1e-3)
    w = 2 * math.pi
    y = 0.5 + 0.01 * np.sin(w * t)
    a = -(w ** 2) * 0.01 * np.sin(w * t)
    sig = signals_from_frame(_frame(t, y, 30.0 + RIG.moving_mass * a), RIG, "sine")
    inner = slice(200, -200)
    assert np.max(np.abs(sig.v[inner] - 0.01 * w * np.cos(w * t[inner]))) < 1e-6   # centred SG: no lag
    assert np.max(np.abs(sig.friction[inner] - 30.0)) < 0.05


def test_jittered_stamps_are_resampled_and_a_gap_is_refused() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0, 2, 1e-3) + rng.uniform(-3e-4, 3e-4, 2000)
    t.sort()
    sig = signals_from_frame(_frame(t, 0.1 + 0.02 * t, np.full(t.size, 40.0)), RIG, "jitter")
    assert np.allclose(np.diff(sig.t), sig.dt) and abs(sig.dt - 1e-3) < 2e-5
    assert np.median(np.abs(sig.v - 0.02)) < 1e-3
    t_gap = np.concatenate([np.arange(0, 1, 1e-3), np.arange(1.1, 2, 1e-3)])
    with pytest.raises(InputError, match="gap of 0.1"):
        signals_from_frame(_frame(t_gap, 0.1 + 0.0 * t_gap, 0.0 * t_gap), RIG, "gap")


def test_segments_find_steady_sliding_and_skip_end_stops() -> None:
    t = np.arange(0, 20, 1e-3)
    y = np.clip(0.05 + 0.05 * t, 0, RIG.stroke)              # 50 mm/s, reaches the end stop at t = 19 s
    segs = find_segments(signals_from_frame(_frame(t, y, np.full(t.size, 35.0)), RIG, "ramp"))
    steady = [s for s in segs if s.kind == "steady"]
    assert len(steady) == 1 and steady[0].used
    assert steady[0].v_mean == pytest.approx(0.05, rel=1e-3)
    assert steady[0].friction_mean == pytest.approx(35.0, abs=1e-3)
    assert any(s.kind == "end-stop" for s in segs)
    assert steady[0].t1 < 19.0


def test_static_map_recovers_exact_points() -> None:
    v = np.concatenate([np.geomspace(0.002, 0.5, 10), -np.geomspace(0.002, 0.5, 10)])
    pts = pd.DataFrame({"log": "x", "t0": 0.0, "t1": 1.0, "v": v, "friction": STIFF.steady_state(v),
                        "friction_std": 0.0, "samples": 100})
    fit = fit_static(pts)
    for name in ("Fc", "Fs", "vs", "sigma2"):
        assert fit.values[name] == pytest.approx(getattr(STIFF, name), rel=1e-5)
    assert not fit.warnings


def test_static_map_separates_a_force_offset_per_log_from_the_symmetric_map() -> None:
    # one log per speed, out and back (as motion_runs records them), each with its own pressure-sensor
    # offset b: F = F_ss(v) + b; 0.05 N of point noise (seeded)
    rng = np.random.default_rng(5)
    speeds = np.geomspace(0.003, 0.4, 9)
    bias = rng.normal(0.0, 0.6, speeds.size)          # ~ A * 1.4 kPa, the sticky rig's offsets
    rows = []
    for k, (v, b) in enumerate(zip(speeds, bias)):
        for vv in (v, -v):
            rows.append({"log": f"log{k}", "t0": 0.0, "t1": 1.0, "v": vv, "friction_std": 0.0, "samples": 100,
                         "friction": float(STIFF.steady_state(vv)) + b + rng.normal(0.0, 0.05)})
    pts = pd.DataFrame(rows)
    plain, fit = fit_static(pts), fit_static(pts, offsets=True)
    for k, b in enumerate(bias):
        found, se = fit.offsets[f"log{k}"], fit.offset_stderr[f"log{k}"]
        assert abs(found - b) < max(3 * se, 1e-3) and se < 0.1, (k, found, b, se)
    for name, tol in (("Fc", 0.01), ("sigma2", 0.02)):
        assert fit.values[name] == pytest.approx(getattr(STIFF, name), rel=tol)
    # ignoring the offsets the map's residual is several times larger: the offsets are real signal
    assert np.std(plain.residual(plain.values)) > 3 * np.std(fit.result.residual)


def test_static_map_names_the_missing_slow_runs() -> None:
    # exact points, but only 5 mm/s below vs = 15 mm/s: the map says which runs to add
    v = np.array([0.005, 0.02, 0.04, 0.08, 0.16, 0.32])
    v = np.concatenate([v, -v])
    pts = pd.DataFrame({"log": "x", "t0": 0.0, "t1": 1.0, "v": v, "friction": STIFF.steady_state(v),
                        "friction_std": 0.0, "samples": 100})
    (warning,) = fit_static(pts).warnings
    assert warning.startswith("vs and Fs rest on 1 speed below vs = 15 mm/s") and "7.5 and 3.7 mm/s" in warning


def test_static_map_needs_three_speeds() -> None:
    pts = pd.DataFrame({"log": "x", "t0": 0.0, "t1": 1.0, "v": [0.01, -0.01, 0.02, -0.02],
                        "friction": [30.0, -30.0, 31.0, -31.0], "friction_std": 0.0, "samples": 10})
    with pytest.raises(InputError, match="3 or more speeds"):
        fit_static(pts)


def test_initial_bristle_is_the_steady_state_and_the_spring_at_rest() -> None:
    v = 0.01
    z_ss = STIFF.g(v) / STIFF.sigma0
    assert initial_bristle(float(STIFF.steady_state(v)), v, STIFF) == pytest.approx(z_ss, rel=1e-12)
    assert initial_bristle(10.0, 0.0, STIFF) == pytest.approx(10.0 / STIFF.sigma0, rel=1e-12)
    assert initial_bristle(1e3, 0.0, STIFF) == pytest.approx(STIFF.Fs / STIFF.sigma0)   # bounded (eqs 10-11)


def _window(lugre: LuGre, force: np.ndarray, y0: float = 0.4) -> Window:
    sim = simulate_mechanics(lugre, RIG.moving_mass, force, (force.size - 1) * 1e-3, 1e-3, y0, 0.0,
                             z0=force[0] / lugre.sigma0)
    return Window("w", "stick", 0.0, (force.size - 1) * 1e-3, force, sim["y"].to_numpy(), y0, 0.0,
                  float(force[0]), 1e-3)


def test_window_simulation_is_the_public_simulator_and_zero_at_the_truth() -> None:
    force = 20.0 + 15.0 * np.sin(np.linspace(0, 3, 301))      # below Fs: presliding
    win = _window(STIFF, force)
    assert np.allclose(simulate_window(win, STIFF, RIG.moving_mass),
                       simulate_window(win, STIFF, RIG.moving_mass, frame=True), atol=1e-12)
    assert np.max(np.abs(window_error(win, STIFF, RIG.moving_mass))) < 1e-9
    softer = LuGre(STIFF.sigma0 * 0.8, STIFF.sigma1, STIFF.sigma2, STIFF.Fc, STIFF.Fs, STIFF.vs)
    assert np.max(np.abs(window_error(win, softer, RIG.moving_mass))) > 1e-4   # 20 % softer: ~0.2 mm more


def test_cluster_covariance_covers_clustered_noise() -> None:
    rng = np.random.default_rng(5)
    estimates, errors = [], []
    for _ in range(200):
        x = rng.normal(size=(40, 25))
        y = 2.0 * x + rng.normal(size=(40, 1)) + 0.3 * rng.normal(size=(40, 25))
        X = np.column_stack([x.ravel(), np.ones(x.size)])
        b = np.linalg.lstsq(X, y.ravel(), rcond=None)[0]
        cov = cluster_covariance(X, X @ b - y.ravel(), [slice(25 * i, 25 * i + 25) for i in range(40)],
                                 scale=np.array([1e5, 1e-2]))
        estimates.append(b)
        errors.append(np.sqrt(np.diag(cov)))
    # the intercept carries the cluster-level noise: a naive stderr would be ~5x too small
    assert np.mean(errors, axis=0) == pytest.approx(np.std(estimates, axis=0), rel=0.15)


def test_a_presliding_log_takes_part_and_a_clamped_one_does_not() -> None:
    # the sticky rig's lab loop moved its 0.5 mm presliding sine by 23 um: below MIN_MOTION (0.2 mm), it
    # was left out before; 15 um of position noise on a clamped piston must stay out (seeded)
    from servopneu.identify.friction.dynamic import smoothed_span, takes_part
    from servopneu.identify.friction.pipeline import MIN_MOTION

    rng = np.random.default_rng(8)
    t = np.arange(0, 9, 1e-3)
    presliding = 0.5 + 12e-6 * np.sin(2 * np.pi * 0.25 * t) + rng.normal(0, 15e-6, t.size)
    clamped = 0.5 + rng.normal(0, 15e-6, t.size)
    assert smoothed_span(presliding) < MIN_MOTION
    assert takes_part(presliding) and not takes_part(clamped)
