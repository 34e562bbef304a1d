"""The valve inverse of eq. 38 is exact, and the compiled controller computes the u_hat of eqs 21-35.

u_hat(p1, p2, y, u) = r R T [q_m1(p1, u)/V1 - q_m2(p2, u)/V2] (eq. 14) is, for both valve models,
piecewise linear and monotone in u on each side of the null (separable flow: an opening a_i(u) times a
pressure branch), so the inverse u(p1, p2, y, u_hat) (eq. 38) can be exact: u_hat(inverse(target)) ==
target to rounding wherever the target is reachable, +-5 V (the command range) where it is not.

The second half re-derives, in NumPy and independently of ``controller/_kernel.py``, the target u_hat
of eqs 21, 23 (observer), 26, 27 (mechanical law), 31, 35 (pressure law), with the time derivative of
p_delta_d taken by complex-step differentiation of g_d along the nominal dynamics (paper, Experimental
Results: acceleration from nominal parameters, (A p_delta - F_hat)/M), and checks the command returned by
``_kernel.cascade_law`` reproduces it through the valve map.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from servopneu.controller import CascadeController, _kernel
from servopneu.plant import Bundle, ISO6358Valve

N = 4000
ROUND_TRIP_RTOL = 1e-9


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


@pytest.fixture(scope="module")
def rRT(bundle):
    r = bundle.rig
    return r.heat_capacity_ratio * r.gas_constant * r.temperature


@pytest.fixture(scope="module", params=["perondi-guenther", "iso6358"])
def valve(request, bundle):
    return bundle.valve if request.param == "perondi-guenther" else ISO6358Valve.paper()


def random_states(bundle, seed, n=N):
    """p1, p2 uniform in (p_atm, ps), y uniform in (0, L), and the chamber volumes [Pa, Pa, m, m^3, m^3]."""
    rng = np.random.default_rng(seed)
    r = bundle.rig
    pa, ps = r.atmospheric_pressure, r.supply_pressure
    p1 = rng.uniform(pa, ps, n)
    p2 = rng.uniform(pa, ps, n)
    y = rng.uniform(0.0, r.stroke, n)
    V1, V2 = r.volumes(y)
    return rng, p1, p2, y, V1, V2


def test_paper_bundle_valve_is_perondi_guenther(bundle):
    assert bundle.valve.model == "perondi-guenther"
    assert bundle.valve.command_range == (-5.0, 5.0)


def test_inverse_round_trip_and_saturation(bundle, rRT, valve):
    """Seeded batch: targets from -1.3 to 1.3 times the reachable extreme u_hat(+-5 V).
    Reachable -> u_hat(inverse(target)) == target (rtol 1e-9); unreachable -> exactly +-5 V."""
    rng, p1, p2, y, V1, V2 = random_states(bundle, seed=20240613)
    ones = np.ones(N)
    top = valve.u_hat(p1, p2, V1, V2, 5.0 * ones, rRT)
    bottom = valve.u_hat(p1, p2, V1, V2, -5.0 * ones, rRT)
    assert np.all(top > 0) and np.all(bottom < 0)
    frac = rng.uniform(-1.3, 1.3, N)
    target = np.where(frac >= 0, frac * top, -frac * bottom)
    u = valve.inverse(p1, p2, V1, V2, target, rRT)
    reachable = (target <= top) & (target >= bottom)
    assert 0.5 * N < reachable.sum() < 0.9 * N  # both cases well represented
    back = valve.u_hat(p1, p2, V1, V2, u, rRT)
    np.testing.assert_allclose(back[reachable], target[reachable], rtol=ROUND_TRIP_RTOL, atol=0)
    assert np.all(np.abs(u[reachable]) <= 5.0)
    np.testing.assert_array_equal(u[~reachable], np.where(target[~reachable] > 0, 5.0, -5.0))


def test_inverse_at_the_reachable_extremes(bundle, rRT, valve):
    """target == u_hat(+-5 V) returns +-5 V (to rounding) and round-trips."""
    _, p1, p2, y, V1, V2 = random_states(bundle, seed=7, n=200)
    for edge in (5.0, -5.0):
        target = valve.u_hat(p1, p2, V1, V2, np.full(200, edge), rRT)
        u = valve.inverse(p1, p2, V1, V2, target, rRT)
        np.testing.assert_allclose(u, edge, rtol=1e-12)
        np.testing.assert_allclose(valve.u_hat(p1, p2, V1, V2, u, rRT), target, rtol=ROUND_TRIP_RTOL)


def test_inverse_of_zero_is_zero(bundle, rRT, valve):
    _, p1, p2, y, V1, V2 = random_states(bundle, seed=3, n=100)
    np.testing.assert_array_equal(valve.inverse(p1, p2, V1, V2, np.zeros(100), rRT), 0.0)
    assert valve.inverse(5e5, 3e5, 2e-4, 2e-4, 0.0, rRT) == 0.0


def test_inverse_jumps_the_dead_zone(bundle, rRT, valve):
    """Any non-zero target needs flow, so the command lies outside the 4 % dead zone |u| <= 0.2 V
    (paper, "The Pneumatic Positioning System"); tiny targets sit at its edge."""
    rng, p1, p2, y, V1, V2 = random_states(bundle, seed=11, n=500)
    target = rng.choice([-1.0, 1.0], 500) * 10.0 ** rng.uniform(-6, 6, 500)   # 1e-6 .. 1e6 Pa/s
    u = valve.inverse(p1, p2, V1, V2, target, rRT)
    assert np.all(np.abs(u) > 0.2)
    assert np.all(np.sign(u) == np.sign(target))
    # near the dead-zone edge the round trip is limited by the resolution of u itself: one ulp of
    # 0.2 V times the slope du_hat/du ~ u_hat(5 V)/4.8 V gives ~1e-16 of full scale
    full = np.maximum(valve.u_hat(p1, p2, V1, V2, np.full(500, 5.0), rRT),
                      -valve.u_hat(p1, p2, V1, V2, np.full(500, -5.0), rRT))
    back = valve.u_hat(p1, p2, V1, V2, u, rRT)
    assert np.all(np.abs(back - target) <= ROUND_TRIP_RTOL * np.abs(target) + 1e-14 * full)
    tiny = np.abs(target) < 1.0
    np.testing.assert_allclose(np.abs(u[tiny]), 0.2, atol=1e-5)


def test_inverse_is_monotone_in_the_target(bundle, rRT, valve):
    """u(target) is non-decreasing at fixed (p1, p2, y): u_hat(u) is monotone on each side of the null."""
    p1, p2, y = 4.2e5, 3.1e5, 0.37
    V1, V2 = bundle.rig.volumes(y)
    target = np.linspace(-1e9, 1e9, 20001)
    u = valve.inverse(np.full_like(target, p1), p2, V1, V2, target, rRT)
    assert np.all(np.diff(u) >= 0)


def test_inverse_scalar_and_broadcasting(bundle, rRT, valve):
    """Scalars give a scalar; arrays broadcast like NumPy."""
    V1, V2 = bundle.rig.volumes(0.5)
    u = valve.inverse(4e5, 3e5, V1, V2, 1e6, rRT)
    assert np.ndim(u) == 0
    many = valve.inverse(4e5, 3e5, V1, V2, np.array([1e6, 1e6]), rRT)
    np.testing.assert_array_equal(many, [u, u])


# ---------------------------------------------------------------------------- the controller's u_hat


def reference_law(x, c: CascadeController):
    """NumPy re-derivation of the cascade law from the paper (not from _kernel.py).

    x : dict of y, p1, p2, v (velocity estimate), zh (z_hat), yd, vd, ad, jd. Returns dict with
    s (eq. 27), F_hat (eq. 21 with eq. 23), p_delta_d (eq. 26 / A), dp_delta_d, h_hat (eq. 15),
    u_hat (eqs 31 + 35). Works for complex inputs (complex-step derivative).
    """
    b = c.bundle
    M, A, L = b.rig.moving_mass, b.rig.piston_area, b.rig.stroke
    r = b.rig.heat_capacity_ratio
    fr = b.friction
    s0, s1, s2 = fr.sigma0, fr.sigma1, fr.sigma2

    def g_d_of(y, v, zh, yd, vd, ad):
        e = y - yd                                   # eq. 27: y_tilde
        dy_r = vd - c.lam * e                        # eq. 27: reference velocity
        s = v - dy_r                                 # eq. 27
        if c.friction_compensation:
            m = 2 / np.pi * v * np.arctan(c.kv * v)                # smoothed |v| (text above eq. 23)
            g = fr.Fc + (fr.Fs - fr.Fc) * np.exp(-(v / fr.vs) ** 2)  # eq. 9
            dzh = v - m * s0 / g * zh - s0 * c.K * s               # eq. 23
            F_hat = s0 * zh + s1 * dzh + s2 * v                    # eq. 21
        else:
            dzh = 0.0 * v
            F_hat = 0.0 * v
        # d(dy_r)/dt along the motion: ad - lam (v - vd); with acc unknown here it enters via the
        # directional derivative below (g_d depends on v only through s, F_hat and this term)
        ddy_r = ad - c.lam * (v - vd)
        g_d = M * ddy_r - c.KD * s + F_hat           # eq. 26
        return g_d, s, F_hat, dzh

    g_d, s, F_hat, dzh = g_d_of(x["y"], x["v"], x["zh"], x["yd"], x["vd"], x["ad"])
    p_delta = x["p1"] - x["p2"]
    acc = (A * p_delta - F_hat) / M                  # nominal acceleration (Experimental Results)
    # total time derivative of g_d along (dy, dv, dzh, dyd, dvd, dad) = (v, acc, dzh, vd, ad, jd):
    # complex step, exact to rounding for this analytic function
    h = 1e-30
    gi, *_ = g_d_of(x["y"] + 1j * h * x["v"], x["v"] + 1j * h * acc, x["zh"] + 1j * h * dzh,
                    x["yd"] + 1j * h * x["vd"], x["vd"] + 1j * h * x["ad"], x["ad"] + 1j * h * x["jd"])
    dg_d = np.imag(gi) / h
    p_delta_d = g_d / A
    dp_delta_d = dg_d / A
    V1 = A * x["y"] + b.rig.dead_volume_1
    V2 = A * (L - x["y"]) + b.rig.dead_volume_2
    h_hat = -r * A * x["v"] * (x["p1"] / V1 + x["p2"] / V2)           # eq. 15
    u_a = dp_delta_d - h_hat                                           # eq. 35
    u_hat = u_a - c.Kp * (p_delta - p_delta_d) - A * s                 # eq. 31
    return {"s": s, "F_hat": F_hat, "p_delta_d": p_delta_d, "dp_delta_d": dp_delta_d, "h_hat": h_hat,
            "u_hat": u_hat, "V1": V1, "V2": V2}


def random_controller_inputs(c: CascadeController, seed, n, target_band=None):
    """Seeded controller inputs. target_band = None: p1, p2 uniform (mostly saturating targets); else
    p2 is solved so that the re-derived u_hat is uniform in (-target_band, target_band) [Pa/s] (u_hat is
    affine in p2: through p_delta in eq. 31, h_hat in eq. 15 and the nominal acceleration), and samples
    whose p2 falls outside (p_atm, ps) are dropped."""
    bundle = c.bundle
    rng = np.random.default_rng(seed)
    r, fr = bundle.rig, bundle.friction
    pa, ps = r.atmospheric_pressure, r.supply_pressure
    x = {
        "y": rng.uniform(0.02, 0.98, n),
        "p1": rng.uniform(pa, ps, n),
        "p2": rng.uniform(pa, ps, n),
        # velocities on a log scale through the Stribeck and smoothing regions (|v| ~ 1/kv, vs)
        "v": rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-5, 0, n),
        "zh": rng.uniform(-1.0, 1.0, n) * fr.Fs / fr.sigma0,
        "yd": rng.uniform(0.05, 0.95, n),
        "vd": rng.uniform(-1.0, 1.0, n),
        "ad": rng.uniform(-3.0, 3.0, n),
        "jd": rng.uniform(-10.0, 10.0, n),
    }
    # half the states close to the reference, as in tracking
    near = rng.random(n) < 0.5
    x["yd"][near] = x["y"][near] + rng.normal(0, 1e-3, near.sum())
    x["vd"][near] = x["v"][near] + rng.normal(0, 1e-3, near.sum())
    if target_band is None:
        return x
    wanted = rng.uniform(-target_band, target_band, n)
    u0 = reference_law({**x, "p2": np.full(n, pa)}, c)["u_hat"]
    u1 = reference_law({**x, "p2": np.full(n, ps)}, c)["u_hat"]
    x["p2"] = pa + (wanted - u0) / (u1 - u0) * (ps - pa)
    keep = (x["p2"] > pa) & (x["p2"] < ps)
    return {k: v[keep] for k, v in x.items()}


def kernel_law(c: CascadeController, x, i):
    return _kernel.cascade_law(x["y"][i], x["p1"][i], x["p2"][i], x["v"][i], x["zh"][i], x["yd"][i], x["vd"][i],
                               x["ad"][i], x["jd"][i], c.kernel_params()[0], c.bundle.valve.kernel)


@pytest.mark.parametrize("compensation", [True, False])
def test_cascade_law_matches_the_paper_equations(bundle, rRT, compensation):
    """_kernel.cascade_law vs the independent NumPy derivation: s, F_hat, p_delta_d to 1e-9 relative;
    the returned command u reproduces the target u_hat through the valve map (eq. 38) where reachable
    (1e-10 of the summed magnitudes of its terms; measured ~3e-15), saturates at +-5 V where not. Exact inverse
    (inverse_blend = 0)."""
    c = CascadeController(bundle, friction_compensation=compensation, inverse_blend=0.0)
    free = random_controller_inputs(c, seed=99 + compensation, n=300)
    solved = random_controller_inputs(c, seed=199 + compensation, n=1000, target_band=3e7)
    x = {k: np.concatenate([free[k], solved[k]]) for k in free}
    n = x["y"].size
    ref = reference_law(x, c)
    out = np.array([kernel_law(c, x, i) for i in range(n)])
    u, F_hat, p_delta_d, s = out[:, 0], out[:, 1], out[:, 2], out[:, 3]
    np.testing.assert_allclose(s, ref["s"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(F_hat, ref["F_hat"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p_delta_d, ref["p_delta_d"], rtol=1e-9, atol=1e-6)

    valve = bundle.valve
    top = valve.u_hat(x["p1"], x["p2"], ref["V1"], ref["V2"], np.full(n, 5.0), rRT)
    bottom = valve.u_hat(x["p1"], x["p2"], ref["V1"], ref["V2"], np.full(n, -5.0), rRT)
    target = ref["u_hat"]
    reachable = (target <= top) & (target >= bottom)
    assert reachable.sum() > 250 and (~reachable).sum() > 100
    back = valve.u_hat(x["p1"], x["p2"], ref["V1"], ref["V2"], u, rRT)
    # scale: the terms summed into u_hat (cancellation makes a pure relative test unfair)
    scale = np.abs(ref["dp_delta_d"]) + np.abs(ref["h_hat"]) + c.Kp * np.abs(x["p1"] - x["p2"] - ref["p_delta_d"])
    err = np.abs(back - target)[reachable] / scale[reachable]
    assert err.max() < 1e-10, err.max()
    np.testing.assert_array_equal(u[~reachable], np.where(target[~reachable] > 0, 5.0, -5.0))


def test_cascade_law_blend_band_near_zero(bundle, rRT):
    """With the default inverse_blend B, |u_hat| < B is mapped linearly between 0 V and the exact
    command for +-B (no jump across the dead zone); |u_hat| >= B is the exact inverse."""
    c = CascadeController(bundle)
    B = c.inverse_blend
    assert B > 0
    x = random_controller_inputs(c, seed=5, n=600, target_band=3 * B)
    n = x["y"].size
    ref = reference_law(x, c)
    out = np.array([kernel_law(c, x, i) for i in range(n)])
    u, target = out[:, 0], ref["u_hat"]
    valve = bundle.valve
    inside = np.abs(target) < B
    assert inside.sum() > 100 and (~inside).sum() > 100
    edge = valve.inverse(x["p1"], x["p2"], ref["V1"], ref["V2"], np.sign(target) * B, rRT)
    np.testing.assert_allclose(u[inside], edge[inside] * np.abs(target[inside]) / B, rtol=1e-6, atol=1e-9)
    exact = valve.inverse(x["p1"], x["p2"], ref["V1"], ref["V2"], target, rRT)
    np.testing.assert_allclose(u[~inside], exact[~inside], rtol=1e-7, atol=1e-9)


def test_zero_error_at_rest_commands_zero(bundle):
    """At rest on the reference with p_delta = p_delta_d = 0 and z_hat = 0 every term vanishes:
    u_hat = 0 and u = 0 V (eqs 26, 31, 35)."""
    c = CascadeController(bundle, inverse_blend=0.0)
    x = {k: np.array([0.0]) for k in ("v", "zh", "vd", "ad", "jd")}
    x.update(y=np.array([0.4]), yd=np.array([0.4]), p1=np.array([4e5]), p2=np.array([4e5]))
    u, F_hat, p_delta_d, s, m, g, _ = kernel_law(c, x, 0)
    assert (u, F_hat, p_delta_d, s) == (0.0, 0.0, 0.0, 0.0)
    assert m == 0.0 and g == pytest.approx(bundle.friction.Fs)
    assert math.isclose(reference_law(x, c)["u_hat"][0], 0.0, abs_tol=1e-12)
