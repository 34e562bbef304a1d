"""The LuGre benchmark experiments of Canudas de Wit, Olsson, Astrom, Lischinsky (1995),
"A new model for control of systems with friction", IEEE TAC 40(3), as listed in docs/explanation/pitfalls.md#in-the-literature
("Benchmarks from the literature for a LuGre implementation"): parameter set ``LuGre.canudas1995()``,
unit mass.

Every experiment is run with the package's ``simulate_mechanics`` (or, for the imposed-velocity
experiment, with the package's ``bristle_update`` stepping) AND against an independent SciPy
``solve_ivp(method="Radau", rtol=1e-9)`` integration of the paper's eqs 7-8 with M y'' = F - F_a
(eq. 12), written in this file (``lugre_rhs``) without the package's kernels.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from servopneu.plant import LuGre, bristle_rate, bristle_update, simulate_mechanics, stribeck

FR = LuGre.canudas1995()
S0, S1, S2, FC, FS, VS = FR.sigma0, FR.sigma1, FR.sigma2, FR.Fc, FR.Fs, FR.vs
M = 1.0
Z_MAX = FS / S0
#: absolute tolerances of the reference for (y [m], v [m/s], z [m])
ATOL = [1e-13, 1e-12, 1e-15]


def _g(v):
    return FC + (FS - FC) * np.exp(-((v / VS) ** 2))


def lugre_rhs(force):
    """Right-hand side and Jacobian of (y, v, z)' for M y'' = force(t, y, v) - F_a, eqs 7-9.

    ``force`` returns (F, dF/dy, dF/dv).
    """

    def rhs(t, x):
        y, v, z = x
        g = _g(v)
        dz = v - S0 * abs(v) * z / g
        F, _, _ = force(t, y, v)
        return [v, (F - (S0 * z + S1 * dz + S2 * v)) / M, dz]

    def jac(t, x):
        y, v, z = x
        e = math.exp(-((v / VS) ** 2))
        g = FC + (FS - FC) * e
        dg = (FS - FC) * e * (-2.0 * v / VS**2)
        ddz_dv = 1.0 - S0 * z * (np.sign(v) * g - abs(v) * dg) / g**2
        ddz_dz = -S0 * abs(v) / g
        _, dFy, dFv = force(t, y, v)
        return np.array([
            [0.0, 1.0, 0.0],
            [dFy / M, (dFv - S1 * ddz_dv - S2) / M, -(S0 + S1 * ddz_dz) / M],
            [0.0, ddz_dv, ddz_dz],
        ])

    return rhs, jac


def radau(force, t_eval, x0=(0.0, 0.0, 0.0), breaks=()):
    """Reference solution at t_eval, restarted at the force's kinks ``breaks``; rows y, v, z, F_a."""
    rhs, jac = lugre_rhs(force)
    edges = [t_eval[0], *[b for b in breaks if t_eval[0] < b < t_eval[-1]], t_eval[-1]]
    x = np.array(x0, dtype=float)
    out = np.empty((3, t_eval.size))
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t_eval >= a) & (t_eval <= b)
        sol = solve_ivp(rhs, (a, b), x, method="Radau", rtol=1e-9, atol=ATOL, jac=jac, t_eval=t_eval[sel])
        assert sol.success, sol.message
        out[:, sel] = sol.y
        x = sol.y[:, -1]
    y, v, z = out
    friction = S0 * z + S1 * (v - S0 * np.abs(v) * z / _g(v)) + S2 * v
    return y, v, z, friction


# ---------------------------------------------------------------------------------------------
# (a) presliding hysteresis


