"""LuGre friction (paper eqs 7-11; Canudas de Wit et al. 1995) against closed forms.

References
----------
* paper: /work/shared/reference/cascade-lugre-paper.md, eqs 7-9 (model), 10-11 (|z| <= Fs/sigma0).
* docs/explanation/models.md#lugre-friction-eqs-79: F_ss(v) = g(v) sign v + sigma2 v, z_ss = sign(v) g(v)/sigma0, the exact
  constant-velocity transient z(t) = z_ss + (z0 - z_ss) exp(-sigma0 |v| t / g(v)), and the passivity
  condition sigma2 > sigma1 (Fs - Fc)/Fc (Astrom & Canudas de Wit 2008).
* Quasi-static presliding (our derivation, as in the brief): for v > 0 small, g -> Fs and eq. 8 gives
  dz/dy = 1 - sigma0 z / Fs, so z = (Fs/sigma0)(1 - exp(-sigma0 y / Fs)); sigma0 z = 0.95 Fs is reached
  at y = (Fs/sigma0) ln 20 = 2.996 Fs/sigma0.
"""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from servopneu.plant import (
    BundleError,
    InputError,
    LuGre,
    StabilityWarning,
    bristle_rate,
    bristle_update,
    constant_velocity_transient,
    simulate_mechanics,
    steady_state_friction,
    stribeck,
)

PAPER = LuGre.paper()
CANUDAS = LuGre.canudas1995()
#: (friction, moving mass [kg]) pairs: the paper's rig (M = 2.9 kg) and the 1995 benchmark (unit mass).
SETS = [pytest.param(PAPER, 2.9, id="paper"), pytest.param(CANUDAS, 1.0, id="canudas1995")]


def g_closed_form(v, fr):
    """Eq. 9 written out independently of the package."""
    return fr.Fc + (fr.Fs - fr.Fc) * np.exp(-((np.asarray(v) / fr.vs) ** 2))


# ---------------------------------------------------------------------------------------------
# the algebra: g(v), F_ss(v), dz/dt


@pytest.mark.parametrize("fr", [PAPER, CANUDAS], ids=["paper", "canudas1995"])
def test_steady_state_friction_matches_closed_form(fr):
    """F_ss(v) = g(v) sign v + sigma2 v (docs/explanation/models.md#lugre-friction-eqs-79) on 2001 velocities in +-50 vs, rtol 1e-14."""
    v = np.linspace(-50 * fr.vs, 50 * fr.vs, 2001)
    g = g_closed_form(v, fr)
    expected = np.sign(v) * g + fr.sigma2 * v
    np.testing.assert_allclose(stribeck(v, fr.Fc, fr.Fs, fr.vs), g, rtol=1e-14)
    np.testing.assert_allclose(steady_state_friction(v, fr.Fc, fr.Fs, fr.vs, fr.sigma2), expected,
                               rtol=1e-14, atol=1e-14 * fr.Fs)
    np.testing.assert_allclose(fr.steady_state(v), expected, rtol=1e-14, atol=1e-14 * fr.Fs)
    # landmarks of eq. 9: g(0) = Fs, g(vs) = Fc + (Fs - Fc)/e, g(inf) = Fc; F_ss odd, F_ss(0) = 0
    assert fr.g(0.0) == fr.Fs
    assert fr.g(fr.vs) == pytest.approx(fr.Fc + (fr.Fs - fr.Fc) / math.e, rel=1e-15)
    assert fr.g(1e3 * fr.vs) == pytest.approx(fr.Fc, rel=1e-15)
    assert fr.steady_state(0.0) == 0.0
    np.testing.assert_allclose(fr.steady_state(-v), -fr.steady_state(v), rtol=1e-15)


def test_bristle_rate_is_eq8_and_vanishes_at_steady_state():
    """dz/dt = v - sigma0 |v| z / g (eq. 8); zero at z = z_ss = sign(v) g/sigma0 (docs/explanation/models.md#lugre-friction-eqs-79). rtol 1e-14."""
    fr = PAPER
    rng = np.random.default_rng(8)
    v = rng.uniform(-0.2, 0.2, 500)
    z = rng.uniform(-1, 1, 500) * fr.Fs / fr.sigma0
    g = g_closed_form(v, fr)
    np.testing.assert_allclose(bristle_rate(z, v, fr.sigma0, g), v - fr.sigma0 * np.abs(v) * z / g, rtol=1e-14,
                               atol=1e-16)
    z_ss = np.sign(v) * g / fr.sigma0
    np.testing.assert_allclose(bristle_rate(z_ss, v, fr.sigma0, g), 0.0, atol=1e-15 * np.abs(v).max())


