"""A chamber with a tiny volume (piston 1 mm from the end stop) fills and empties within about a
millisecond; the simulator refines its substeps there (``_kernels.tick_substeps``) so that such
events stay accurate, not only stable.

Reference: an independent SciPy Radau integration (rtol 1e-10) of the clamped-chamber
equation dp1/dt = r R T q_m1(p1, u) / V1 (paper eq. 4 with dy/dt = 0).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from servopneu.plant import Bundle, ISO6358Valve, PerondiGuenther, simulate

Y_CLAMP = 1e-3  # m: V1 = A y + V10 = 2.4e-6 m^3


def _radau_clamped(bundle: Bundle, u: np.ndarray, dt: float, p0: float) -> np.ndarray:
    rig = bundle.rig
    V1 = rig.piston_area * Y_CLAMP + rig.dead_volume_1
    rRT = rig.heat_capacity_ratio * rig.gas_constant * rig.temperature
    out = np.empty(u.size)
    p = p0
    for k in range(u.size):
        out[k] = p
        sol = solve_ivp(lambda _t, x: [rRT * float(bundle.valve.mass_flow(1, x[0], u[k])) / V1], (0.0, dt), [p],
                        method="Radau", rtol=1e-10, atol=1e-3)
        p = sol.y[0, -1]
    return out


@pytest.mark.parametrize("valve", [PerondiGuenther.paper(), ISO6358Valve.paper()], ids=lambda v: v.model)
@pytest.mark.parametrize("max_step", [1e-3, 5e-4])
def test_tiny_chamber_fill_and_dump_match_radau(valve, max_step):
    """Full opening for 40 ms (fill from 1.2 bar to supply), then full reverse (dump to atmosphere):
    with 1 ms or 0.5 ms requested steps the pressure stays within 8 kPa (1.3 % of the swing) of
    Radau at every sample and within 1 kPa RMS over the 80 ms (measured: 6.4 kPa max, in the first
    sample of the dump, and 0.81 kPa RMS; without the refinement it was 60 kPa and 5 kPa)."""
    bundle = Bundle.paper().replace(valve=valve)
    dt = 1e-3
    t = np.arange(80) * dt
    u = np.where(t < 0.04, 5.0, -5.0)
    run = simulate(bundle, u, dt=dt, y0=Y_CLAMP, p0=(1.2e5, 6e5), clamp=True, max_step=max_step)
    ref = _radau_clamped(bundle, u, dt, 1.2e5)
    err = run["p1"].to_numpy() - ref
    assert ref[39] > 0.99 * valve.supply_pressure          # filled within the 40 ms
    assert ref[-1] < 1.01 * valve.atmospheric_pressure     # and dumped
    assert np.max(np.abs(err)) < 8e3
    assert np.sqrt(np.mean(err**2)) < 1e3
