"""Compiled closed loop: the cascade controller (paper eqs 21-38) at 1 kHz around the plant kernel.

Every argument is read by name: the controller's gains and model come in one record of
:data:`CONTROLLER_DTYPE`, the loop's timing and quantisation in :class:`LoopSettings`, the
simulated rig in :class:`PlantArgs`. numba compiles a record or NamedTuple field access to a
constant offset; the closed loop runs as fast as with the former index-read arrays (scripts/bench.py).
The plant's own arrays (``rig``, ``friction``, :class:`~servopneu.plant.valve.ValveKernel`)
keep the plant kernels' layouts.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from servopneu.plant._jit import jit
from servopneu.plant._kernels import plant_tick
from servopneu.plant.valve import ValveKernel
from servopneu.plant.valve_flow import valve_inverse_scalar

TWO_OVER_PI = 2.0 / math.pi
OUTPUT_COLUMNS = ("t", "y_ref", "v_ref", "y", "v", "p1", "p2", "z", "u", "z_hat", "F_hat", "v_hat", "y_meas",
                  "p1_meas", "p2_meas", "p_delta_d", "friction")
# Column numbers by name; numba freezes module-level integers into the compiled code as constants.
(COL_T, COL_Y_REF, COL_V_REF, COL_Y, COL_V, COL_P1, COL_P2, COL_Z, COL_U, COL_Z_HAT, COL_F_HAT, COL_V_HAT, COL_Y_MEAS,
 COL_P1_MEAS, COL_P2_MEAS, COL_P_DELTA_D, COL_FRICTION) = range(len(OUTPUT_COLUMNS))


#: The compiled controller's parameters, one numpy record read by field name: gains, then its model
#: of the rig (the nominal bundle). A record, not a NamedTuple: numba passes it by pointer, and the
#: closed loop runs as fast as with the former index-read float array, where a 22-field NamedTuple
#: passed to ``cascade_law`` every tick cost ~9 % (scripts/bench.py, measured).
CONTROLLER_DTYPE = np.dtype([
    ("KD", np.float64),                     # [N s/m] eq. 26
    ("lam", np.float64),                    # lambda [1/s] eq. 27
    ("Kp", np.float64),                     # [1/s] eq. 31
    ("K", np.float64),                      # observer gain, eq. 23
    ("kv", np.float64),                     # [s/m] slope of m(v)
    ("velocity_filter_tau", np.float64),    # [s] low-pass on the differenced position
    ("friction_compensation", np.bool_),    # add F_hat (eqs 21, 23)
    ("inverse_blend", np.float64),          # [Pa/s] blend band of the valve inverse
    ("complementary_tau", np.float64),      # [s] complementary velocity filter crossover (0 = filtered difference)
    ("M", np.float64),                      # moving mass [kg]
    ("A", np.float64),                      # piston area [m^2]
    ("L", np.float64),                      # stroke [m]
    ("V10", np.float64),                    # dead volume of chamber 1 [m^3]
    ("V20", np.float64),                    # dead volume of chamber 2 [m^3]
    ("r", np.float64),                      # heat capacity ratio [-]
    ("rRT", np.float64),                    # r R T [J/kg]
    ("sigma0", np.float64),                 # nominal LuGre bristle stiffness [N/m]
    ("sigma1", np.float64),                 # bristle damping [N s/m]
    ("sigma2", np.float64),                 # viscous friction [N s/m]
    ("Fc", np.float64),                     # Coulomb force [N]
    ("Fs", np.float64),                     # static force [N]
    ("vs", np.float64),                     # Stribeck velocity [m/s]
], align=True)


def controller_record(**values: float | bool) -> np.ndarray:
    """A one-element array of :data:`CONTROLLER_DTYPE` holding ``values`` (every field, by name).

    Parameters
    ----------
    **values : float or bool
        One value per field of :data:`CONTROLLER_DTYPE` (units there).

    Returns
    -------
    numpy.ndarray
        Shape (1,); the kernel reads element 0.

    Raises
    ------
    KeyError
        A field missing or unknown (a programming error, not bad input).
    """
    names = set(CONTROLLER_DTYPE.names)
    if set(values) != names:
        raise KeyError(f"controller record: missing {sorted(names - set(values))}, "
                       f"unknown {sorted(set(values) - names)}")
    return np.array([tuple(values[name] for name in CONTROLLER_DTYPE.names)], dtype=CONTROLLER_DTYPE)


class LoopSettings(NamedTuple):
    """Sampling of the closed loop."""

    dt: float                      # control period [s]
    nsub: int                      # minimum plant substeps per period
    q_y: float                     # position quantisation step [m] (0 = none)
    q_p: float                     # pressure quantisation step [Pa] (0 = none)


class PlantArgs(NamedTuple):
    """The simulated (true) rig, in the plant kernels' layouts."""

    rig: np.ndarray                # Bundle.rig_array()
    friction: np.ndarray           # LuGre.as_array()
    valve: ValveKernel


