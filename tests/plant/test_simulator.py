"""The simulator's public entry points: ``simulate`` (the whole rig, paper eqs 4-9) and
``simulate_mechanics`` (eq. 12 with LuGre).

References
----------
* paper eqs 4-6 (chambers, piston M y'' + F_a + F_e = A (p1 - p2)), 7-9 (LuGre); stroke L = 1 m.
* docs/reference/rig-file.md#schema: y in [0, L], 0 at the chamber-1 end; positive u moves the piston
  towards larger y.
* plant/_kernels.py: the integrator is first order (implicit damping, exact bristle update,
  linearly-implicit pressures), so halving the step halves the error.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from servopneu.plant import (
    DEFAULT_MAX_STEP,
    Bundle,
    InputError,
    ISO6358Valve,
    LuGre,
    simulate,
    simulate_mechanics,
)

BUNDLE = Bundle.paper()
L = BUNDLE.rig.stroke


# ---------------------------------------------------------------------------------------------
# end stops


@pytest.mark.parametrize("bundle", [BUNDLE, BUNDLE.replace(valve=ISO6358Valve.paper())], ids=["pg", "iso"])
@pytest.mark.parametrize("u0, y0, stop", [(5.0, 0.5, L), (-5.0, 0.5, 0.0), (5.0, 0.0, L), (-5.0, L, 0.0)])
def test_full_open_drives_to_the_stop_and_stays(bundle, u0, y0, stop):
    """Full-open command: the piston reaches the stop within 1 s (measured 0.32 s from mid-stroke,
    0.58 s from the far end), never leaves [0, L], and rests there with v = 0 exactly."""
    run = simulate(bundle, np.full(3000, u0), y0=y0)
    y, v = run.y.to_numpy(), run.v.to_numpy()
    assert np.all((y >= 0.0) & (y <= L))
    at_stop = np.flatnonzero(y == stop)
    assert at_stop.size > 0 and run.t[at_stop[0]] < 1.0
    assert np.all(np.diff(at_stop) == 1)  # once there, it stays
    assert at_stop[-1] == y.size - 1
    np.testing.assert_array_equal(v[at_stop], 0.0)
    yf, vf = run.attrs["final_state"][:2]
    assert yf == stop and vf == 0.0
    assert np.all(np.isfinite(run[["p1", "p2", "z"]].to_numpy()))


def test_bang_bang_between_the_stops():
    """Full command switching sign every second, 6 s: both stops hit, y always in [0, L]."""
    t = np.arange(6000) * 1e-3
    u = np.where(np.floor(t) % 2 == 0, 5.0, -5.0)
    run = simulate(BUNDLE, u, y0=0.5)
    y = run.y.to_numpy()
    assert y.min() == 0.0 and y.max() == L
    assert np.all((y >= 0.0) & (y <= L))
    assert np.all(run.v[(y == 0.0) | (y == L)] == 0.0)


def test_rest_is_an_equilibrium_and_external_force_pushes_towards_chamber_1():
    """u in the dead zone, equal pressures, F_e = 0: nothing moves. F_e = 100 N (> Fs = 38.5 N)
    with M y'' + F_a + F_e = A (p1 - p2) (eq. 6) pushes the piston towards y = 0 against the
    air spring of the closed chambers."""
    p = (3e5, 3e5)
    still = simulate(BUNDLE, np.zeros(500), y0=0.4, p0=p)
    assert np.all(still.y == 0.4) and np.all(still.v == 0.0)
    pushed = simulate(BUNDLE, np.zeros(500), y0=0.4, p0=p, external_force=100.0)
    assert pushed.y.iloc[-1] < 0.4 - 1e-2  # measured 0.318 m: the closed chambers act as an air spring
    assert np.all(pushed.y <= 0.4) and pushed.v[1] < 0
    assert pushed.p1.iloc[-1] > p[0] > pushed.p2.iloc[-1]  # chamber 1 compressed, chamber 2 expanded
    # a force below the static friction level moves it only in presliding (|dy| ~ 3 Fs/sigma0 = 26 mm max)
    held = simulate(BUNDLE, np.zeros(2000), y0=0.4, p0=p, external_force=20.0)
    assert 0 < 0.4 - held.y.iloc[-1] < 3 * 38.5 / 4500


# ---------------------------------------------------------------------------------------------
# step-size convergence

def _open_loop(max_step):
    t = np.arange(2000) * 1e-3
    return simulate(BUNDLE, 1.5 * np.sin(2 * np.pi * t) + 0.3, 1e-3, y0=0.3, max_step=max_step)


def _difference(a, b):
    dy = np.max(np.abs(a.y.to_numpy() - b.y.to_numpy()))
    dp = max(np.max(np.abs(a.p1.to_numpy() - b.p1.to_numpy())), np.max(np.abs(a.p2.to_numpy() - b.p2.to_numpy())))
    return dy, dp


def test_step_size_convergence():
    """2 s open loop, u = 1.5 sin(2 pi t) + 0.3 V from y0 = 0.3 m.

    DEFAULT_MAX_STEP (5e-4 s) vs half of it: max |dy| < 0.3 mm and max |dp| < 0.6 kPa (measured
    0.240 mm / 0.464 kPa; the brief's earlier measurement was 0.46 mm / 0.9 kPa, the kernels have
    improved since). Next halvings: error ratio 2 +- 0.4 (first order; measured 2.002 for y and
    2.007 for p, twice).
    """
    assert DEFAULT_MAX_STEP == 5e-4
    runs = [_open_loop(DEFAULT_MAX_STEP / 2**k) for k in range(4)]
    assert runs[0].y.max() > 0.8  # the run does travel (0.30 -> 0.85 m)
    diffs = [_difference(a, b) for a, b in zip(runs[:-1], runs[1:])]
    dy0, dp0 = diffs[0]
    assert dy0 < 0.3e-3
    assert dp0 < 0.6e3
    for (dy_a, dp_a), (dy_b, dp_b) in zip(diffs[:-1], diffs[1:]):
        assert dy_a / dy_b == pytest.approx(2.0, abs=0.4)
        assert dp_a / dp_b == pytest.approx(2.0, abs=0.4)


# ---------------------------------------------------------------------------------------------
# outputs


def test_simulate_output_frame():
    u = np.linspace(-1, 1, 250)
    run = simulate(BUNDLE, u, dt=2e-3, y0=0.25, p0=(2e5, 3e5), v0=0.01, z0=1e-3)
    assert list(run.columns) == ["t", "y", "v", "p1", "p2", "z", "u"]
    assert len(run) == u.size
    np.testing.assert_allclose(run.t, np.arange(250) * 2e-3, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(run.u, u)
    first = run.iloc[0]
    assert (first.y, first.v, first.p1, first.p2, first.z) == (0.25, 0.01, 2e5, 3e5, 1e-3)
    assert len(run.attrs["final_state"]) == 5 and run.attrs["dt"] == 2e-3 and run.attrs["clamp"] is False
    # defaults: mid-stroke, both chambers at the mean of supply and atmosphere
    d = simulate(BUNDLE, [0.0])
    p_mid = 0.5 * (BUNDLE.rig.supply_pressure + BUNDLE.rig.atmospheric_pressure)
    assert (d.y[0], d.p1[0], d.p2[0], d.v[0], d.z[0]) == (L / 2, p_mid, p_mid, 0.0, 0.0)
    # a scalar external force is a constant; per-sample forces are accepted
    simulate(BUNDLE, u, external_force=np.zeros(250))


def test_simulate_mechanics_output_frame():
    fr = LuGre.canudas1995()
    run = simulate_mechanics(fr, 1.0, np.full(101, 0.5), 0.1, dt=1e-3, y0=0.2, v0=0.0, z0=1e-6)
    assert list(run.columns) == ["t", "y", "v", "z", "friction"]
    assert len(run) == 101
    assert run.t.iloc[-1] == pytest.approx(0.1, abs=1e-15)
    assert (run.y[0], run.v[0], run.z[0]) == (0.2, 0.0, 1e-6)
    assert run.friction[0] == pytest.approx(fr.sigma0 * 1e-6, rel=1e-12)  # at rest F_a = sigma0 z
    # a Python callable and the same force as samples agree (same integrator)
    a = simulate_mechanics(fr, 1.0, lambda t, y, v: 1.2, 0.1)
    b = simulate_mechanics(fr, 1.0, np.full(101, 1.2), 0.1)
    np.testing.assert_allclose(a.y, b.y, rtol=1e-12, atol=1e-18)


def test_compiled_mechanics_is_the_substep_update_applied_in_turn():
    """mechanics_samples (one compiled loop that carries 1/g(v) between substeps) gives, bit for bit,
    what piston_update gives applied substep by substep with the force interpolated linearly (eq. 12)."""
    from servopneu.plant import _kernels
    from servopneu.plant.simulator import mechanics_samples

    rng = np.random.default_rng(7)
    fr = LuGre(sigma0=2.0e4, sigma1=90.0, sigma2=60.0, Fc=35.0, Fs=48.0, vs=0.011)
    force = np.ascontiguousarray(40.0 * np.sin(np.linspace(0.0, 9.0, 400)) + rng.normal(0.0, 3.0, 400))
    dt, nsub, mass = 1e-3, 6, 3.1
    out = mechanics_samples(fr, mass, force, dt, nsub, 0.2, 0.004, 1.0e-4)
    y, v, z, h, arr = 0.2, 0.004, 1.0e-4, dt / nsub, fr.as_array()
    for k in range(force.size - 1):
        assert (out[k, 0], out[k, 1], out[k, 2]) == (y, v, z), k
        for j in range(nsub):
            f = force[k] + (force[k + 1] - force[k]) * (j / nsub)
            y, v, z = _kernels.piston_update(y, v, z, f, h, mass, arr, -np.inf, np.inf)
    assert (out[-1, 0], out[-1, 1], out[-1, 2]) == (y, v, z)


# ---------------------------------------------------------------------------------------------
# input validation


@pytest.mark.parametrize(
    "kwargs, key",
    [
        (dict(u=[0.0, math.nan, 0.0]), "u"),
        (dict(u=[0.0, math.inf]), "u"),
        (dict(u=[]), "u"),
        (dict(u=[[0.0, 0.0]]), "u"),
        (dict(u=[0.0, 0.0], y0=-0.1), "y0"),
        (dict(u=[0.0, 0.0], y0=1.5), "y0"),
        (dict(u=[0.0, 0.0], y0=math.nan), "y0"),
        (dict(u=[0.0, 0.0], dt=-1e-3), "dt"),
        (dict(u=[0.0, 0.0], dt=0.0), "dt"),
        (dict(u=[0.0, 0.0], dt=math.nan), "dt"),
        (dict(u=[0.0, 0.0], max_step=-1.0), "max_step"),
        (dict(u=[0.0, 0.0], p0=(-1.0, 2e5)), r"p0\[0\]"),
        (dict(u=[0.0, 0.0], p0=(2e5, math.nan)), r"p0\[1\]"),
        (dict(u=[0.0, 0.0], external_force=[1.0]), "external_force"),
        (dict(u=[0.0, 0.0], external_force=math.inf), "external_force"),
    ],
)
def test_simulate_rejects_bad_input(kwargs, key):
    kwargs = dict(kwargs)
    u = kwargs.pop("u")
    with pytest.raises(InputError, match=rf"^{key}:"):
        simulate(BUNDLE, u, **kwargs)


@pytest.mark.parametrize(
    "key, value",
    [("v0", math.nan), ("v0", math.inf), ("z0", math.nan), ("z0", -math.inf), ("v0", "1"),
     ("y0", "0.3"), ("p0", (1e5,)), ("p0", 3e5)],
)
def test_simulate_rejects_bad_initial_state(key, value):
    """BUG (plant/simulator.py, simulate): v0 and z0 are not validated (NaN runs silently and
    returns NaN positions; the string "1" is accepted); a string y0 raises TypeError and a p0
    that is not a pair raises IndexError / TypeError instead of InputError (errors.py: anything
    but InputError escaping is a bug, exit status 1)."""
    with pytest.raises(InputError, match=rf"^{key}\b"):
        simulate(BUNDLE, [0.0, 0.0], **{key: value})


@pytest.mark.parametrize(
    "kwargs, key",
    [
        (dict(mass=0.0), "mass"),
        (dict(mass=-1.0), "mass"),
        (dict(t_end=0.0), "t_end"),
        (dict(dt=-1e-3), "dt"),
        (dict(max_step=0.0), "max_step"),
        (dict(force=np.ones(3)), "force"),  # too few samples
        (dict(force=np.r_[1.0, math.nan, np.ones(10)]), "force"),
        (dict(force=lambda t, y, v: math.nan), "force"),
        (dict(friction="lugre"), "friction"),
    ],
)
def test_simulate_mechanics_rejects_bad_input(kwargs, key):
    args = dict(friction=LuGre.canudas1995(), mass=1.0, force=np.ones(12), t_end=0.01, dt=1e-3)
    args.update(kwargs)
    with pytest.raises(InputError, match=rf"^{key}:"):
        simulate_mechanics(**args)


@pytest.mark.parametrize("key", ["y0", "v0", "z0"])
def test_simulate_mechanics_rejects_non_finite_initial_state(key):
    """BUG (plant/simulator.py, simulate_mechanics): y0, v0, z0 are not validated; NaN runs
    silently and returns NaN."""
    with pytest.raises(InputError, match=rf"^{key}:"):
        simulate_mechanics(LuGre.canudas1995(), 1.0, np.ones(12), 0.01, **{key: math.nan})


@numba.njit
def _nan_force(t, y, v):
    return math.nan if t > 0.005 else 1.0


def test_simulate_mechanics_rejects_non_finite_compiled_force():
    """BUG (plant/simulator.py, simulate_mechanics): a plain Python force returning NaN raises
    InputError ("force: the callable returned nan at t = ..."), a numba-compiled one is not checked
    and the run returns NaN silently. Both paths should behave the same."""
    with pytest.raises(InputError, match="^force:"):
        simulate_mechanics(LuGre.canudas1995(), 1.0, _nan_force, 0.01)