def test_presliding_hysteresis_and_permanent_displacement():
    """(a) Force ramped slowly to 0.95 Fs, held, released to 0, held, to -0.95 Fs, held, back to 0.

    Quasi-statically eq. 8 is Dahl's model, dz/dy = 1 - sign(y') sigma0 z / Fs, which gives in units
    of Fs/sigma0 (our derivation): virgin branch to 0.95 Fs at y = ln 20 = 2.996; released to F = 0
    the piston stays at y = ln(20/1.95) = 2.328 (the permanent displacement); at -0.95 Fs it is at
    ln(20/1.95) - ln 20 = -ln 1.95 = -0.668; back at F = 0 it is at 0 again (-ln 1.95 + ln 1.95 = 0:
    the closed symmetric loop ends where the virgin curve began, so the permanent displacement
    is the one on release from one side, not after the full loop).

    Tolerances: closed forms within 1 % of the loop width; package vs Radau within 1e-3 of the loop
    width (measured 1.3e-5); each hold settles by less than 2 % of the loop width and is at rest
    (less than 1e-3 of it) in its last second.
    """
    f = 0.95 * FS
    knots_t = np.array([0.0, 10.0, 15.0, 25.0, 30.0, 50.0, 55.0, 65.0, 70.0])
    knots_f = np.array([0.0, f, f, 0.0, 0.0, -f, -f, 0.0, 0.0])
    dt = 1e-3
    t = np.arange(int(round(knots_t[-1] / dt)) + 1) * dt
    run = simulate_mechanics(FR, M, np.interp(t, knots_t, knots_f), knots_t[-1], dt=dt)
    y = run.y.to_numpy()

    def ramp(tt, _y, _v):
        return float(np.interp(tt, knots_t, knots_f)), 0.0, 0.0

    y_ref, *_ = radau(ramp, t, breaks=knots_t[1:-1])

    def at(time):
        return y[int(round(time / dt))]

    width = y.max() - y.min()
    unit = FS / S0
    assert width == pytest.approx(math.log(39) * unit, rel=0.01)  # ln 20 + ln 1.95
    # the loop, point by point, against Radau
    assert np.max(np.abs(y - y_ref)) < 1e-3 * width
    # the virgin branch, the permanent displacement on release, the reversed load, the closed loop
    assert at(15.0) == pytest.approx(math.log(20) * unit, abs=0.01 * width)
    assert at(30.0) == pytest.approx(math.log(20 / 1.95) * unit, abs=0.01 * width)
    assert at(30.0) > 0.5 * width  # non-zero permanent displacement on release
    assert at(55.0) == pytest.approx(-math.log(1.95) * unit, abs=0.01 * width)
    assert abs(at(70.0)) < 0.01 * width
    assert at(70.0) == pytest.approx(y_ref[-1], abs=1e-3 * width)
    # hysteresis: at F = 0 the piston is 2.33 Fs/sigma0 apart on the two branches
    assert at(30.0) - at(70.0) > 0.6 * width
    # holds at constant force: only the settling of the ramp's creep (measured 0.8 % of the width
    # at +-0.95 Fs, where the contact is soft, 0.02 % at F = 0), no sliding
    for a, b in ((10.0, 15.0), (25.0, 30.0), (50.0, 55.0), (65.0, 70.0)):
        assert abs(at(b) - at(a)) < 0.02 * width
        assert abs(at(b) - at(b - 1.0)) < 1e-3 * width


# ---------------------------------------------------------------------------------------------
# (b) frictional lag at imposed velocity

_bristle_update = numba.njit(bristle_update)
_bristle_rate = numba.njit(bristle_rate)
_stribeck = numba.njit(stribeck)


@numba.njit
def _imposed_velocity_run(omega, t_end, h):
    """Eq. 8 stepped with the package's exact update at the mid-step velocity (second order);
    F_a from eq. 7 at the step ends. Rows t, v, F_a."""
    n = int(round(t_end / h))
    out = np.empty((n + 1, 3))
    z = 0.0
    for k in range(n + 1):
        t = k * h
        v = 1e-3 * (np.cos(omega * t) + 1.5)
        g = _stribeck(v, FC, FS, VS)
        out[k, 0] = t
        out[k, 1] = v
        out[k, 2] = S0 * z + S1 * _bristle_rate(z, v, S0, g) + S2 * v
        vm = 1e-3 * (np.cos(omega * (t + 0.5 * h)) + 1.5)
        z = _bristle_update(z, vm, h, S0, _stribeck(vm, FC, FS, VS))
    return out


def _branches(t, v, F, omega):
    """F on the decreasing-velocity and increasing-velocity halves of a period, on a common v grid."""
    phase = (omega * t) % (2 * np.pi)
    dec = phase < np.pi  # v = 1e-3 (cos wt + 1.5) falls on (0, pi)
    grid = np.linspace(0.6e-3, 2.4e-3, 61)
    od, oi = np.argsort(v[dec]), np.argsort(v[~dec])
    return grid, np.interp(grid, v[dec][od], F[dec][od]), np.interp(grid, v[~dec][oi], F[~dec][oi])


