"""The clamped-piston valve-step sequence of a plan, with holds sized from the chamber time constants.

A chamber of volume V [m^3] filled or emptied through the valve at a mass flow q [kg/s] changes its
pressure at dp/dt = r R T q / V (paper eq. 2 with y' = 0, docs/explanation/models.md#valve-mass-flow). Swinging it over the whole
range ps - p_atm at a constant flow takes

    tau(u) = V (ps - p_atm) / (R T q(u))                                            (1)

(isothermal, r = 1: slower than adiabatic, so conservative). The flow is estimated low: the valve's
rated flow Q_N [standard L/min] as mass, rho_0 Q_N (rho_0 = 1.185 kg/m^3, ISO 8778), which is below
its choked flow at a 7 bar supply, scaled by min(1, ps / 7 bar) for a lower supply and by the
opening (|u| - u_dz) / (u_max - u_dz) of a linear valve with dead zone u_dz:

    q(u) = rho_0 Q_N min(1, ps / 7e5 Pa) (|u| - u_dz) / (u_max - u_dz)              (2)

V is the larger chamber at the clamp position (both chambers must settle). Each command is held
n tau(u) (``settle_time_constants``, default 1.5), within [min_hold, max_hold]. On the paper's rig
1.5 tau(u) is 0.8-2.5 times the time the pressures take to come within 0.5 % of their end values
(tests/identify/plan/test_plan.py); longer holds only add flat, zero-flow stretches. On the iso-valve
rig ``identify valve`` picks the ISO 6358 family (fit 99.3 % against the true flow) in 3 of 4 seeds
with n = 1.5 and Perondi-Guenther (97.0-97.2 %) otherwise, and with n = 1 or n = 3: its family
choice there is a close call (BIC within 1 %), not a property of the plan.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from servopneu.plant.rig import RigGeometry

from .settings import P_RATED, RHO_0, PlanError, PlanSettings


def conservative_flow(settings: PlanSettings, supply_pressure: float, u: float) -> float:
    """Eq. (2) of this module: the low estimate of the valve's mass flow at command u.

    Parameters
    ----------
    settings : the plan settings (nominal_flow [standard L/min], u_max, dead_zone_guess [V])
    supply_pressure : ps [Pa absolute]
    u : command [V] relative to the null

    Returns
    -------
    float : q [kg/s] (0 inside the dead-zone guess)
    """
    opening = max(0.0, abs(u) - settings.dead_zone_guess) / (settings.u_max - settings.dead_zone_guess)
    return RHO_0 * settings.nominal_flow / 60e3 * min(1.0, supply_pressure / P_RATED) * min(opening, 1.0)


def chamber_time_constant(rig: RigGeometry, volume: float, flow: float) -> float:
    """Eq. (1) of this module: tau = V (ps - p_atm) / (R T q).

    Parameters
    ----------
    rig : the rig geometry (supply_pressure, atmospheric_pressure [Pa], gas_constant [J/(kg K)], temperature [K])
    volume : chamber volume V [m^3]
    flow : mass flow q [kg/s], > 0

    Returns
    -------
    float : tau [s]
    """
    return volume * (rig.supply_pressure - rig.atmospheric_pressure) / (rig.gas_constant * rig.temperature * flow)


def step_amplitudes(settings: PlanSettings) -> list[float]:
    """Step amplitudes [V]: the dead-zone guess plus offsets log-spaced from ``first_amplitude_offset`` to full
    opening (dense just above the dead zone, where the opening and the dead zone are estimated).

    Parameters
    ----------
    settings : the plan settings

    Returns
    -------
    list of float : ascending amplitudes [V], the last = u_max

    Raises
    ------
    PlanError : the first offset leaves no room below u_max.
    """
    span = settings.u_max - settings.dead_zone_guess
    if settings.first_amplitude_offset >= span:
        raise PlanError(f"plan first_amplitude_offset: expected below u_max - dead_zone_guess = {span:g} V, "
                        f"found {settings.first_amplitude_offset:g} V")
    offsets = np.geomspace(settings.first_amplitude_offset, span, settings.valve_amplitudes)
    return [round(float(settings.dead_zone_guess + d), 3) for d in offsets[:-1]] + [settings.u_max]


def valve_sequence(rig: RigGeometry, settings: PlanSettings, y_clamp: float, dt: float,
                   lead: float = 1.0) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """The command samples and step records of one clamp position.

    For each amplitude, ascending, and each sign: a reset to -sign * reset amplitude (full opening by
    default), then the step to sign * amplitude; each held n tau(u) within [min_hold, max_hold]
    (module docstring). ``lead`` [s] at u = 0 first.

    Parameters
    ----------
    rig : the rig geometry; settings : the plan settings; y_clamp : clamp position [m]
    dt : sample period [s]; lead : [s]

    Returns
    -------
    tuple : (u [V] per sample from t = 0, steps: u [V], role, t_start, t_end, hold, tau [s], capped)
    """
    volume = max(rig.volumes(y_clamp))
    reset = settings.reset_amplitude if settings.reset_amplitude is not None else settings.u_max
    commands = []
    for a in step_amplitudes(settings):
        for sign in (1.0, -1.0):
            commands += [(-sign * reset, "reset"), (sign * a, "step")]
    pieces = [np.zeros(int(round(lead / dt)))]
    steps, t_now = [], len(pieces[0]) * dt
    for u, role in commands:
        tau = chamber_time_constant(rig, volume, conservative_flow(settings, rig.supply_pressure, u))
        want = settings.settle_time_constants * tau
        hold = min(settings.max_hold, max(settings.min_hold, want))
        n = int(round(hold / dt))
        pieces.append(np.full(n, u))
        steps.append({"u": u, "role": role, "t_start": round(t_now, 9), "t_end": round(t_now + n * dt, 9),
                      "hold": round(n * dt, 9), "tau": round(tau, 6), "capped": bool(want > settings.max_hold)})
        t_now += n * dt
    return np.concatenate(pieces), steps
