"""The Lyapunov function of the Stability Analysis decreases outside a small residual set.

Theorem (paper, "Stability Analysis"): with the plant's parameters known exactly and F_e = 0,
2V = M s^2 + p_tilde^2 + z_tilde^2/K (eq. 39) satisfies dV/dt <= -alpha |rho|^2 + D_bar |rho| (eq. 52),
so V decreases while |rho| > D_bar/alpha (eq. 53) and the errors end in a residual set R.
Here s = v - v_ref + lambda (y - y_ref) with the TRUE velocity (column ``v``, eq. 27),
p_tilde = (p1 - p2) - p_delta_d (eq. 17), z_tilde = z - z_hat (true minus observed bristle state).

Plant and controller are both ``Bundle.paper()``, no noise, the paper's gains, the polynomial
trajectory (one 8 s cycle: both rises, both holds, both reversals). The loop is started far from the
reference: y0 off y_d(0) by up to +0.1 m and/or (p1, p2) far from the desired pressure difference.

Residual set: V_res = 2 x max V of the unperturbed run over t >= 1 s (its steady tracking). The factor
2 covers that the residual set R is a set, not the nominal trajectory: with stick-slip and the valve's
dead zone the piston can come to rest at neighbouring equilibria during the holds.

Numerical scale: p_tilde^2 in Pa^2 (1e3-1e5 Pa) dominates V by 6-10 orders of magnitude over M s^2
and z_tilde^2/K, so the pressure and mechanical parts are also checked separately: their initial decay
rates are the ideal-case ones, 2 Kp (eq. 37) and 2 (KD + sigma0 sigma1 K)/M (eq. 30 with p_tilde ~ 0).

Velocity estimate: the Theorem assumes the true velocity. The main tests use velocity_filter_tau = 0
(raw backward difference at 1 kHz, exact enough without noise); with the paper's 5 ms filter the lag
lets V leave the residual set again briefly at the first velocity reversal (see the last test).
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import CascadeController, closed_loop
from servopneu.plant import Bundle

T_END = 8.0
WINDOW = 5          # samples: V(t + 5 ms) < V(t) wherever V(t) > V_res
RES_FACTOR = 2.0

Y_D0 = 0.05
PERTURBATIONS = {
    "y0+0.1m": {"y0": Y_D0 + 0.1},
    "y0-0.04m": {"y0": Y_D0 - 0.04},
    "p1>>p2": {"p0": (6.0e5, 2.0e5)},
    "p1<<p2": {"p0": (2.0e5, 6.0e5)},
    "y0+0.1m,p1<<p2": {"y0": Y_D0 + 0.1, "p0": (2.0e5, 6.0e5)},
    "y0+0.1m,p1>>p2": {"y0": Y_D0 + 0.1, "p0": (6.0e5, 2.0e5)},
}


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


def lyapunov_terms(frame, c: CascadeController):
    """(M s^2/2, p_tilde^2/2, z_tilde^2/(2K)) of eq. 39 along a closed-loop result."""
    M = c.bundle.rig.moving_mass
    s = (frame["v"] - frame["v_ref"] + c.lam * (frame["y"] - frame["y_ref"])).to_numpy()
    p_tilde = (frame["p1"] - frame["p2"] - frame["p_delta_d"]).to_numpy()
    z_tilde = (frame["z"] - frame["z_hat"]).to_numpy()
    return 0.5 * M * s**2, 0.5 * p_tilde**2, 0.5 * z_tilde**2 / c.K


def run_all(bundle, tau):
    c = CascadeController(bundle, velocity_filter_tau=tau)
    nominal = closed_loop(bundle, c, "paper-polynomial", T_END, check_stability=False)
    perturbed = {name: closed_loop(bundle, c, "paper-polynomial", T_END, check_stability=False, **kw)
                 for name, kw in PERTURBATIONS.items()}
    t = nominal["t"].to_numpy()
    V_nom = sum(lyapunov_terms(nominal, c))
    V_res = RES_FACTOR * V_nom[t >= 1.0].max()
    return {"c": c, "t": t, "nominal": nominal, "perturbed": perturbed, "V_res": V_res}


@pytest.fixture(scope="module")
def raw(bundle):
    """velocity_filter_tau = 0: the controller's velocity is the raw backward difference of y."""
    return run_all(bundle, 0.0)


@pytest.fixture(scope="module")
def filtered(bundle):
    """The paper's setting: 5 ms first-order filter on the backward difference."""
    return run_all(bundle, 0.005)


