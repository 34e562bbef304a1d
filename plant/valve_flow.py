"""Valve mass-flow model functions, compiled for the simulator and vectorised for users.

Both valve models are separable: the net flow into chamber i is
``q_mi(p_i, u) = B_k(p_i) * a_i(u)``, an opening a_i(u) in [0, 1] (dead zone and
saturation) times a pressure branch B_k chosen by sign(u): positive u connects
chamber 1 to supply (path 0) and chamber 2 to exhaust (path 3); negative u
connects chamber 1 to exhaust (path 1) and chamber 2 to supply (path 2).
This is the Perondi-Guenther form ``q_mi = f_pi(p_i, sign u) f_ui(u)``
(docs/explanation/models.md#valve-mass-flow); ISO 6358 with C(u) = C_path a_i(u) has the same structure.

Kernel layout (all float64 unless said):
  kind   : int, 0 Perondi-Guenther polynomial branches, 1 ISO 6358
  knots  : (K,) ascending command knots [V]
  opening: (2, K) opening of chamber 1 and 2 at the knots [-]
  coef   : (4, P) per path: polynomial coefficients [kg/s] (kind 0) or (C [m^3/(s Pa)], b, m) (kind 1)
  cond   : (4,) supply pressure [Pa], atmospheric pressure [Pa], supply temperature [K],
           1/(supply - atmospheric) [1/Pa]
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .errors import InputError
from .rig import PAPER_SUPPLY_PRESSURE, RHO0, T0

PERONDI_GUENTHER = 0
ISO6358 = 1

#: ISO 6358-1:2013 replaces the subsonic curve by a straight (laminar) line above this ratio,
#: which keeps dq/dp finite as the pressure ratio tends to one.
LAMINAR_RATIO = 0.999


@jit
def interp_row(x, xp, fp, row):
    """Piecewise-linear interpolation of (xp, fp[row]) at x, flat outside: np.interp for one
    scalar, without the allocations (array views cost reference counting in a hot loop)."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[row, 0]
    if x >= xp[n - 1]:
        return fp[row, n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - xp[lo]) / (xp[hi] - xp[lo])
    return fp[row, lo] + w * (fp[row, hi] - fp[row, lo])


@jit
def iso6358_psi(pr, b, m):
    """ISO 6358 normalised flow psi(r) [-] for pressure ratio r = p_down / p_up (docs/explanation/models.md#valve-mass-flow).

    psi = 1 for r <= b (choked); [1 - ((r - b)/(1 - b))^2]^m for b < r <= 0.999;
    linear to 0 at r = 1 above 0.999 (ISO 6358-1:2013 laminar region).
    pr : pressure ratio [-]; b : critical pressure ratio [-]; m : subsonic index [-].
    """
    if pr <= b:
        return 1.0
    if pr <= LAMINAR_RATIO:
        return (1.0 - ((pr - b) / (1.0 - b)) ** 2) ** m
    if pr < 1.0:
        psi_l = (1.0 - ((LAMINAR_RATIO - b) / (1.0 - b)) ** 2) ** m
        return psi_l * (1.0 - pr) / (1.0 - LAMINAR_RATIO)
    return 0.0


@jit
def iso6358_flow(p_up, p_down, C, b, m, T_up):
    """Mass flow from p_up to p_down through a restriction [kg/s] (ISO 6358; docs/explanation/models.md#valve-mass-flow).

    q = C rho0 p_up sqrt(T0/T_up) psi(p_down/p_up); reverses sign when p_down > p_up.
    p_up, p_down : absolute pressures [Pa]; C : sonic conductance [m^3/(s Pa)];
    b : critical pressure ratio [-]; m : subsonic index [-]; T_up : upstream temperature [K].
    """
    if p_up >= p_down:
        return C * RHO0 * p_up * math.sqrt(T0 / T_up) * iso6358_psi(p_down / p_up, b, m)
    return -C * RHO0 * p_down * math.sqrt(T0 / T_up) * iso6358_psi(p_up / p_down, b, m)


