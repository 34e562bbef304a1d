"""Replaying a logged run on the simulator: the log on a uniform grid, its sensor model, the
closed-loop replay (cascade controller + plant) and the open-loop k-step-ahead prediction.

Everything is SI: t [s], y [m], p1, p2 [Pa absolute], u [V].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from servopneu.controller import CascadeController, SensorNoise, closed_loop
from servopneu.controller.settings import ControllerSettings
from servopneu.plant import Bundle, simulate
from servopneu.plant.errors import InputError

from .reference import white_noise_std

#: the signals a replay compares, in the CSV's order
SIGNALS = ("y", "p1", "p2", "u")


@dataclass(frozen=True)
class Grid:
    """A log linearly interpolated onto t_k = k dt (the control ticks the replay simulates).

    Attributes
    ----------
    t : numpy.ndarray
        [s], from 0.
    dt : float
        Control period [s].
    signals : dict
        ``y`` [m], ``p1``, ``p2`` [Pa], ``u`` [V], ``y_ref`` [m] on ``t``.
    """

    t: np.ndarray
    dt: float
    signals: dict[str, np.ndarray]


def control_period(frame: pd.DataFrame) -> float:
    """The control period [s]: the log's median sample period rounded to 2 significant digits
    (a recorder's jitter, e.g. 1.0008 ms, is not a different controller rate)."""
    period = float(np.median(np.diff(frame["t"].to_numpy())))
    return float(f"{period:.2g}")


def to_grid(frame: pd.DataFrame, dt: float) -> Grid:
    """The log's y, p1, p2, u, y_ref on the uniform grid of period ``dt`` [s] (linear interpolation)."""
    t_log = frame["t"].to_numpy(dtype=float)
    n = int(math.floor((t_log[-1] - t_log[0]) / dt + 1e-9)) + 1
    t = t_log[0] + np.arange(n) * dt
    signals = {name: np.interp(t, t_log, frame[name].to_numpy(dtype=float)) for name in ("y", "p1", "p2", "u", "y_ref")}
    return Grid(t - t_log[0], dt, signals)


def quantisation_step(x: np.ndarray) -> float:
    """The ADC step of a quantised signal [unit of x], or 0 when the values are not on a grid.

    The smallest positive difference between distinct values, accepted when at least 95 % of all
    differences between neighbouring distinct values are integer multiples of it (within 1 %).
    """
    values = np.unique(x)
    if values.size < 3:
        return 0.0
    steps = np.diff(values)
    step = float(np.min(steps))
    if step <= 0 or step < 1e-12 * max(1.0, float(np.max(np.abs(values)))):
        return 0.0
    ratio = steps / step
    on_grid = np.abs(ratio - np.round(ratio)) < 0.01
    return step if on_grid.mean() >= 0.95 else 0.0


def estimate_sensors(frame: pd.DataFrame) -> tuple[SensorNoise, dict[str, float]]:
    """The sensor model of a log: white noise (Savitzky-Golay residual, NOTES in
    :func:`~.reference.white_noise_std`) less the quantisation's own lsb^2/12, and the ADC steps.

    Parameters
    ----------
    frame : pandas.DataFrame
        The log (y [m], p1, p2 [Pa]) at its own sample times.

    Returns
    -------
    (SensorNoise, dict)
        The model for the replay and its numbers by name (``position_std`` [m], ``pressure_std``
        [Pa], ``position_lsb`` [m], ``pressure_lsb`` [Pa]).
    """
    y, p1, p2 = (frame[name].to_numpy(dtype=float) for name in ("y", "p1", "p2"))
    q_y = quantisation_step(y)
    q_p = min(quantisation_step(p1), quantisation_step(p2))
    # a short window: the pressures move fast (valve time constants of tens of ms)
    s_y = white_noise_std(y, 11)
    s_p = 0.5 * (white_noise_std(p1, 11) + white_noise_std(p2, 11))
    s_y = math.sqrt(max(s_y**2 - q_y**2 / 12.0, 0.0))
    s_p = math.sqrt(max(s_p**2 - q_p**2 / 12.0, 0.0))
    numbers = {"position_std": s_y, "pressure_std": s_p, "position_lsb": q_y, "pressure_lsb": q_p}
    return SensorNoise(**numbers), numbers


def replay(bundle: Bundle, model: Bundle, settings: ControllerSettings, grid: Grid, reference: np.ndarray,
           noise: SensorNoise, seed: int, friction_compensation: bool | None = None) -> pd.DataFrame:
    """The closed-loop replay: the rig's cascade controller (gains ``settings``, model ``model``)
    on the plant ``bundle``, tracking the rebuilt reference from the log's first state.

    Parameters
    ----------
    bundle : Bundle
        The plant (the bundle under validation).
    model : Bundle
        The controller's model (valve inverse, observer, mass).
    settings : ControllerSettings
        The rig's ``[controller]``.
    grid : Grid
        The log on the control grid (initial y, p1, p2 from its first sample).
    reference : numpy.ndarray
        (4, N) y_d and derivatives on ``grid.t`` [m, m/s, m/s^2, m/s^3].
    noise : SensorNoise
        Sensor model.
    seed : int
        Noise seed.
    friction_compensation : bool, optional
        Override the setting (the counterfactual run).

    Returns
    -------
    pandas.DataFrame
        :func:`servopneu.controller.closed_loop`'s columns.
    """
    if friction_compensation is not None:
        settings = dataclasses.replace(settings, friction_compensation=bool(friction_compensation))
    controller = CascadeController.from_settings(model, settings)
    stroke = bundle.rig.stroke
    y0 = min(max(float(grid.signals["y"][0]), 0.0), stroke)
    p0 = (float(grid.signals["p1"][0]), float(grid.signals["p2"][0]))
    return closed_loop(bundle, controller, lambda t: reference[:, :t.size], grid.t.size * grid.dt, grid.dt,
                       noise, seed, y0=y0, p0=p0, check_stability=False)


def velocity_estimate(y: np.ndarray, dt: float, window: int = 21, deriv: int = 1) -> np.ndarray:
    """d^k y/dt^k (k = ``deriv``; [m/s], [m/s^2]) of a noisy sampled position: the derivative of a
    cubic Savitzky-Golay fit over ``window`` samples."""
    from scipy.signal import savgol_filter

    window = min(window, y.size - (1 - y.size % 2))
    if window < 5:
        return np.gradient(y, dt) if deriv == 1 else np.gradient(np.gradient(y, dt), dt)
    return savgol_filter(y, window, 3, deriv=deriv, delta=dt, mode="interp")


def k_step_ahead(bundle: Bundle, grid: Grid, horizon: float = 0.05, spacing: float = 0.1) -> dict[str, Any]:
    """Open-loop prediction: from logged states every ``spacing`` [s], the logged command applied
    to the plant for ``horizon`` [s]; the predicted p1, p2, y against the logged ones.

    The bristle state is not logged; each window starts from the deflection the force balance
    gives with dz/dt = 0 (paper eqs 6-7): sigma0 z = A (p1 - p2) - M a - sigma2 v, clipped to the
    bristles' range |z| <= Fs / sigma0, with v and a from a Savitzky-Golay fit of the logged y.
    (At rest the friction carries whatever the pressures push with; z = 0 there would release it.)

    Parameters
    ----------
    bundle : Bundle
        The plant.
    grid : Grid
        The log on the control grid.
    horizon, spacing : float
        Window length and start spacing [s].

    Returns
    -------
    dict
        ``k`` (samples per window), ``starts`` [s], ``predicted`` / ``logged``: signal -> (W, k+1)
        arrays, and ``rms_end``: signal -> RMS error at the end of the window [SI].

    Raises
    ------
    InputError
        The log is shorter than one window.
    """
    dt = grid.dt
    k = max(1, int(round(horizon / dt)))
    step = max(1, int(round(spacing / dt)))
    n = grid.t.size
    starts = np.arange(0, n - k - 1, step)
    if starts.size == 0:
        raise InputError(f"k-step-ahead: the log ({n} samples) is shorter than one window of {k + 1} samples")
    fr = bundle.require("friction", "predict the logged run open loop")
    stroke = bundle.rig.stroke
    v_est = velocity_estimate(grid.signals["y"], dt)
    a_est = velocity_estimate(grid.signals["y"], dt, window=51, deriv=2)
    rig = bundle.rig
    z_max = fr.Fs / fr.sigma0
    predicted = {name: np.empty((starts.size, k + 1)) for name in ("y", "p1", "p2")}
    logged = {name: np.empty((starts.size, k + 1)) for name in ("y", "p1", "p2")}
    p_lo, p_hi = bundle.rig.atmospheric_pressure * 0.5, bundle.rig.supply_pressure * 1.5
    for i, s in enumerate(starts):
        v0 = float(v_est[s])
        force = rig.piston_area * (grid.signals["p1"][s] - grid.signals["p2"][s]) - rig.moving_mass * a_est[s]
        z0 = float(np.clip((force - fr.sigma2 * v0) / fr.sigma0, -z_max, z_max))
        y0 = min(max(float(grid.signals["y"][s]), 0.0), stroke)
        p0 = tuple(min(max(float(grid.signals[p][s]), p_lo), p_hi) for p in ("p1", "p2"))
        run = simulate(bundle, grid.signals["u"][s:s + k + 1], dt, y0=y0, p0=p0, v0=v0, z0=z0)
        for name in predicted:
            predicted[name][i] = run[name].to_numpy()
            logged[name][i] = grid.signals[name][s:s + k + 1]
    rms_end = {name: float(np.sqrt(np.mean((predicted[name][:, -1] - logged[name][:, -1]) ** 2))) for name in predicted}
    return {"k": k, "horizon": k * dt, "starts": grid.t[starts], "predicted": predicted, "logged": logged,
            "rms_end": rms_end}