def test_frictional_lag():
    """(b) v = 1e-3 (cos wt + 1.5), w = 1, 10, 25 rad/s; third period (after the transient).

    Assert: F on decreasing velocity < F on increasing velocity at every v of the loop's interior;
    the loop (area between the branches) grows with w; at w = 1 the loop hugs F_ss (within 0.01 N);
    package stepping (2e4 steps per period) vs Radau of eq. 8 with the same imposed v within
    1e-6 N (measured <= 4e-8 N). Measured areas [N m/s]: 4.7e-6, 4.4e-5, 8.8e-5.
    """
    areas = []
    for omega in (1.0, 10.0, 25.0):
        period = 2 * np.pi / omega
        out = _imposed_velocity_run(omega, 3 * period, period / 2e4)
        t, v, F = out.T

        def rhs(tt, zz, omega=omega):
            vv = 1e-3 * (math.cos(omega * tt) + 1.5)
            return [vv - S0 * abs(vv) * zz[0] / _g(vv)]

        sol = solve_ivp(rhs, (0.0, t[-1]), [0.0], method="Radau", rtol=1e-10, atol=1e-6 * Z_MAX, t_eval=t[::20])
        assert sol.success
        z_ref = sol.y[0]
        v_ref = v[::20]
        F_ref = S0 * z_ref + S1 * (v_ref - S0 * np.abs(v_ref) * z_ref / _g(v_ref)) + S2 * v_ref
        last = t >= 2 * period
        assert np.max(np.abs(F[::20] - F_ref)[last[::20]]) < 1e-6

        grid, f_dec, f_inc = _branches(t[last], v[last], F[last], omega)
        assert np.all(f_dec < f_inc), omega
        areas.append(np.trapezoid(f_inc - f_dec, grid))
        if omega == 1.0:
            fss = _g(grid) + S2 * grid
            assert np.max(np.abs(f_dec - fss)) < 0.01 and np.max(np.abs(f_inc - fss)) < 0.01
    assert areas[0] < areas[1] < areas[2]
    assert areas[2] > 5 * areas[0]


# ---------------------------------------------------------------------------------------------
# (c) break-away force against the rate of force increase


def _first_peak(F, drop=1e-3):
    """Peak of F before it first falls ``drop`` [N] below its running maximum, and its index."""
    k = int(np.argmax(np.maximum.accumulate(F) - F > drop))
    assert k > 0, "the friction force never dropped"
    i = int(np.argmax(F[:k]))
    return F[i], i


def _force_at_crossing(t, v, rate, threshold):
    k = int(np.argmax(v > threshold))
    assert k > 0
    tc = t[k - 1] + (threshold - v[k - 1]) / (v[k] - v[k - 1]) * (t[k] - t[k - 1])
    return rate * tc


RATES = (0.01, 0.1, 1.0, 3.0, 10.0, 30.0)
FAST_RATES = (3.0, 10.0, 30.0, 100.0, 300.0)


def test_break_away_force_against_force_rate():
    """(c) F = rate t from rest, unit mass. The answer depends on the definition of break-away:

    * Break-away force := the peak friction force F_a before it drops (docs/explanation/pitfalls.md#in-the-literature's definition).
      It FALLS as the rate rises, as docs/explanation/pitfalls.md#in-the-literature says, for rates 0.01 .. 30 N/s: measured
      1.4968, 1.4852, 1.4325, 1.3638, 1.2203, 1.0249 N (Radau agrees within 4e-4 N). The creep
      velocity before break-away grows with the rate (about rate/sigma0 ... 20 rate/sigma0), so
      g(v) and with it the bristle force the contact can hold fall. Above about 30 N/s there is
      no stiction peak left (the peak is a shallow viscous maximum near Fc, 1.03 N at 100 N/s)
      and the trend reverses (1.14 N at 300 N/s): the assertion covers 0.01 .. 30 N/s.
    * Break-away force := the applied force when the velocity first exceeds 10 vs. It RISES with
      the rate for rates 3 .. 300 N/s (inertia: the mass lags the force): measured 1.484, 1.542,
      1.750, 2.275, 3.275 N. With this definition docs/explanation/pitfalls.md#in-the-literature's statement is the wrong way round.

    Package vs Radau: peak friction within 1e-3 N at the default internal step (measured <= 3.8e-4 N);
    crossing force within 0.5 % with max_step = 1e-5 s (measured <= 0.14 %; at the default step the
    300 N/s run is 0.6 % off, the first-order integrator's error).
    """
    peaks = []
    for rate in RATES:
        t_end = 2.0 * FS / rate
        dt = min(1e-3, t_end / 4000)
        t = np.arange(int(round(t_end / dt)) + 1) * dt
        run = simulate_mechanics(FR, M, rate * t, t_end, dt=dt)
        peak, _ = _first_peak(run.friction.to_numpy())

        def ramp(tt, _y, _v, rate=rate):
            return rate * tt, 0.0, 0.0

        *_, f_ref = radau(ramp, t)
        peak_ref, _ = _first_peak(f_ref)
        assert peak == pytest.approx(peak_ref, abs=1e-3), rate
        assert FC < peak <= FS
        peaks.append(peak)
    assert np.all(np.diff(peaks) < 0), peaks
    assert peaks[0] == pytest.approx(FS, abs=0.01 * FS)  # quasi-static: break-away at Fs
    assert peaks[-1] < FC + 0.1 * (FS - FC)  # fast: hardly any stiction peak left

    crossing = []
    for rate in FAST_RATES:
        t_end = 3.0 * FS / rate + 0.5
        dt = min(1e-3, t_end / 4000)
        t = np.arange(int(round(t_end / dt)) + 1) * dt
        run = simulate_mechanics(FR, M, rate * t, t_end, dt=dt, max_step=1e-5)
        f_cross = _force_at_crossing(t, run.v.to_numpy(), rate, 10 * VS)

        def ramp(tt, _y, _v, rate=rate):
            return rate * tt, 0.0, 0.0

        _, v_ref, _, _ = radau(ramp, t)
        assert f_cross == pytest.approx(_force_at_crossing(t, v_ref, rate, 10 * VS), rel=5e-3), rate
        crossing.append(f_cross)
    assert np.all(np.diff(crossing) > 0), crossing


