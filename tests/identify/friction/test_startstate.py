"""The start-state (errors-in-variables) fit of sigma0, sigma1, Fs (identify/friction/startstate.py).

Windows are simulated from a known LuGre truth (paper eqs 7-9, 12) and "measured" with the noise the
smoothing filters leave on a start state; the fit must recover the truth, and its Schur-complement
Levenberg-Marquardt must reach the same optimum as scipy's least_squares on the same problem with a
sparse Jacobian.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from servopneu.identify.friction.dynamic import Window
from servopneu.identify.friction.startstate import WindowBatch, batch_errors, fit_with_starts, profiled_stderr, with_starts
from servopneu.plant import LuGre
from servopneu.plant.simulator import mechanics_samples, mechanics_windows

MASS = 2.0
DT = 1e-3
NSUB = 8


def _windows(truth: LuGre, seed: int, count: int = 16, y_std: float = 2e-6, v_std: float = 4e-4,
             f_std: float = 0.05) -> list[Window]:
    """Windows of 0.3 s driven through break-away and slip by slow force swings (a stick-slip run),
    started from a state measured with noise (seeded)."""
    rng = np.random.default_rng(seed)
    t = np.arange(300) * DT
    out = []
    for k in range(count):
        amp = truth.Fs * rng.uniform(0.95, 1.3)
        force = amp * np.sin(2 * np.pi * rng.uniform(2.0, 4.0) * t + rng.uniform(0, 2 * np.pi))
        z0 = rng.uniform(-0.5, 0.5) * truth.Fc / truth.sigma0
        true = mechanics_samples(truth, MASS, np.ascontiguousarray(force), DT, NSUB, 0.0, 0.0, z0)
        y = true[:, 0] + rng.normal(0.0, y_std, t.size)
        v0 = float(true[0, 1]) + rng.normal(0.0, v_std)
        f0 = float(true[0, 3]) + rng.normal(0.0, f_std)
        out.append(Window(f"log{k % 4}", "slip", 0.0, float(t[-1]), np.ascontiguousarray(force), y, 0.0, v0, f0,
                          DT, v0_std=v_std, friction0_std=f_std, y_std=y_std))
    return out


def test_batched_kernel_equals_one_window_at_a_time():
    """mechanics_windows (one compiled call) = mechanics_samples window by window, bit for bit."""
    truth = LuGre(4e4, 50.0, 40.0, 20.0, 26.0, 0.01)
    wins = _windows(truth, seed=1, count=5)
    batch = WindowBatch.of(wins)
    z0 = np.full(len(wins), 1e-5)
    y = mechanics_windows(truth, MASS, batch.force, batch.offsets, DT, NSUB, batch.y0, batch.v0, z0)
    for k, w in enumerate(wins):
        ref = mechanics_samples(truth, MASS, w.force, DT, NSUB, w.y0, w.v0, 1e-5)[:, 0]
        np.testing.assert_array_equal(y[batch.offsets[k]:batch.offsets[k + 1]], ref)


@pytest.mark.parametrize("truth, seed", [(LuGre(4e4, 50.0, 40.0, 20.0, 26.0, 0.01), 3),
                                         (LuGre(1.2e5, 150.0, 80.0, 35.0, 41.0, 0.006), 4)])
def test_start_state_fit_recovers_a_stick_slip_truth(truth, seed):
    """Two truths (a stiff one, sigma0 1.2e5 N/m): sigma0 within 3 %, sigma1 within 25 %, Fs within 1 %,
    from a start 40 % stiffer, 3x as damped and 5 % off in Fs; the estimated start states are closer
    to the truth than the measured ones were."""
    wins = _windows(truth, seed)
    batch = WindowBatch.of(wins)
    start = dataclasses.replace(truth, sigma0=1.4 * truth.sigma0, sigma1=3.0 * truth.sigma1, Fs=0.95 * truth.Fs)
    fit = fit_with_starts(batch, start, MASS, NSUB, max_iterations=80, rtol=1e-7)
    assert fit.lugre.sigma0 == pytest.approx(truth.sigma0, rel=0.03)
    assert fit.lugre.sigma1 == pytest.approx(truth.sigma1, rel=0.25)
    assert fit.lugre.Fs == pytest.approx(truth.Fs, rel=0.01)
    assert (fit.lugre.Fc, fit.lugre.vs, fit.lugre.sigma2) == (truth.Fc, truth.vs, truth.sigma2)
    est = with_starts(wins, fit.starts)
    assert all(w.measured_v0 == m.v0 for w, m in zip(est, wins))
    err = fit_with_starts(batch, truth, MASS, NSUB, fit_parameters=False)
    assert fit.cost <= err.cost * 1.001   # the joint optimum is at least as good as the truth's best starts
    sd = profiled_stderr(batch, fit.lugre, MASS, NSUB, fit.starts, [w.log for w in wins])
    assert set(sd) == {"sigma0", "sigma1", "Fs"}
    assert all(math.isfinite(v) and v > 0 for v in sd.values())


def test_schur_lm_reaches_scipy_least_squares_optimum():
    """The same problem (residual and prior terms) solved by scipy.optimize.least_squares with a sparse
    Jacobian (trust-region reflective, LSMR): the same optimum within 0.5 % in sigma0, 5 % in sigma1."""
    truth = LuGre(4e4, 50.0, 40.0, 20.0, 26.0, 0.01)
    wins = _windows(truth, seed=5, count=8)
    batch = WindowBatch.of(wins)
    start = dataclasses.replace(truth, sigma0=1.2 * truth.sigma0, sigma1=2.0 * truth.sigma1)
    ours = fit_with_starts(batch, start, MASS, NSUB, max_iterations=100, rtol=1e-9)
    n = len(wins)
    rows = batch.y.size + 2 * n
    sparsity = lil_matrix((rows, 3 + 2 * n), dtype=int)
    for k in range(n):
        a, b = batch.offsets[k], batch.offsets[k + 1]
        sparsity[a:b, :3] = 1
        sparsity[a:b, 3 + 2 * k:5 + 2 * k] = 1
        sparsity[batch.y.size + 2 * k, 3 + 2 * k] = 1
        sparsity[batch.y.size + 2 * k + 1, 4 + 2 * k] = 1

    def residual(x: np.ndarray) -> np.ndarray:
        lugre = dataclasses.replace(start, sigma0=math.exp(x[0]), sigma1=math.exp(x[1]), Fs=math.exp(x[2]))
        s = x[3:].reshape(n, 2)
        return np.concatenate([batch_errors(batch, lugre, MASS, NSUB, s), x[3:]])

    x0 = np.concatenate([np.log([ours.lugre.sigma0 * 1.05, ours.lugre.sigma1 * 1.2, ours.lugre.Fs]),
                         ours.starts.ravel()])
    ref = least_squares(residual, x0, jac_sparsity=sparsity.tocsr(), method="trf", tr_solver="lsmr",
                        x_scale="jac", xtol=1e-10, ftol=1e-10, max_nfev=400)
    assert math.exp(ref.x[0]) == pytest.approx(ours.lugre.sigma0, rel=0.005)
    assert math.exp(ref.x[1]) == pytest.approx(ours.lugre.sigma1, rel=0.05)
    assert 2 * ref.cost >= ours.cost * (1 - 1e-3)


def test_the_fit_stops_at_its_bounds():
    """Windows of a truth below the bounds (sigma0 0.3 N/m, sigma1 0.002 N s/m): the fit ends on the bounds
    [1, 1e9] N/m and [1e-3, 1e7] N s/m instead of leaving them (it once ran sigma0 to 4e-10 on a degenerate
    map and the joint stage raised a traceback)."""
    truth = LuGre(0.3, 0.002, 40.0, 20.0, 26.0, 0.01)
    wins = _windows(truth, seed=6, count=6)
    fit = fit_with_starts(WindowBatch.of(wins), dataclasses.replace(truth, sigma0=3.0, sigma1=0.02), MASS, NSUB,
                          max_iterations=80)
    assert fit.lugre.sigma0 == pytest.approx(1.0)
    assert fit.lugre.sigma1 == pytest.approx(1e-3)
    assert fit.lugre.Fs >= truth.Fc


@pytest.mark.parametrize("truth, seed", [(LuGre(1e5, 90.0, 115.0, 42.8, 50.0, 0.010), 6),
                                         (LuGre(3e4, 70.0, 50.0, 25.0, 34.0, 0.008), 7)])
def test_start_state_fit_moves_vs_where_asked(truth, seed):
    """With vs varied too (the pipeline does so where the map cannot bound it) the slips' velocity
    profiles recover it: vs within 15 % (issue 9) from a start 2.5x too slow a Stribeck drop
    (the sticky rig's map gave 2.4 mm/s for 10), sigma0 within 5 %, Fs within 5 % (issue 9; it trades
    with vs: -4 % on the second truth); held, vs stays put."""
    wins = _windows(truth, seed)
    batch = WindowBatch.of(wins)
    start = dataclasses.replace(truth, vs=truth.vs / 2.5, sigma0=1.2 * truth.sigma0)
    fit = fit_with_starts(batch, start, MASS, NSUB, max_iterations=80, rtol=1e-7, vary=(True, True, True, True))
    assert fit.lugre.vs == pytest.approx(truth.vs, rel=0.15)
    assert fit.lugre.sigma0 == pytest.approx(truth.sigma0, rel=0.05)
    assert fit.lugre.Fs == pytest.approx(truth.Fs, rel=0.05)
    held = fit_with_starts(batch, start, MASS, NSUB, max_iterations=5)
    assert held.lugre.vs == start.vs