# ---------------------------------------------------------------------------------------------
# steady sliding in simulation


@pytest.mark.parametrize(
    "fr, mass, forces",
    [
        pytest.param(PAPER, 2.9, [39.0, 40.0, 45.0, 60.0, 100.0, -40.0, -70.0], id="paper"),
        pytest.param(CANUDAS, 1.0, [1.6, 2.0, 3.0, -2.0], id="canudas1995"),
    ],
)
def test_terminal_velocity_under_constant_force(fr, mass, forces):
    """A free mass pushed by a constant F with |F| > Fs slides at the v* with F = F_ss(v*) (docs/explanation/models.md#lugre-friction-eqs-79).

    v* is found by brentq on the closed form of F_ss on its rising branch. Tolerance 0.1 %
    (the brief allows 0.5 %); measured worst 1.5e-4 at F = 39 N (paper set, 30 M/sigma2 of run).
    The final friction force must equal F within 0.1 % as well.
    """
    for F in forces:
        def fss(v):
            return g_closed_form(v, fr) * np.sign(v) + fr.sigma2 * v

        v_star = brentq(lambda v: fss(v) - F, 2 * fr.vs * np.sign(F), 1.01 * F / fr.sigma2)
        t_end = max(30 * mass / fr.sigma2, 1.0) if fr.sigma2 > 1 else 40.0
        n = int(round(t_end / 1e-3)) + 1
        run = simulate_mechanics(fr, mass, np.full(n, F), t_end)
        assert run.v.iloc[-1] == pytest.approx(v_star, rel=1e-3), F
        assert run.friction.iloc[-1] == pytest.approx(F, rel=1e-3), F


# A velocity servo F = F_ss(v0) + K (v0 - v) holds the mass at v0 exactly if and only if the
# simulated friction at v0 is F_ss(v0); K beats the negative slope of the Stribeck branch
# (min dF_ss/dv = -240 N s/m for the paper set). The velocities and their segment ends are
# module constants, frozen into the compiled force function.
SERVO_V = np.array([0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.3, -0.002, -0.01, -0.02, -0.05, -0.3])
SERVO_T_END = np.cumsum(20 * PAPER.Fs / (PAPER.sigma0 * np.abs(SERVO_V)) + 1.0)  # 20 relaxation lengths each
SERVO_GAIN = 3000.0
_S2, _FC, _FS, _VS = PAPER.sigma2, PAPER.Fc, PAPER.Fs, PAPER.vs


@numba.njit
def _velocity_servo(t, y, v):
    i = np.searchsorted(SERVO_T_END, t)
    if i >= SERVO_V.shape[0]:
        i = SERVO_V.shape[0] - 1
    v0 = SERVO_V[i]
    fss = (_FC + (_FS - _FC) * np.exp(-((v0 / _VS) ** 2))) * np.sign(v0) + _S2 * v0
    return fss + SERVO_GAIN * (v0 - v)


def test_steady_sliding_friction_through_the_stribeck_region():
    """Friction in steady sliding equals F_ss(v) (docs/explanation/models.md#lugre-friction-eqs-79) also where F_ss falls (v ~ vs).

    Velocity-servoed mass, paper set, 14 velocities 0.1 vs .. 15 vs both directions. Tolerance
    rel 1e-6 on v and on F_a at the end of each segment; measured <= 3e-9.
    """
    run = simulate_mechanics(PAPER, 2.9, _velocity_servo, float(SERVO_T_END[-1]), dt=1e-3)
    for v0, t_seg in zip(SERVO_V, SERVO_T_END):
        row = run.iloc[int(np.floor(t_seg / 1e-3)) - 1]
        fss = g_closed_form(v0, PAPER) * np.sign(v0) + PAPER.sigma2 * v0
        assert row.v == pytest.approx(v0, rel=1e-6), v0
        assert row.friction == pytest.approx(fss, rel=1e-6), v0


# ---------------------------------------------------------------------------------------------
# the exact constant-velocity transient