def test_terms_scale(raw):
    """p_tilde^2 dominates V (Pa^2): in steady tracking it is >= 1e4 times M s^2 + z_tilde^2/K."""
    c, t = raw["c"], raw["t"]
    Ms2, pt2, zt2 = lyapunov_terms(raw["nominal"], c)
    late = t >= 1.0
    assert np.median(pt2[late]) > 1e4 * np.median((Ms2 + zt2)[late])


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_V_decreases_outside_the_residual_set(raw, name):
    """Eqs 39, 52-53: from a large initial error (V(0) >= 100 V_res) V decreases over every 5 ms window
    that starts outside the residual set, enters it within 0.1 s and does not leave it again; the
    last 2 s lie inside it."""
    c, t, V_res = raw["c"], raw["t"], raw["V_res"]
    V = sum(lyapunov_terms(raw["perturbed"][name], c))
    assert V[0] >= 100 * V_res, (V[0], V_res)
    outside = V[:-WINDOW] > V_res
    not_decreasing = outside & ~(V[WINDOW:] < V[:-WINDOW])
    assert not not_decreasing.any(), f"V not decreasing at t = {t[:-WINDOW][not_decreasing][:5]} s"
    enter = int(np.argmax(V <= V_res))
    assert t[enter] < 0.1
    assert V[enter:].max() <= V_res
    assert V[t >= T_END - 2.0].max() <= V_res


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_perturbed_run_joins_the_nominal_trajectory(raw, name):
    """Convergence of the tracking errors (Theorem): after 1 s the perturbed run's position is within
    0.1 mm of the unperturbed run's (they may rest at neighbouring stick points during a hold)."""
    f, f0, t = raw["perturbed"][name], raw["nominal"], raw["t"]
    late = t >= 1.0
    assert np.max(np.abs(f["y"].to_numpy() - f0["y"].to_numpy())[late]) < 1e-4


@pytest.mark.parametrize("name", ["p1<<p2", "p1>>p2"])
def test_pressure_part_decays_at_2Kp(raw, name):
    """Eq. 37: in the ideal case dV2/dt = -Kp p_tilde^2 - A s p_tilde, so p_tilde^2/2 decays at 2 Kp = 300/s
    while it dominates (here: above 1e3 V_res) and the valve is not saturated. Within 20 %."""
    c, t, V_res = raw["c"], raw["t"], raw["V_res"]
    f = raw["perturbed"][name]
    _, pt2, _ = lyapunov_terms(f, c)
    sel = (pt2 > 1e3 * V_res) & (f["u"].abs().to_numpy() < 5.0)
    assert sel.sum() >= 5
    rate = -np.polyfit(t[sel], np.log(pt2[sel]), 1)[0]
    assert rate == pytest.approx(2 * c.Kp, rel=0.2)


@pytest.mark.parametrize("name", ["y0+0.1m", "y0-0.04m", "y0+0.1m,p1<<p2"])
def test_mechanical_part_decays_at_the_damping_rate(raw, name, bundle):
    """Eq. 28/30 with p_tilde ~ 0: M ds/dt = -(KD + sigma0 sigma1 K) s + ..., so M s^2/2 + z_tilde^2/(2K)
    decays at 2 (KD + sigma0 sigma1 K)/M = 28.2/s once the pressure loop has caught up
    (fit over 30-200 ms); within 15 %. It also ends in its own steady-tracking range."""
    c, t = raw["c"], raw["t"]
    fr = bundle.friction
    Ms2, _, zt2 = lyapunov_terms(raw["perturbed"][name], c)
    mech = Ms2 + zt2
    sel = (t >= 0.03) & (t <= 0.2)
    rate = -np.polyfit(t[sel], np.log(mech[sel]), 1)[0]
    expected = 2 * (c.KD + fr.sigma0 * fr.sigma1 * c.K) / bundle.rig.moving_mass
    assert rate == pytest.approx(expected, rel=0.15)
    Ms2_n, _, zt2_n = lyapunov_terms(raw["nominal"], c)
    assert mech[t >= 1.0].max() <= RES_FACTOR * (Ms2_n + zt2_n)[t >= 1.0].max()
    assert mech[0] > 30 * (Ms2_n + zt2_n)[t >= 1.0].max()


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_with_the_paper_velocity_filter(filtered, name):
    """With the paper's 5 ms velocity filter (not covered by the Theorem, which uses the true velocity),
    V still falls monotonically from the large initial error until it first reaches the residual set,
    within 0.1 s, and ends in it. Measured: for y0 + 0.1 m the filter lag lets V leave the set again
    at the first velocity reversal (t ~ 0.3 s, 1.0 V_res; with p1 >> p2 as well, 3.3 V_res at 49 ms);
    the excursion stays below 10 V_res."""
    c, t, V_res = filtered["c"], filtered["t"], filtered["V_res"]
    V = sum(lyapunov_terms(filtered["perturbed"][name], c))
    assert V[0] >= 100 * V_res
    enter = int(np.argmax(V <= V_res))
    assert t[enter] < 0.1
    assert enter > WINDOW
    assert np.all(V[WINDOW:enter] < V[:enter - WINDOW])   # monotone over 5 ms windows until entry
    assert V[enter:].max() < 10 * V_res
    assert V[t >= T_END - 2.0].max() <= V_res