@jit
def polynomial_branch(x, coef, row, charging):
    """Perondi-Guenther pressure branch [kg/s] at normalised pressure x = (p - p_atm)/(ps - p_atm).

    charging: (1 - x) P(x), zero at supply; discharging: x P(x), zero at atmosphere, with
    P(x) = sum_k coef[row, k] x^k evaluated on x clipped to [0, 1], so that outside the
    supply/atmosphere range the branch continues as a straight line (reverse flow).
    Returns the magnitude of the path flow (sign is applied by the caller).
    """
    xc = min(max(x, 0.0), 1.0)
    acc = 0.0
    for k in range(coef.shape[1] - 1, -1, -1):
        acc = acc * xc + coef[row, k]
    if charging:
        return (1.0 - x) * acc
    return x * acc


@jit
def iso6358_psi_slope(pr, b, m):
    """psi(r) and dpsi/dr of :func:`iso6358_psi` (ISO 6358; docs/explanation/models.md#valve-mass-flow)."""
    if pr <= b:
        return 1.0, 0.0
    if pr <= LAMINAR_RATIO:
        s = (pr - b) / (1.0 - b)
        base = 1.0 - s * s
        psi = base ** m
        return psi, -2.0 * m * s / (1.0 - b) * (psi / base)
    psi_l = (1.0 - ((LAMINAR_RATIO - b) / (1.0 - b)) ** 2) ** m
    if pr < 1.0:
        return psi_l * (1.0 - pr) / (1.0 - LAMINAR_RATIO), -psi_l / (1.0 - LAMINAR_RATIO)
    return 0.0, -psi_l / (1.0 - LAMINAR_RATIO)


@jit
def iso6358_flow_slope(p_up, p_down, C, b, m, T_up):
    """:func:`iso6358_flow` [kg/s] with its partial derivatives d/dp_up, d/dp_down [kg/(s Pa)]."""
    k = C * RHO0 * math.sqrt(T0 / T_up)
    if p_up >= p_down:
        r = p_down / p_up
        psi, dpsi = iso6358_psi_slope(r, b, m)
        return k * p_up * psi, k * (psi - r * dpsi), k * dpsi
    r = p_up / p_down
    psi, dpsi = iso6358_psi_slope(r, b, m)
    return -k * p_down * psi, -k * dpsi, -k * (psi - r * dpsi)


@jit
def path_flow_slope(kind, path, p, coef, cond):
    """Signed full-opening flow into the chamber through ``path`` [kg/s] and its slope d/dp [kg/(s Pa)].

    The analytic slope feeds the linearly-implicit pressure update of the simulator.
    """
    charging = path == 0 or path == 2
    if kind == PERONDI_GUENTHER:
        inv_span = cond[3]
        x = (p - cond[1]) * inv_span
        inside = 0.0 < x < 1.0
        xc = min(max(x, 0.0), 1.0)
        acc = 0.0
        dacc = 0.0
        for k in range(coef.shape[1] - 1, -1, -1):
            dacc = dacc * xc + acc
            acc = acc * xc + coef[path, k]
        if not inside:
            dacc = 0.0
        if charging:
            return (1.0 - x) * acc, ((1.0 - x) * dacc - acc) * inv_span
        return -x * acc, -(acc + x * dacc) * inv_span
    if charging:
        q, _, dq = iso6358_flow_slope(cond[0], p, coef[path, 0], coef[path, 1], coef[path, 2], cond[2])
        return q, dq
    q, dq, _ = iso6358_flow_slope(p, cond[1], coef[path, 0], coef[path, 1], coef[path, 2], cond[2])
    return -q, -dq


@jit
def path_flow(kind, path, p, coef, cond):
    """Signed flow into the chamber through one valve path at full opening [kg/s].

    path : 0 supply->1, 1 1->exhaust, 2 supply->2, 3 2->exhaust; p : chamber pressure [Pa].
    """
    charging = path == 0 or path == 2
    if kind == PERONDI_GUENTHER:
        x = (p - cond[1]) * cond[3]
        q = polynomial_branch(x, coef, path, charging)
    elif charging:
        q = iso6358_flow(cond[0], p, coef[path, 0], coef[path, 1], coef[path, 2], cond[2])
    else:
        q = iso6358_flow(p, cond[1], coef[path, 0], coef[path, 1], coef[path, 2], cond[2])
    return q if charging else -q


@jit
def chamber_path(chamber, u):
    """Valve path feeding ``chamber`` (1 or 2) for command u [V]: see the module docstring."""
    if chamber == 1:
        return 0 if u > 0.0 else 1
    return 3 if u > 0.0 else 2