class LawOutput(NamedTuple):
    """One evaluation of the cascade law."""

    u: float                       # valve command [V]
    F_hat: float                   # friction estimate [N] (eq. 21)
    p_delta_d: float               # desired pressure difference [Pa] (eq. 26 / A)
    s: float                       # sliding variable [m/s] (eq. 27)
    m: float                       # m(v_hat) [m/s]
    g: float                       # g(v_hat) [N]
    acc: float                     # nominal acceleration [m/s^2]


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
def quantised(x, q):
    """A sensor reading x on an ADC of step q: q floor(x/q + 1/2) [unit of x] (q = 0: x itself)."""
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@jit
def velocity_update(v_hat, acc, y, y_prev, dt, alpha, beta, tau_c):
    """The controller's velocity estimate [m/s] at this tick from the last one ``v_hat`` [m/s], the
    last nominal acceleration ``acc`` [m/s^2] and the measured positions y, y_prev [m] of this and
    the last tick, dt [s] apart.

    tau_c = 0: the paper's filtered backward difference, a first-order low-pass with
    alpha = dt / (velocity_filter_tau + dt). tau_c > 0: a complementary filter with
    beta = tau_c / (tau_c + dt): the integrated model acceleration at high, the differenced
    position at low frequency.
    """
    if tau_c > 0.0:
        return beta * (v_hat + dt * acc) + (1.0 - beta) * (y - y_prev) / dt
    return v_hat + alpha * ((y - y_prev) / dt - v_hat)


@jit
def cascade_law(y, p1, p2, v_hat, z_hat, yd, vd, ad, jd, c, nv):
    """One evaluation of the cascade controller ``c`` (a :data:`CONTROLLER_DTYPE` record) with the
    nominal valve map ``nv`` (:class:`~servopneu.plant.valve.ValveKernel`) from the measured
    y [m], p1, p2 [Pa], the velocity estimate v_hat [m/s], the observer state z_hat [m] and the
    reference y_d and its derivatives; returns a :class:`LawOutput`."""
    KD = c.KD
    lam = c.lam
    Kp = c.Kp
    K = c.K
    comp = c.friction_compensation
    M = c.M
    A = c.A
    r = c.r
    s0 = c.sigma0
    s1 = c.sigma1
    s2 = c.sigma2

    e = y - yd                                   # eq. 27: y_tilde
    s = v_hat - vd + lam * e                     # eq. 27: s = dy - dy_r
    ddy_r = ad - lam * (v_hat - vd)              # d/dt of dy_r = dy_d - lambda y_tilde
    p_delta = p1 - p2
    if comp:
        m, dm = smoothing(v_hat, c.kv)
        g, dg = stribeck_slope(v_hat, c.Fc, c.Fs, c.vs)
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
    V1 = A * y + c.V10
    V2 = A * (c.L - y) + c.V20
    h_hat = -r * A * v_hat * (p1 / V1 + p2 / V2)               # eq. 15
    u_a = dp_delta_d - h_hat                                   # eq. 35
    u_hat = u_a - Kp * (p_delta - p_delta_d) - A * s           # eq. 31 (A s kept: docs/explanation/models.md#the-cascade-controller-eqs-1738)
    blend = c.inverse_blend
    if abs(u_hat) < blend:
        # Near u_hat = 0 the exact inverse jumps across the dead zone; blend linearly from the
        # command for +-blend to 0 V so that noise does not make the spool chatter (docs/explanation/models.md#the-cascade-controller-eqs-1738).
        edge = valve_inverse_scalar(p1, p2, V1, V2, math.copysign(blend, u_hat), c.rRT, nv.u_min,
                                    nv.u_max, nv.kind, nv.knots, nv.opening, nv.coef, nv.cond)
        u = edge * abs(u_hat) / blend
    else:
        u = valve_inverse_scalar(p1, p2, V1, V2, u_hat, c.rRT, nv.u_min, nv.u_max, nv.kind, nv.knots, nv.opening,
                                 nv.coef, nv.cond)  # eq. 38
    return LawOutput(u, F_hat, p_delta_d, s, m, g, acc)


