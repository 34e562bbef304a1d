"""No silent repair in the plant (issue 7, item 7): clamp with a velocity, chamber 3, the substep cap.

References
----------
* paper eq. 4 (clamped chamber 1): dp1/dt = r R T q_m1(p1, u) / V1, V1 = A y + V10;
* ``_kernels.tick_substeps``: a tick is refined so that a pressure changes by at most 5 % per
  substep, at most ``MAX_REFINE`` (128) times the requested substeps.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from servopneu.plant import AccuracyWarning, Bundle, InputError, ISO6358Valve, simulate, valve_flow
from servopneu.plant._kernels import MAX_REFINE

PAPER = Bundle.paper()
Y_CLAMP = 1e-3  # m: V1 = 2.4e-6 m^3, a chamber that fills within about a millisecond


def test_clamp_with_a_velocity_is_an_error():
    u = np.zeros(5)
    with pytest.raises(InputError, match=r"^v0: expected 0 m/s with clamp=True \(a clamped piston does not move\), "
                                         r"found 0\.1$"):
        simulate(PAPER, u, clamp=True, v0=0.1)
    run = simulate(PAPER, u, clamp=True, v0=0.0)  # zero is what a clamp means: fine
    assert (run["v"] == 0.0).all()
    assert (simulate(PAPER, u, clamp=False, v0=0.1)["v"].iloc[1] != 0.0)  # unclamped, v0 is used


@pytest.mark.parametrize("chamber", [3, 0, -1, 1.0, True, "1"])
def test_chamber_other_than_1_or_2_is_an_input_error(chamber):
    for valve in (PAPER.valve, ISO6358Valve.paper()):
        with pytest.raises(InputError, match=rf"^chamber: expected 1 or 2, found {chamber!r}$"):
            valve.mass_flow(chamber, 3e5, 1.0)
        with pytest.raises(InputError, match=r"^chamber: expected 1 or 2"):
            valve.opening(chamber, 1.0)
    # numpy integers are integers
    assert valve.mass_flow(np.int64(2), 3e5, 1.0) == valve.mass_flow(2, 3e5, 1.0)


def test_compiled_mass_flow_refuses_chamber_3():
    """The kernel entry point: chamber 3 would read past the opening table (no bounds checks in
    compiled code); it raises instead."""
    k = PAPER.valve.kernel
    args = (np.array([3e5]), np.array([1.0]), k.kind, k.knots, k.opening, k.coef, k.cond)
    with pytest.raises(InputError, match=r"^chamber: expected 1 or 2$"):
        valve_flow.mass_flow_array(3, *args)
    assert valve_flow.mass_flow_array(1, *args)[0] == PAPER.valve.mass_flow(1, 3e5, 1.0)


def _rate_need(bundle: Bundle, p1: float, u: float, dt: float) -> float:
    """dt |dp1/dt| / (5 % p1) for the clamped chamber 1 at Y_CLAMP (paper eq. 4): the substeps the
    5 % rule asks for in a tick starting at p1."""
    rig = bundle.rig
    V1 = rig.piston_area * Y_CLAMP + rig.dead_volume_1
    rRT = rig.heat_capacity_ratio * rig.gas_constant * rig.temperature
    dp = rRT * float(bundle.valve.mass_flow(1, p1, u)) / V1
    return dt * abs(dp) / (0.05 * p1)


def test_substep_cap_warns_once_with_count_and_times():
    """Full opening, then full reverse, on a 2.4e-6 m^3 chamber at 10 ms samples (nsub = 1): the
    first tick of each phase asks for ~1150 and ~195 substeps (eq. 4), above the 128 cap, so two
    samples are named, at t = 0 s and t = 0.2 s."""
    dt = 1e-2
    u = np.where(np.arange(40) < 20, 5.0, -5.0)
    p0 = (1.2e5, 6e5)
    assert _rate_need(PAPER, p0[0], 5.0, dt) > MAX_REFINE  # measured 1148
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = simulate(PAPER, u, dt=dt, y0=Y_CLAMP, p0=p0, clamp=True, max_step=dt)
    assert _rate_need(PAPER, run["p1"].iloc[20], -5.0, dt) > MAX_REFINE  # measured 195: the dump
    assert _rate_need(PAPER, run["p1"].iloc[5], 5.0, dt) < 1.0  # filled: nothing to refine
    accuracy = [w for w in caught if issubclass(w.category, AccuracyWarning)]
    assert len(accuracy) == 1  # once per run
    message = str(accuracy[0].message)
    assert f"cap ({MAX_REFINE} x 1 substeps per 0.01 s sample) in 2 of 40 samples" in message
    assert "first at t = 0 s, last at t = 0.2 s" in message
    assert run.attrs["capped_ticks"] == 2
    assert issubclass(AccuracyWarning, UserWarning)


def test_no_warning_below_the_cap():
    """The same run at 1 ms samples asks for ~115 substeps in its first tick (< 128): no warning."""
    dt = 1e-3
    assert 100 < _rate_need(PAPER, 1.2e5, 5.0, dt) < MAX_REFINE
    u = np.where(np.arange(40) < 20, 5.0, -5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        run = simulate(PAPER, u, dt=dt, y0=Y_CLAMP, p0=(1.2e5, 6e5), clamp=True, max_step=dt)
    assert run.attrs["capped_ticks"] == 0


def test_stiffness_only_cap_is_counted_but_not_warned():
    """ISO 6358's laminar region (p/ps > 0.999) makes a filled 2.4e-6 m^3 chamber stiff while its
    pressure rate is ~0: the stiffness rule hits the cap, but the linearly-implicit update is exact
    at the equilibrium, so no warning (tests/plant/test_stiff_ends.py: within 6.4 kPa of Radau)."""
    bundle = PAPER.replace(valve=ISO6358Valve.paper())
    u = np.where(np.arange(40) < 20, 5.0, -5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        run = simulate(bundle, u, dt=1e-3, y0=Y_CLAMP, p0=(1.2e5, 6e5), clamp=True, max_step=1e-3)
    assert run.attrs["capped_ticks"] == 0
    assert run.attrs["stiff_capped_ticks"] > 10  # measured 35 of 40