# ---------------------------------------------------------------------------------------------
# (d) stick-slip

SPRING_K = 2.0  # N/m
PULL_SPEED = 0.1  # m/s


@numba.njit
def _spring_pull(t, y, v):
    return 2.0 * (0.1 * t - y)


def _crossings(t, x, level, rising=True):
    if rising:
        i = np.flatnonzero((x[1:] > level) & (x[:-1] <= level))
    else:
        i = np.flatnonzero((x[1:] < level) & (x[:-1] >= level))
    return t[i] + (level - x[i]) / (x[i + 1] - x[i]) * (t[i + 1] - t[i])


def test_stick_slip():
    """(d) Unit mass on a spring k = 2 N/m whose end is pulled at 0.1 m/s, 30 s.

    Slip onset := v rises through 10 vs; slip end := v falls through 10 vs.
    Assert, default internal step: >= 4 slips, each followed by a stick (|v| < vs, "returns to ~0"),
    periodic (onset intervals equal within 1 %, measured period 6.400 s, spread 2e-10), the friction peak of each
    stick phase within 2 % of Fs (measured 1.4766 N = 0.984 Fs: the 0.2 N/s loading creeps, see (c)),
    first slip onset within 2 ms of Radau (measured 1.3 ms).
    With max_step = 1e-5 s (the integrator is first order: errors halve with the step), on the first
    stick-slip cycle: onset within 1 ms and slip end within 10 ms of Radau (measured 0.2 / 5 ms),
    max |y - y_ref| < 0.2 % of the slip distance (measured 0.65 mm of 636 mm), max |v - v_ref|
    < 1 % of the peak slip velocity (measured 1.5 mm/s of 0.37 m/s).
    """
    t_end, dt = 30.0, 1e-3
    t = np.arange(int(round(t_end / dt)) + 1) * dt
    run = simulate_mechanics(FR, M, _spring_pull, t_end, dt=dt)
    v, Fa = run.v.to_numpy(), run.friction.to_numpy()

    onsets = _crossings(t, v, 10 * VS)
    ends = _crossings(t, v, 10 * VS, rising=False)
    assert onsets.size >= 4
    intervals = np.diff(onsets)
    assert np.ptp(intervals) < 0.01 * intervals.mean()
    for i, (a, b) in enumerate(zip(onsets[:-1], onsets[1:])):
        stick = (t > ends[i]) & (t < b)
        assert stick.any()
        assert np.min(np.abs(v[stick])) < 1e-2 * VS  # the mass comes (essentially) to rest
        assert np.max(Fa[(t > ends[i]) & (t < b)]) == pytest.approx(FS, rel=0.02)
    assert np.max(Fa[t < onsets[0]]) == pytest.approx(FS, rel=0.02)
    assert v.max() > 100 * VS

    def spring(tt, yy, _v):
        return SPRING_K * (PULL_SPEED * tt - yy), -SPRING_K, 0.0

    first_cycle = t <= onsets[1] - 0.5
    tc = t[first_cycle]
    y_ref, v_ref, _, _ = radau(spring, tc)
    onset_ref = _crossings(tc, v_ref, 10 * VS)[0]
    end_ref = _crossings(tc, v_ref, 10 * VS, rising=False)[0]
    assert abs(onsets[0] - onset_ref) < 2e-3

    fine = simulate_mechanics(FR, M, _spring_pull, float(tc[-1]), dt=dt, max_step=1e-5)
    y_f, v_f = fine.y.to_numpy(), fine.v.to_numpy()
    assert abs(_crossings(tc, v_f, 10 * VS)[0] - onset_ref) < 1e-3
    assert abs(_crossings(tc, v_f, 10 * VS, rising=False)[0] - end_ref) < 1e-2
    slip = y_ref[-1] - np.interp(onset_ref, tc, y_ref)
    assert slip > 0.5
    assert np.max(np.abs(y_f - y_ref)) < 2e-3 * slip
    assert np.max(np.abs(v_f - v_ref)) < 1e-2 * v_ref.max()
