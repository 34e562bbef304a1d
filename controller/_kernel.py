"""Compiled closed loop: the cascade controller (paper eqs 21-38) at 1 kHz around the plant kernel.

Controller array ``ctrl`` layout:
  0 KD [N s/m], 1 lambda [1/s], 2 Kp [1/s], 3 K [observer gain], 4 kv [s/m],
  5 velocity filter tau [s], 6 friction compensation (1.0 / 0.0), 7 M [kg], 8 A [m^2],
  9 L [m], 10 V10 [m^3], 11 V20 [m^3], 12 r [-], 13 r R T [J/kg], 14 inverse blend band [Pa/s],
  15 complementary velocity filter crossover [s] (0 = filtered backward difference)
Nominal friction ``fr_n`` = [sigma0, sigma1, sigma2, Fc, Fs, vs] (the controller's model).
"""

from __future__ import annotations

import math

import numpy as np

from servopneu.plant._jit import jit
from servopneu.plant._kernels import plant_tick
from servopneu.plant.valve_flow import valve_inverse_scalar

TWO_OVER_PI = 2.0 / math.pi
OUTPUT_COLUMNS = ("t", "y_ref", "v_ref", "y", "v", "p1", "p2", "z", "u", "z_hat", "F_hat", "v_hat", "y_meas",
                  "p1_meas", "p2_meas", "p_delta_d", "friction")


@jit
def smoothing(v, kv):
    """m(v) = (2/pi) v atan(kv v) [m/s] and dm/dv [-] (paper, below eq. 22)."""
    at = math.atan(kv * v)
    return TWO_OVER_PI * v * at, TWO_OVER_PI * (at + kv * v / (1.0 + (kv * v) ** 2))


@jit
def stribeck_slope(v, Fc, Fs, vs):
    """g(v) [N] (eq. 9) and dg/dv [N s/m]."""
    e = math.exp(-((v / vs) ** 2))
    return Fc + (Fs - Fc) * e, -2.0 * v / (vs * vs) * (Fs - Fc) * e


@jit
def observer_update(z_hat, rate_const, forcing, dt):
    """Exact step of dz_hat/dt = forcing - rate_const z_hat over dt (eq. 23 with v, s held) [m]."""
    x = rate_const * dt
    if x < 1e-12:
        return z_hat + (forcing - rate_const * z_hat) * dt
    return z_hat + (forcing - rate_const * z_hat) * (-math.expm1(-x)) / rate_const


@jit
def cascade_law(y, p1, p2, v_hat, z_hat, yd, vd, ad, jd, ctrl, fr_n, kind, knots, opening, coef, cond, u_min, u_max):
    """One evaluation of the cascade controller from measurements; returns
    (u [V], F_hat [N], p_delta_d [Pa], s [m/s], m(v_hat) [m/s], g(v_hat) [N])."""
    KD = ctrl[0]
    lam = ctrl[1]
    Kp = ctrl[2]
    K = ctrl[3]
    kv = ctrl[4]
    comp = ctrl[6] > 0.5
    M = ctrl[7]
    A = ctrl[8]
    L = ctrl[9]
    r = ctrl[12]
    rRT = ctrl[13]
    s0 = fr_n[0]
    s1 = fr_n[1]
    s2 = fr_n[2]

    e = y - yd                                   # eq. 27: y_tilde
    s = v_hat - vd + lam * e                     # eq. 27: s = dy - dy_r
    ddy_r = ad - lam * (v_hat - vd)              # d/dt of dy_r = dy_d - lambda y_tilde
    p_delta = p1 - p2
    if comp:
        m, dm = smoothing(v_hat, kv)
        g, dg = stribeck_slope(v_hat, fr_n[3], fr_n[4], fr_n[5])
        dz = v_hat - m * s0 / g * z_hat - s0 * K * s          # eq. 23
        F_hat = s0 * z_hat + s1 * dz + s2 * v_hat              # eq. 21
    else:
        m = dm = dg = dz = 0.0
        g = 1.0
        F_hat = 0.0
    inv_M = 1.0 / M
    acc = (A * p_delta - F_hat) * inv_M          # nominal acceleration (paper, Experimental Results)
    dddy_r = jd - lam * (acc - ad)
    ds = acc - ddy_r
    g_d = M * ddy_r - KD * s + F_hat             # eq. 26
    dg_d = M * dddy_r - KD * ds
    if comp:
        inv_g = 1.0 / g
        ddz = acc - s0 * ((dm * acc * z_hat + m * dz) - m * z_hat * dg * acc * inv_g) * inv_g - s0 * K * ds
        dg_d += s0 * dz + s1 * ddz + s2 * acc    # d/dt of eq. 21
    inv_A = 1.0 / A
    p_delta_d = g_d * inv_A
    dp_delta_d = dg_d * inv_A
    V1 = A * y + ctrl[10]
    V2 = A * (L - y) + ctrl[11]
    h_hat = -r * A * v_hat * (p1 / V1 + p2 / V2)               # eq. 15
    u_a = dp_delta_d - h_hat                                   # eq. 35
    u_hat = u_a - Kp * (p_delta - p_delta_d) - A * s           # eq. 31 (A s kept: DESIGN.md)
    blend = ctrl[14]
    if abs(u_hat) < blend:
        # Near u_hat = 0 the exact inverse jumps across the dead zone; blend linearly from the
        # command for +-blend to 0 V so that noise does not make the spool chatter (NOTES.md).
        edge = valve_inverse_scalar(p1, p2, V1, V2, math.copysign(blend, u_hat), rRT, u_min, u_max,
                                    kind, knots, opening, coef, cond)
        u = edge * abs(u_hat) / blend
    else:
        u = valve_inverse_scalar(p1, p2, V1, V2, u_hat, rRT, u_min, u_max, kind, knots, opening, coef, cond)  # eq. 38
    return u, F_hat, p_delta_d, s, m, g, acc


