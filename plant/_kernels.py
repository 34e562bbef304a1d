"""Compiled hot loops of the plant: one integration substep and the sampled runs.

Integrator (per substep h, first order, stable where the model is stiff):
  1. piston (eq. 6 with LuGre eq. 7): the damping sigma1 + sigma2 is implicit in v;
  2. end stops: the piston is clamped to [0, L] and its velocity into the stop zeroed;
  3. bristle state (eq. 8): exact exponential update at the new velocity (NOTES.md);
  4. chamber pressures (eqs 4-5) at the new position: linearly-implicit Euler, the
     Jacobian dp_dot/dp from a one-sided difference of the flow, so small dead
     volumes near the end stops do not force microsecond steps.
Arrays: rig = [A, L, V10, V20, M, T, r, R]; friction = [sigma0, sigma1, sigma2, Fc, Fs, vs].
"""

from __future__ import annotations

import numba
import numpy as np

from ._jit import jit
from .friction import bristle_rate, bristle_update, stribeck
from .valve_flow import mass_flow_scalar

stribeck_nb = jit(stribeck)
bristle_update_nb = jit(bristle_update)
bristle_rate_nb = jit(bristle_rate)

#: relative pressure increment of the difference Jacobian [-]
_JAC_REL = 1e-6


@jit
def pressure_update(p, chamber, V, dV, u, h, rRT, r, kind, knots, opening, coef, cond):
    """Chamber pressure after h [Pa] (paper eqs 4-5), linearly-implicit Euler.

    dp/dt = -r p dV/V + r R T q_m(p, u)/V with dV the volume rate [m^3/s]
    (A v for chamber 1, -A v for chamber 2).
    """
    q = mass_flow_scalar(chamber, p, u, kind, knots, opening, coef, cond)
    f = (-r * p * dV + rRT * q) / V
    dp = _JAC_REL * p + 1e-3
    q_d = mass_flow_scalar(chamber, p + dp, u, kind, knots, opening, coef, cond)
    jac = (-r * dV + rRT * (q_d - q) / dp) / V
    if jac > 0.0:
        jac = 0.0
    p_new = p + h * f / (1.0 - h * jac)
    floor = 1e-3 * cond[1]
    return p_new if p_new > floor else floor


@jit
def piston_update(y, v, z, force, h, M, fr, y_min, y_max):
    """Piston position, velocity and bristle state after h under a net driving force [N] (eqs 6-8).

    force : A (p1 - p2) - F_e [N]; M : moving mass [kg]; y_min, y_max : end stops [m]
    (use -inf/inf for a free mass).
    """
    s0 = fr[0]
    s1 = fr[1]
    s2 = fr[2]
    g = stribeck_nb(v, fr[3], fr[4], fr[5])
    # F_a = s0 z + s1 (v - s0 |v| z / g) + s2 v, with the damping terms implicit in v.
    v_new = (M * v + h * (force - s0 * z + s1 * s0 * abs(v) * z / g)) / (M + h * (s1 + s2))
    y_new = y + h * v_new
    if y_new <= y_min:
        y_new = y_min
        if v_new < 0.0:
            v_new = 0.0
    elif y_new >= y_max:
        y_new = y_max
        if v_new > 0.0:
            v_new = 0.0
    g_new = stribeck_nb(v_new, fr[3], fr[4], fr[5])
    z_new = bristle_update_nb(z, v_new, h, s0, g_new)
    return y_new, v_new, z_new


@jit
def friction_now(z, v, fr):
    """LuGre force F_a [N] at state (z, v) (eq. 7 with eq. 8 for dz/dt)."""
    g = stribeck_nb(v, fr[3], fr[4], fr[5])
    return fr[0] * z + fr[1] * bristle_rate_nb(z, v, fr[0], g) + fr[2] * v


@jit
def plant_substep(y, v, p1, p2, z, u, h, f_ext, clamp, rig, fr, kind, knots, opening, coef, cond):
    """One substep of the whole plant (eqs 4-8) with command u [V] held; returns (y, v, p1, p2, z)."""
    A = rig[0]
    L = rig[1]
    r = rig[6]
    rRT = r * rig[7] * rig[5]
    if not clamp:
        y, v, z = piston_update(y, v, z, A * (p1 - p2) - f_ext, h, rig[4], fr, 0.0, L)
    V1 = A * y + rig[2]
    V2 = A * (L - y) + rig[3]
    p1 = pressure_update(p1, 1, V1, A * v, u, h, rRT, r, kind, knots, opening, coef, cond)
    p2 = pressure_update(p2, 2, V2, -A * v, u, h, rRT, r, kind, knots, opening, coef, cond)
    return y, v, p1, p2, z


@jit
def simulate_kernel(u_cmd, f_ext, dt, nsub, y0, v0, p10, p20, z0, clamp, rig, fr, kind, knots, opening, coef, cond):
    """Open-loop run: command u_cmd[k] [V] held for dt [s] from t_k = k dt, nsub substeps each.

    Returns (samples (N, 5) of y, v, p1, p2, z at t_k, final state (5,)).
    """
    n = u_cmd.shape[0]
    out = np.empty((n, 5))
    y, v, p1, p2, z = y0, v0, p10, p20, z0
    h = dt / nsub
    for k in range(n):
        out[k, 0] = y
        out[k, 1] = v
        out[k, 2] = p1
        out[k, 3] = p2
        out[k, 4] = z
        u = u_cmd[k]
        fe = f_ext[k]
        for _ in range(nsub):
            y, v, p1, p2, z = plant_substep(y, v, p1, p2, z, u, h, fe, clamp, rig, fr, kind, knots, opening, coef, cond)
    final = np.array([y, v, p1, p2, z])
    return out, final


@jit
def mechanics_kernel(force, dt, nsub, y0, v0, z0, M, fr):
    """Mass with LuGre friction driven by force samples [N] every dt [s], linear in between (eq. 12).

    Returns samples (N, 4) of y, v, z, F_a at t_k = k dt, N = force.shape[0].
    """
    n = force.shape[0]
    out = np.empty((n, 4))
    y, v, z = y0, v0, z0
    h = dt / nsub
    for k in range(n):
        out[k, 0] = y
        out[k, 1] = v
        out[k, 2] = z
        out[k, 3] = friction_now(z, v, fr)
        if k == n - 1:
            break
        for j in range(nsub):
            frac = j / nsub
            f = force[k] + (force[k + 1] - force[k]) * frac
            y, v, z = piston_update(y, v, z, f, h, M, fr, -np.inf, np.inf)
    return out


def _mechanics_callable(force_fn, n, dt, nsub, y0, v0, z0, M, fr):
    """As :func:`mechanics_kernel`, with force_fn(t [s], y [m], v [m/s]) -> [N] evaluated every substep."""
    out = np.empty((n, 4))
    y, v, z = y0, v0, z0
    h = dt / nsub
    for k in range(n):
        out[k, 0] = y
        out[k, 1] = v
        out[k, 2] = z
        out[k, 3] = friction_now(z, v, fr)
        if k == n - 1:
            break
        for j in range(nsub):
            f = force_fn(k * dt + j * h, y, v)
            y, v, z = piston_update(y, v, z, f, h, M, fr, -np.inf, np.inf)
    return out


# Not cached: it is specialised on the force function it is given.
mechanics_callable_kernel = numba.njit(_mechanics_callable)
