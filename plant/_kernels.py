"""Compiled hot loops of the plant: one integration substep and the sampled runs.

Integrator (per substep h, first order, stable where the model is stiff; each sample period is
cut into at least the requested number of substeps, more where a chamber is stiff or filling fast,
see :func:`tick_substeps`):
  1. piston (eq. 6 with LuGre eq. 7): the damping sigma1 + sigma2 is implicit in v;
  2. end stops: the piston is clamped to [0, L] and its velocity into the stop zeroed;
  3. bristle state (eq. 8): exact exponential update at the new velocity (docs/explanation/models.md);
  4. chamber pressures (eqs 4-5) at the new position: linearly-implicit Euler with
     the analytic Jacobian dp_dot/dp, so small dead volumes near the end stops do not
     force microsecond steps.
Arrays: rig = [A, L, V10, V20, M, T, r, R]; friction = [sigma0, sigma1, sigma2, Fc, Fs, vs].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._jit import jit
from .friction import bristle_rate, stribeck
from .valve_flow import chamber_path, interp_row, path_flow_slope

stribeck_nb = jit(stribeck)
bristle_rate_nb = jit(bristle_rate)

@jit
def pressure_update(p, inv_V, dV, a, path, h, rRT, r, kind, coef, cond):
    """Chamber pressure after h [Pa] (paper eqs 4-5), linearly-implicit Euler.

    dp/dt = -r p dV/V + r R T a q_path(p)/V with dV the volume rate [m^3/s]
    (A v for chamber 1, -A v for chamber 2), inv_V = 1/V [1/m^3], a the opening [-]
    of the held command.
    The Jacobian is analytic; a positive one (expansion) is not used, so the update
    is never amplified by the implicit factor.
    """
    q, dq = path_flow_slope(kind, path, p, coef, cond)
    f = (-r * p * dV + rRT * a * q) * inv_V
    jac = (-r * dV + rRT * a * dq) * inv_V
    if jac > 0.0:
        jac = 0.0
    p_new = p + h * f / (1.0 - h * jac)
    floor = 1e-3 * cond[1]
    return p_new if p_new > floor else floor


@jit
def piston_update_g(y, v, z, inv_g, force, h, inv_den, M, fr, y_min, y_max):
    """Piston position, velocity and bristle state after h under a net driving force [N] (eqs 6-8).

    inv_g : 1/g(v) [1/N] at the start (eq. 9), returned for the new velocity so that a chain
    of substeps evaluates the Stribeck curve once each; force : A (p1 - p2) - F_e [N];
    inv_den : 1/(M + h (sigma1 + sigma2)) [1/kg]; M : moving mass [kg];
    y_min, y_max : end stops [m] (-inf/inf for a free mass). Returns (y, v, z, 1/g).
    """
    s0 = fr[0]
    s1 = fr[1]
    # F_a = s0 z + s1 (v - s0 |v| z / g) + s2 v, with the damping terms implicit in v.
    v_new = (M * v + h * (force - s0 * z + s1 * s0 * abs(v) * z * inv_g)) * inv_den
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
    inv_g_new = 1.0 / g_new
    # exact bristle relaxation at constant v_new (docs/explanation/models.md); bristle_update without its divisions
    z_ss = np.sign(v_new) * g_new / s0
    z_new = z + (z_ss - z) * (-math.expm1(-s0 * abs(v_new) * h * inv_g_new))
    return y_new, v_new, z_new, inv_g_new


@jit
def piston_update(y, v, z, force, h, M, fr, y_min, y_max):
    """:func:`piston_update_g` computing g(v) itself; returns (y, v, z)."""
    inv_g = 1.0 / stribeck_nb(v, fr[3], fr[4], fr[5])
    y, v, z, _ = piston_update_g(y, v, z, inv_g, force, h, 1.0 / (M + h * (fr[1] + fr[2])), M, fr, y_min, y_max)
    return y, v, z


@jit
def friction_now(z, v, fr):
    """LuGre force F_a [N] at state (z, v) (eq. 7 with eq. 8 for dz/dt)."""
    g = stribeck_nb(v, fr[3], fr[4], fr[5])
    return fr[0] * z + fr[1] * bristle_rate_nb(z, v, fr[0], g) + fr[2] * v


#: adaptive substeps: at most this relative pressure change [-] and this h |dp_dot/dp| [-] per substep
_MAX_REL_DP = 0.05
_MAX_STIFF = 0.3
#: adaptive substeps: at most this many times the requested number in one tick
MAX_REFINE = 128
#: what limited a tick's substeps at the cap (see :func:`tick_substeps`)
CAPPED_NONE = 0
CAPPED_STIFF = 1
CAPPED_RATE = 2


@jit
def tick_substeps(y, v, p1, p2, nsub, dt, a1, a2, path1, path2, rig, kind, coef, cond):
    """Substeps for one tick: at least nsub, more where a chamber is stiff or filling fast.

    A chamber with a small volume (near an end stop) fills within a millisecond; the step is
    refined so that each substep changes a pressure by at most 5 % and h |dp_dot/dp| <= 0.3,
    which keeps such events accurate, not only stable. Returns (substeps, capped), both criteria
    limited to MAX_REFINE * nsub substeps; capped is CAPPED_RATE when the 5 % pressure-change
    criterion wanted more (a pressure then changes by more than 5 % per substep: accuracy is lost,
    the caller warns), CAPPED_STIFF when only the stiffness criterion did (near a flow
    equilibrium, e.g. ISO 6358's laminar region at p -> ps, where the linearly-implicit update
    stays accurate because the rate itself is small), else CAPPED_NONE.
    """
    A = rig[0]
    r = rig[6]
    rRT = r * rig[7] * rig[5]
    need_rate = 0.0
    need_stiff = 0.0
    for chamber in range(2):
        if chamber == 0:
            inv_V = 1.0 / (A * y + rig[2])
            p = p1
            a = a1
            path = path1
            dV = A * v
        else:
            inv_V = 1.0 / (A * (rig[1] - y) + rig[3])
            p = p2
            a = a2
            path = path2
            dV = -A * v
        q, dq = path_flow_slope(kind, path, p, coef, cond)
        f = (-r * p * dV + rRT * a * q) * inv_V
        jac = abs((-r * dV + rRT * a * dq) * inv_V)
        need_rate = max(need_rate, dt * abs(f) / (_MAX_REL_DP * p))
        need_stiff = max(need_stiff, dt * jac / _MAX_STIFF)
    need = max(need_rate, need_stiff)
    n = nsub
    capped = CAPPED_NONE
    if need > nsub:
        cap = MAX_REFINE * nsub
        if need_rate > cap:
            capped = CAPPED_RATE
        elif need_stiff > cap:
            capped = CAPPED_STIFF
        n = cap if need > cap else int(math.ceil(need))
    return n, capped


@jit
def plant_tick(y, v, p1, p2, z, u, nsub, dt, f_ext, clamp, rig, fr, kind, knots, opening, coef, cond):
    """:func:`plant_tick_capped` without the cap flag; returns (y, v, p1, p2, z)."""
    y, v, p1, p2, z, _ = plant_tick_capped(y, v, p1, p2, z, u, nsub, dt, f_ext, clamp, rig, fr,
                                           kind, knots, opening, coef, cond)
    return y, v, p1, p2, z


@jit
def plant_tick_capped(y, v, p1, p2, z, u, nsub, dt, f_ext, clamp, rig, fr, kind, knots, opening, coef, cond):
    """One sample period dt [s] of the whole plant (eqs 4-8) under command u [V] held, in at least
    nsub substeps (more where :func:`tick_substeps` asks); returns (y, v, p1, p2, z, capped) with
    capped the :func:`tick_substeps` code of this tick.

    The openings and valve paths depend on u only, so they are evaluated once per tick.
    """
    A = rig[0]
    L = rig[1]
    r = rig[6]
    rRT = r * rig[7] * rig[5]
    a1 = interp_row(u, knots, opening, 0)
    a2 = interp_row(u, knots, opening, 1)
    path1 = chamber_path(1, u)
    path2 = chamber_path(2, u)
    n, capped = tick_substeps(y, v, p1, p2, nsub, dt, a1, a2, path1, path2, rig, kind, coef, cond)
    h = dt / n
    inv_g = 1.0 / stribeck_nb(v, fr[3], fr[4], fr[5])
    inv_den = 1.0 / (rig[4] + h * (fr[1] + fr[2]))
    for _ in range(n):
        if not clamp:
            y, v, z, inv_g = piston_update_g(y, v, z, inv_g, A * (p1 - p2) - f_ext, h, inv_den, rig[4], fr, 0.0, L)
        V1 = A * y + rig[2]
        V2 = A * (L - y) + rig[3]
        p1 = pressure_update(p1, 1.0 / V1, A * v, a1, path1, h, rRT, r, kind, coef, cond)
        p2 = pressure_update(p2, 1.0 / V2, -A * v, a2, path2, h, rRT, r, kind, coef, cond)
    return y, v, p1, p2, z, capped


@jit
def simulate_kernel(u_cmd, f_ext, dt, nsub, y0, v0, p10, p20, z0, clamp, rig, fr, kind, knots, opening, coef, cond):
    """Open-loop run: command u_cmd[k] [V] held for dt [s] from t_k = k dt, nsub substeps each.

    Returns (samples (N, 5) of y, v, p1, p2, z at t_k, final state (5,), capped (N,) int8: the
    :func:`tick_substeps` cap code of tick k).
    """
    n = u_cmd.shape[0]
    out = np.empty((n, 5))
    capped = np.zeros(n, dtype=np.int8)
    y, v, p1, p2, z = y0, v0, p10, p20, z0
    for k in range(n):
        out[k, 0] = y
        out[k, 1] = v
        out[k, 2] = p1
        out[k, 3] = p2
        out[k, 4] = z
        y, v, p1, p2, z, capped[k] = plant_tick_capped(y, v, p1, p2, z, u_cmd[k], nsub, dt, f_ext[k], clamp, rig,
                                                       fr, kind, knots, opening, coef, cond)
    final = np.array([y, v, p1, p2, z])
    return out, final, capped


@jit
def mechanics_kernel(force, dt, nsub, y0, v0, z0, M, fr):
    """Mass with LuGre friction driven by force samples [N] every dt [s], linear in between (eq. 12).

    Returns samples (N, 4) of y, v, z, F_a at t_k = k dt, N = force.shape[0].
    """
    n = force.shape[0]
    out = np.empty((n, 4))
    y, v, z = y0, v0, z0
    h = dt / nsub
    # 1/g(v) carried from substep to substep and the implicit damping's factor hoisted: the same
    # arithmetic as piston_update, one Stribeck evaluation per substep instead of two
    inv_den = 1.0 / (M + h * (fr[1] + fr[2]))
    inv_g = 1.0 / stribeck_nb(v, fr[3], fr[4], fr[5])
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
            y, v, z, inv_g = piston_update_g(y, v, z, inv_g, f, h, inv_den, M, fr, -np.inf, np.inf)
    return out


@jit
def mechanics_windows_kernel(force, offsets, dt, nsub, y0, v0, z0, M, fr):
    """:func:`mechanics_kernel` over many independent windows in one call: window w is the samples
    offsets[w]:offsets[w + 1] of the concatenated ``force``, started from (y0[w], v0[w], z0[w]).

    Returns the positions y [m] at every sample, concatenated like ``force``.
    """
    out = np.empty(force.shape[0])
    h = dt / nsub
    inv_den = 1.0 / (M + h * (fr[1] + fr[2]))     # as in mechanics_kernel
    for w in range(offsets.shape[0] - 1):
        a = offsets[w]
        b = offsets[w + 1]
        y, v, z = y0[w], v0[w], z0[w]
        inv_g = 1.0 / stribeck_nb(v, fr[3], fr[4], fr[5])
        for k in range(a, b):
            out[k] = y
            if k == b - 1:
                break
            for j in range(nsub):
                f = force[k] + (force[k + 1] - force[k]) * (j / nsub)
                y, v, z, inv_g = piston_update_g(y, v, z, inv_g, f, h, inv_den, M, fr, -np.inf, np.inf)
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
