"""Clamped-piston chamber dynamics (paper eqs 2-5 with y' = 0), both valve models.

References
----------
* paper eq. 2 (and 3): with the piston clamped, dp_i/dt = r R T q_mi / V_i, i.e. the mass that
  entered chamber i is Delta p_i V_i / (r R T) (adiabatic, as in the paper's model; docs/explanation/models.md
  "Perondi-Guenther", the blocked-piston experiment).
* docs/explanation/models.md: charging flow -> 0 as p -> ps, discharging flow -> 0 as p -> p_atm, so a chamber left
  open to supply ends at ps and one open to exhaust at p_atm.
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.plant import Bundle, ISO6358Valve, pressure_rates, simulate

PG_BUNDLE = Bundle.paper()
ISO_BUNDLE = Bundle.paper().replace(valve=ISO6358Valve.paper())
BUNDLES = [pytest.param(PG_BUNDLE, id="perondi-guenther"), pytest.param(ISO_BUNDLE, id="iso6358")]


def rRT(bundle):
    rig = bundle.rig
    return rig.heat_capacity_ratio * rig.gas_constant * rig.temperature


@pytest.mark.parametrize("bundle", BUNDLES)
@pytest.mark.parametrize("y0", [0.05, 0.5, 0.95])
def test_clamped_chambers_converge_to_supply_and_atmosphere(bundle, y0):
    """u = +5 V: p1 -> ps and p2 -> p_atm; u = -5 V: the reverse. Within 0.5 % in 0.5 s (measured
    at most 0.44 s, in the large chamber-2 volume at y = 0.05), to 1e-9 relative after 3 s.
    The piston does not move (y = y0, v = 0 throughout)."""
    ps, pa = bundle.rig.supply_pressure, bundle.rig.atmospheric_pressure
    for u, (end1, end2) in ((5.0, (ps, pa)), (-5.0, (pa, ps))):
        run = simulate(bundle, np.full(3000, u), dt=1e-3, y0=y0, clamp=True)
        assert np.all(run.y == y0) and np.all(run.v == 0.0)
        late = run.t >= 0.5
        np.testing.assert_allclose(run.p1[late], end1, rtol=5e-3)
        np.testing.assert_allclose(run.p2[late], end2, rtol=5e-3)
        p1, p2 = run.attrs["final_state"][2:4]
        assert p1 == pytest.approx(end1, rel=1e-9) and p2 == pytest.approx(end2, rel=1e-9)
        # monotone approach, no overshoot beyond the physical ends: within 1e-5 ps (7 Pa). Measured:
        # exact for PG; ISO at y = 0.05 (V1 = 2.1e-5 m^3) overshoots ps by 1.5 Pa (2e-6) where the
        # linearly-implicit step meets the steep ISO curve near p/ps = 0.999, then settles back.
        tol = 1e-5 * ps
        for col, rising in (("p1", u > 0), ("p2", u < 0)):
            d = np.diff(run[col].to_numpy())
            assert np.all(d >= -tol) if rising else np.all(d <= tol), col
            assert run[col].max() <= ps + tol and run[col].min() >= pa - tol, col


@pytest.mark.parametrize("bundle", BUNDLES)
@pytest.mark.parametrize("y0", [0.2, 0.5, 0.8])
def test_clamped_chamber_mass_conservation(bundle, y0):
    """Integral of q_mi dt (trapezoid of valve.mass_flow(i, p_i(t), u) on dt = 1e-4 s) equals
    Delta p_i V_i / (r R T) (paper eq. 2 with y' = 0) within 0.5 %, both chambers, a command
    sequence charging, venting, in the dead zone, and partly open; start 2 / 5 bar.
    Measured: 0.03 .. 0.09 % of Delta m (largest in the smaller chamber, where the pressure moves fastest).
    """
    dt = 1e-4
    t = np.arange(20000) * dt
    u = np.select([t < 0.5, t < 1.0, t < 1.5], [4.0, -2.5, 0.1], default=1.0)
    run = simulate(bundle, u, dt=dt, y0=y0, clamp=True, p0=(2e5, 5e5))
    volumes = bundle.rig.volumes(y0)
    for chamber, V in zip((1, 2), volumes):
        p = run[f"p{chamber}"].to_numpy()
        # u[k] is held on [t_k, t_k+1]: both trapezoid ends use it
        q_left = bundle.valve.mass_flow(chamber, p[:-1], u[:-1])
        q_right = bundle.valve.mass_flow(chamber, p[1:], u[:-1])
        m_in = np.sum(0.5 * (q_left + q_right) * dt)
        dm = (p[-1] - p[0]) * V / rRT(bundle)
        assert abs(dm) > 1e-5  # kg: the experiment moves a real amount of air
        assert m_in == pytest.approx(dm, rel=5e-3), chamber
    # in the dead-zone segment the pressures hold exactly
    hold = (t >= 1.0) & (t < 1.5)
    assert np.ptp(run.p1[hold][1:]) == 0.0 and np.ptp(run.p2[hold][1:]) == 0.0


def test_pressure_rates_clamped_is_eq2():
    """pressure_rates with v = 0 is r R T q / V (eq. 2, 3); with v != 0 adds -/+ r A v p / V."""
    rig = PG_BUNDLE.rig
    y, p1, p2, q1, q2 = 0.3, 3e5, 4e5, 2e-3, -1e-3
    V1, V2 = rig.volumes(y)
    d1, d2 = pressure_rates(rig, y, 0.0, p1, p2, q1, q2)
    assert d1 == pytest.approx(rRT(PG_BUNDLE) * q1 / V1, rel=1e-14)
    assert d2 == pytest.approx(rRT(PG_BUNDLE) * q2 / V2, rel=1e-14)
    v = 0.2
    d1, d2 = pressure_rates(rig, y, v, p1, p2, 0.0, 0.0)
    r, A = rig.heat_capacity_ratio, rig.piston_area
    assert d1 == pytest.approx(-A * r * v * p1 / V1, rel=1e-14)
    assert d2 == pytest.approx(A * r * v * p2 / V2, rel=1e-14)