@jit
def closed_loop_kernel(ref, noise, x0, loop, controller, nv, plant):
    """Run the sampled closed loop for ref.shape[1] ticks.

    ref : (4, N) y_d and derivatives; noise : (3, N) additive sensor noise on y [m], p1, p2 [Pa];
    x0 : initial (y, v, p1, p2, z); loop : :class:`LoopSettings`; controller : (1,) array of
    :data:`CONTROLLER_DTYPE`; nv : the controller's valve map (ValveKernel); plant : :class:`PlantArgs`.
    Returns (N, 17) in the order of ``OUTPUT_COLUMNS`` (t, y_ref, v_ref,
    y, v, p1, p2, z, u, z_hat, F_hat, v_hat, y_meas, p1_meas, p2_meas, p_delta_d, friction), so
    that it becomes a DataFrame without a copy; the friction column is left for the caller to fill.
    """
    ctrl = controller[0]
    n = ref.shape[1]
    out = np.empty((n, len(OUTPUT_COLUMNS)))
    y, v, p1, p2, z = x0[0], x0[1], x0[2], x0[3], x0[4]
    dt = loop.dt
    q_y = loop.q_y
    q_p = loop.q_p
    alpha = dt / (ctrl.velocity_filter_tau + dt)
    tau_c = ctrl.complementary_tau
    comp = ctrl.friction_compensation
    sigma0 = ctrl.sigma0
    K = ctrl.K
    nsub = loop.nsub
    rig = plant.rig
    fr = plant.friction
    pv = plant.valve
    beta = tau_c / (tau_c + dt)
    acc = 0.0
    v_hat = 0.0
    z_hat = 0.0
    y_prev = 0.0
    for k in range(n):
        ym = y + noise[0, k]
        p1m = p1 + noise[1, k]
        p2m = p2 + noise[2, k]
        ym = quantised(ym, q_y)
        p1m = quantised(p1m, q_p)
        p2m = quantised(p2m, q_p)
        if k == 0:
            y_prev = ym
        v_hat = velocity_update(v_hat, acc, ym, y_prev, dt, alpha, beta, tau_c)
        y_prev = ym
        u, F_hat, p_delta_d, s, m, g, acc = cascade_law(
            ym, p1m, p2m, v_hat, z_hat, ref[0, k], ref[1, k], ref[2, k], ref[3, k], ctrl, nv)
        out[k, COL_T] = k * dt
        out[k, COL_Y_REF] = ref[0, k]
        out[k, COL_V_REF] = ref[1, k]
        out[k, COL_Y] = y
        out[k, COL_V] = v
        out[k, COL_P1] = p1
        out[k, COL_P2] = p2
        out[k, COL_Z] = z
        out[k, COL_U] = u
        out[k, COL_Z_HAT] = z_hat
        out[k, COL_F_HAT] = F_hat
        out[k, COL_V_HAT] = v_hat
        out[k, COL_Y_MEAS] = ym
        out[k, COL_P1_MEAS] = p1m
        out[k, COL_P2_MEAS] = p2m
        out[k, COL_P_DELTA_D] = p_delta_d
        if comp:
            z_hat = observer_update(z_hat, m * sigma0 / g, v_hat - sigma0 * K * s, dt)
        y, v, p1, p2, z = plant_tick(y, v, p1, p2, z, u, nsub, dt, 0.0, False, rig, fr, pv.kind, pv.knots,
                                     pv.opening, pv.coef, pv.cond)
    return out


#: columns of :func:`controller_kernel`'s result
CONTROLLER_COLUMNS = ("u", "v_hat", "z_hat", "F_hat", "p_delta_d")


@jit
def controller_kernel(meas, ref, dt, controller, nv):
    """The sampled controller of :func:`closed_loop_kernel` alone, fed given measurements.

    meas : (3, N) measured y [m], p1, p2 [Pa] at the ticks; ref : (4, N) y_d and derivatives;
    dt : control period [s]; controller : (1,) array of :data:`CONTROLLER_DTYPE`; nv : the
    controller's valve map (ValveKernel). Returns (N, 5) in the order of ``CONTROLLER_COLUMNS``:
    the command u [V] of tick k, the velocity estimate [m/s], the observer state z_hat [m] it
    used, F_hat [N] and p_delta_d [Pa]. The controller starts as the closed loop's does (v_hat,
    z_hat 0, the first position difference 0).
    """
    ctrl = controller[0]
    n = meas.shape[1]
    out = np.empty((n, len(CONTROLLER_COLUMNS)))
    alpha = dt / (ctrl.velocity_filter_tau + dt)
    tau_c = ctrl.complementary_tau
    beta = tau_c / (tau_c + dt)
    comp = ctrl.friction_compensation
    sigma0 = ctrl.sigma0
    K = ctrl.K
    acc = 0.0
    v_hat = 0.0
    z_hat = 0.0
    y_prev = meas[0, 0] if n > 0 else 0.0
    for k in range(n):
        ym = meas[0, k]
        v_hat = velocity_update(v_hat, acc, ym, y_prev, dt, alpha, beta, tau_c)
        y_prev = ym
        u, F_hat, p_delta_d, s, m, g, acc = cascade_law(
            ym, meas[1, k], meas[2, k], v_hat, z_hat, ref[0, k], ref[1, k], ref[2, k], ref[3, k], ctrl, nv)
        out[k, 0] = u
        out[k, 1] = v_hat
        out[k, 2] = z_hat
        out[k, 3] = F_hat
        out[k, 4] = p_delta_d
        if comp:
            z_hat = observer_update(z_hat, m * sigma0 / g, v_hat - sigma0 * K * s, dt)
    return out