@pytest.mark.parametrize("fr", [PAPER, CANUDAS], ids=["paper", "canudas1995"])
def test_bristle_update_steps_equal_closed_form_and_radau(fr):
    """z after N exact steps = constant_velocity_transient (docs/explanation/models.md#lugre-friction-eqs-79) = Radau on eq. 8.

    Tolerances: stepping vs closed form rtol 1e-12 with atol 1e-12 Fs/sigma0 (z crosses zero;
    measured 2e-15 Fs/sigma0 over 2000 steps); Radau(rtol=1e-10) vs closed form atol 1e-9 Fs/sigma0
    (measured 1.2e-11).
    """
    z_max = fr.Fs / fr.sigma0
    z0 = np.array([-z_max, 0.0, 0.3 * z_max, z_max])  # stepped together: bristle_update broadcasts
    for v in (1e-4, 0.5 * fr.vs, fr.vs, 3 * fr.vs, -fr.vs, -0.1):
        g = float(g_closed_form(v, fr))
        tau = g / (fr.sigma0 * abs(v))
        t_end, n = 5 * tau, 2000
        t = np.arange(n + 1) * (t_end / n)
        exact = constant_velocity_transient(t[:, None], v, z0, fr.sigma0, fr.Fc, fr.Fs, fr.vs)
        np.testing.assert_allclose(exact[0], z0, rtol=1e-15, atol=1e-15 * z_max)
        z, stepped = z0, [z0]
        for _ in range(n):
            z = bristle_update(z, v, t_end / n, fr.sigma0, fr.g(v))
            stepped.append(z)
        np.testing.assert_allclose(np.array(stepped), exact, rtol=1e-12, atol=1e-12 * z_max)
        # one big step is exact too
        np.testing.assert_allclose(bristle_update(z0, v, t_end, fr.sigma0, fr.g(v)), exact[-1], rtol=1e-12,
                                   atol=1e-12 * z_max)
        for j in (0, 3):  # Radau from both edges of the invariant set
            zj = z0[j]
            sol = solve_ivp(lambda _t, zz: [v - fr.sigma0 * abs(v) * zz[0] / g], (0.0, t_end), [zj],
                            method="Radau", rtol=1e-10, atol=1e-12 * z_max, t_eval=t)
            assert sol.success
            np.testing.assert_allclose(sol.y[0], exact[:, j], rtol=0, atol=1e-9 * z_max)


def test_bristle_update_at_rest_and_huge_steps():
    """v = 0 leaves z unchanged; an enormous step lands on z_ss exactly (docs/explanation/models.md#lugre-friction-eqs-79 transient)."""
    fr = CANUDAS
    z0 = 0.7 * fr.Fs / fr.sigma0
    assert bristle_update(z0, 0.0, 1.0, fr.sigma0, fr.g(0.0)) == z0
    for v in (1e-3, -2.0):
        z_ss = np.sign(v) * fr.g(v) / fr.sigma0
        assert bristle_update(z0, v, 1e6, fr.sigma0, fr.g(v)) == pytest.approx(z_ss, rel=1e-15)


# ---------------------------------------------------------------------------------------------
# presliding and the bound


@pytest.mark.parametrize(
    "fr, mass, rate",
    [pytest.param(PAPER, 2.9, 0.1, id="paper"), pytest.param(CANUDAS, 1.0, 0.01, id="canudas1995")],
)
def test_quasi_static_presliding_displacement(fr, mass, rate):
    """Displacement at F_a = 0.95 Fs under a slow ramp from rest = (Fs/sigma0) ln 20 (module docstring).

    Ramp rate [N/s] slow enough that v << vs. Tolerance 2 %; measured factors 2.975 (paper, 0.7 %
    low: g(v) is 0.003 N below Fs at the creep speed) and 2.9953 (canudas1995, 0.014 %), vs 2.9957.
    The friction force must also rise monotonically until then (no slip).
    """
    t_end = 0.97 * fr.Fs / rate
    dt = 1e-2
    n = int(round(t_end / dt)) + 1
    run = simulate_mechanics(fr, mass, rate * np.arange(n) * dt, t_end, dt=dt)
    Fa, y = run.friction.to_numpy(), run.y.to_numpy()
    k = int(np.argmax(Fa >= 0.95 * fr.Fs))
    assert k > 0
    assert np.all(np.diff(Fa[:k]) >= 0)
    y95 = np.interp(0.95 * fr.Fs, Fa[k - 1:k + 1], y[k - 1:k + 1])
    factor = y95 / (fr.Fs / fr.sigma0)
    assert factor == pytest.approx(math.log(20.0), rel=0.02)