@jit
def mass_flow_scalar(chamber, p, u, kind, knots, opening, coef, cond):
    """Net mass flow into chamber 1 or 2 [kg/s] (the q_mi(p_i, u) of paper eqs 4-5).

    p : chamber pressure [Pa absolute]; u : valve command [V] relative to the null.
    """
    a = interp_row(u, knots, opening, chamber - 1)
    if a == 0.0:
        return 0.0
    return a * path_flow(kind, chamber_path(chamber, u), p, coef, cond)


@jit
def mass_flow_array(chamber, p, u, kind, knots, opening, coef, cond):
    """:func:`mass_flow_scalar` over equal-length 1-D arrays ``p`` [Pa] and ``u`` [V].

    Raises
    ------
    InputError : chamber not 1 or 2 (the compiled code cannot say which value it found;
        ``ValveModel.mass_flow`` checks first and does).
    """
    if chamber != 1 and chamber != 2:
        raise InputError("chamber: expected 1 or 2")
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = mass_flow_scalar(chamber, p[i], u[i], kind, knots, opening, coef, cond)
    return out


@jit
def valve_inverse_scalar(p1, p2, V1, V2, target, rRT, u_min, u_max, kind, knots, opening, coef, cond):
    """The command u with u_hat(p1, p2, y, u) = target [V] (paper eq. 38).

    Exact: with a common knot grid both openings are linear between knots and the
    pressure branches do not depend on u, so u_hat(u) is piecewise linear and
    monotone on each side of the null; the segment holding ``target`` is found and
    interpolated. An unreachable target saturates at u_min or u_max.
    target : desired u_hat [Pa/s]; u_min, u_max : command range [V].
    """
    if target == 0.0:
        return 0.0
    positive = target > 0.0
    g1 = rRT * path_flow(kind, chamber_path(1, 1.0 if positive else -1.0), p1, coef, cond) / V1
    g2 = -rRT * path_flow(kind, chamber_path(2, 1.0 if positive else -1.0), p2, coef, cond) / V2
    n = knots.shape[0]
    u_prev = 0.0
    uh_prev = g1 * interp_row(0.0, knots, opening, 0) + g2 * interp_row(0.0, knots, opening, 1)
    u_end = u_max if positive else u_min
    for j in range(n + 1):
        if j < n:
            k = j if positive else n - 1 - j
            uk = knots[k]
            if (positive and (uk <= 0.0 or uk >= u_end)) or ((not positive) and (uk >= 0.0 or uk <= u_end)):
                continue
            uh = g1 * opening[0, k] + g2 * opening[1, k]
        else:
            uk = u_end
            uh = g1 * interp_row(uk, knots, opening, 0) + g2 * interp_row(uk, knots, opening, 1)
        if (positive and uh >= target) or ((not positive) and uh <= target):
            if uh == uh_prev:
                return uk
            return u_prev + (target - uh_prev) / (uh - uh_prev) * (uk - u_prev)
        u_prev = uk
        uh_prev = uh
    return u_end


@jit
def valve_inverse_array(p1, p2, V1, V2, target, rRT, u_min, u_max, kind, knots, opening, coef, cond):
    """:func:`valve_inverse_scalar` over equal-length 1-D arrays."""
    out = np.empty(p1.shape[0])
    for i in range(p1.shape[0]):
        out[i] = valve_inverse_scalar(
            p1[i], p2[i], V1[i], V2[i], target[i], rRT, u_min, u_max, kind, knots, opening, coef, cond
        )
    return out


def sonic_conductance_from_nominal_flow(
    q_nominal: float, b: float, m: float = 0.5, p_up: float = PAPER_SUPPLY_PRESSURE, dp: float = 1.0e5
) -> float:
    """Sonic conductance C [m^3/(s Pa)] that gives a nominal flow (ISO 6358 subsonic formula, docs/explanation/models.md#valve-mass-flow;
    FESTO rates nominal flow at 6 bar gauge, 1 bar drop).

    Parameters
    ----------
    q_nominal : nominal flow [m^3/s ANR]
    b : critical pressure ratio [-]; m : subsonic index [-]
    p_up : upstream pressure [Pa absolute]; dp : pressure drop [Pa]

    Returns
    -------
    float : C = q_nominal / (p_up psi((p_up - dp)/p_up)) [m^3/(s Pa)]
    """
    pr = (p_up - dp) / p_up
    return q_nominal / (p_up * iso6358_psi(pr, b, m))