@jit
def closed_loop_kernel(ref, noise, q_y, q_p, dt, nsub, x0, ctrl, fr_n, nkind, nknots, nopening, ncoef, ncond,
                       u_min, u_max, rig, fr, kind, knots, opening, coef, cond):
    """Run the sampled closed loop for ref.shape[1] ticks.

    ref : (4, N) y_d and derivatives; noise : (3, N) additive sensor noise on y [m], p1, p2 [Pa];
    q_y, q_p : quantisation steps of position [m] and pressure [Pa] (0 = none); x0 : initial
    (y, v, p1, p2, z). Returns (N, 17) in the order of ``OUTPUT_COLUMNS`` (t, y_ref, v_ref, y, v, p1, p2, z, u,
    z_hat, F_hat, v_hat, y_meas, p1_meas, p2_meas, p_delta_d, friction), so that it becomes a
    DataFrame without a copy; the friction column is left for the caller to fill.
    """
    n = ref.shape[1]
    out = np.empty((n, 17))
    y, v, p1, p2, z = x0[0], x0[1], x0[2], x0[3], x0[4]
    tau = ctrl[5]
    alpha = dt / (tau + dt)
    tau_c = ctrl[15]
    beta = tau_c / (tau_c + dt)
    acc = 0.0
    v_hat = 0.0
    z_hat = 0.0
    y_prev = 0.0
    for k in range(n):
        ym = y + noise[0, k]
        p1m = p1 + noise[1, k]
        p2m = p2 + noise[2, k]
        if q_y > 0.0:
            ym = q_y * math.floor(ym / q_y + 0.5)
        if q_p > 0.0:
            p1m = q_p * math.floor(p1m / q_p + 0.5)
            p2m = q_p * math.floor(p2m / q_p + 0.5)
        if k == 0:
            y_prev = ym
        if tau_c > 0.0:
            # complementary filter: integrated model acceleration at high, differenced position at low frequency
            v_hat = beta * (v_hat + dt * acc) + (1.0 - beta) * (ym - y_prev) / dt
        else:
            v_hat += alpha * ((ym - y_prev) / dt - v_hat)          # filtered backward difference
        y_prev = ym
        u, F_hat, p_delta_d, s, m, g, acc = cascade_law(
            ym, p1m, p2m, v_hat, z_hat, ref[0, k], ref[1, k], ref[2, k], ref[3, k], ctrl, fr_n,
            nkind, nknots, nopening, ncoef, ncond, u_min, u_max)
        out[k, 0] = k * dt
        out[k, 1] = ref[0, k]
        out[k, 2] = ref[1, k]
        out[k, 3] = y
        out[k, 4] = v
        out[k, 5] = p1
        out[k, 6] = p2
        out[k, 7] = z
        out[k, 8] = u
        out[k, 9] = z_hat
        out[k, 10] = F_hat
        out[k, 11] = v_hat
        out[k, 12] = ym
        out[k, 13] = p1m
        out[k, 14] = p2m
        out[k, 15] = p_delta_d
        if ctrl[6] > 0.5:
            z_hat = observer_update(z_hat, m * fr_n[0] / g, v_hat - fr_n[0] * ctrl[3] * s, dt)
        y, v, p1, p2, z = plant_tick(y, v, p1, p2, z, u, nsub, dt, 0.0, False, rig, fr, kind, knots, opening, coef, cond)
    return out