@pytest.mark.parametrize("fr, mass", SETS)
def test_bristle_state_stays_in_invariant_set(fr, mass):
    """|z(0)| <= Fs/sigma0 implies |z(t)| <= Fs/sigma0 (paper eqs 10-11; docs/explanation/models.md#lugre-friction-eqs-79).

    Seeded batch (seed 1011) of 24 runs: random z0 in the set, random v0 up to +-1 m/s, forces
    = random multi-sine with amplitudes up to 100 Fs plus random steps. Tolerance (1 + 1e-9) Fs/sigma0.
    """
    rng = np.random.default_rng(1011)
    z_max = fr.Fs / fr.sigma0
    dt, t_end = 1e-3, 1.0
    t = np.arange(int(round(t_end / dt)) + 1) * dt
    worst = 0.0
    for _ in range(24):
        z0 = rng.uniform(-1, 1) * z_max
        v0 = rng.uniform(-1, 1) * rng.choice([0.0, 1e-3, 1.0])
        amp = fr.Fs * 10 ** rng.uniform(-1, 2, 3)
        freq = rng.uniform(0.5, 50, 3)
        phase = rng.uniform(0, 2 * np.pi, 3)
        force = (amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t + phase[:, None])).sum(axis=0)
        force += fr.Fs * rng.uniform(-20, 20) * (t > rng.uniform(0, t_end))
        run = simulate_mechanics(fr, mass, force, t_end, dt=dt, v0=v0, z0=z0)
        assert np.all(np.isfinite(run.z))
        worst = max(worst, float(np.abs(run.z).max()))
    assert worst <= z_max * (1 + 1e-9)
    assert worst > 0.5 * z_max  # the batch does reach the boundary region (not a vacuous check)

    # and the update itself, for arbitrary steps, velocities and starts in the set
    z = rng.uniform(-1, 1, 100_000) * z_max
    v = rng.standard_normal(100_000) * 10 ** rng.uniform(-6, 1, 100_000)
    h = 10 ** rng.uniform(-7, 2, 100_000)
    z_new = bristle_update(z, v, h, fr.sigma0, fr.g(v))
    assert np.abs(z_new).max() <= z_max * (1 + 1e-12)


# ---------------------------------------------------------------------------------------------
# parameters


def test_paper_and_benchmark_values():
    """paper, Experimental Results; docs/explanation/models.md#lugre-friction-eqs-79 (Canudas de Wit 1995)."""
    assert PAPER.as_array().tolist() == [4500.0, 93.13, 89.86, 32.9, 38.5, 0.02]
    assert CANUDAS.as_array().tolist() == pytest.approx([1e5, math.sqrt(1e5), 0.4, 1.0, 1.5, 1e-3], rel=1e-15)


GOOD = dict(sigma0=4500.0, sigma1=93.13, sigma2=89.86, Fc=32.9, Fs=38.5, vs=0.02)


@pytest.mark.parametrize(
    "key, value",
    [
        ("Fs", 30.0),  # Fs < Fc
        ("sigma0", math.nan), ("sigma1", math.inf), ("sigma2", -math.inf), ("Fc", math.nan), ("vs", math.inf),
        ("sigma0", -1.0), ("sigma1", -1.0), ("sigma2", -0.1), ("Fc", -1.0), ("Fs", -1.0), ("vs", -0.02),
        ("sigma0", 0.0), ("Fc", 0.0), ("vs", 0.0),  # divide by these, or g would vanish
        ("Fc", "32.9"), ("sigma0", True),
    ],
)
def test_lugre_rejects_bad_parameters(key, value):
    """Fs < Fc, non-finite, negative (and the zero divisors) are refused with the parameter's name."""
    with pytest.raises(InputError, match=rf"friction\.parameters\.{key}\b"):
        LuGre(**{**GOOD, key: value})


def test_lugre_accepts_edge_values_and_reports_fs_below_fc_as_bundle_error():
    LuGre(**{**GOOD, "Fs": GOOD["Fc"]})  # Fs = Fc: no Stribeck dip, admissible
    LuGre(**{**GOOD, "sigma1": 0.0, "sigma2": 0.0})
    with pytest.raises(BundleError, match="Fs >= Fc"):
        LuGre(**{**GOOD, "Fs": 10.0})


def test_passivity_condition():
    """sigma2 > sigma1 (Fs - Fc)/Fc (Astrom & Canudas de Wit 2008; docs/explanation/models.md#lugre-friction-eqs-79): the paper's DGPL-25
    set passes (89.86 > 15.85), the 1995 set does not (0.4 < 158): it warns, it is not refused."""
    assert PAPER.is_passive()
    assert not CANUDAS.is_passive()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PAPER.warn_if_not_passive()
    with pytest.warns(StabilityWarning, match="not passive"):
        CANUDAS.warn_if_not_passive()
    # the boundary itself is not passive (strict inequality)
    edge = LuGre(sigma0=1e5, sigma1=2.0, sigma2=1.0, Fc=1.0, Fs=1.5, vs=1e-3)
    assert not edge.is_passive()
    assert LuGre(sigma0=1e5, sigma1=2.0, sigma2=1.0 + 1e-9, Fc=1.0, Fs=1.5, vs=1e-3).is_passive()
