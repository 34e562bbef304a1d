"""The closed loop: the cascade controller sampling a simulated rig at 1 kHz.

The controller sees what a rig controller sees: y, p1, p2 sampled every dt with
sensor noise and quantisation (:class:`SensorNoise`), velocity from a filtered
backward difference. The plant is the truth bundle given to :func:`closed_loop`,
the controller works from its own (nominal) bundle.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant import Bundle
from servopneu.plant._kernels import plant_tick
from servopneu.plant.errors import InputError
from servopneu.plant.friction import bristle_rate, friction_force
from servopneu.plant.parameters import check_number
from servopneu.plant.simulator import DEFAULT_MAX_STEP, check_pressure_pair, substeps_for

from . import _kernel
from .cascade import CascadeController
from .references import make_reference, sample_reference

OUTPUT_COLUMNS = _kernel.OUTPUT_COLUMNS
#: a controller step from outside the workbench (e.g. exported C loaded with ctypes):
#: (y [m], p1 [Pa], p2 [Pa], y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3]) -> u [V]
ControllerStep = Callable[[float, float, float, float, float, float, float], float]


@dataclass(frozen=True)
class SensorNoise:
    """Sensor model: white Gaussian noise and quantisation.

    Parameters
    ----------
    position_std : float
        Standard deviation of the position noise [m], >= 0.
    pressure_std : float
        Standard deviation of the pressure noise [Pa], >= 0.
    position_lsb : float
        Position quantisation step [m], >= 0 (0 = none).
    pressure_lsb : float
        Pressure quantisation step [Pa], >= 0 (0 = none).

    Raises
    ------
    InputError
        A value that is not a non-negative finite number, named ``noise.<field>``.
    """

    position_std: float = 0.0
    pressure_std: float = 0.0
    position_lsb: float = 0.0
    pressure_lsb: float = 0.0

    def __post_init__(self) -> None:
        for name, unit in (("position_std", "m"), ("pressure_std", "Pa"), ("position_lsb", "m"),
                           ("pressure_lsb", "Pa")):
            object.__setattr__(self, name, check_number(f"noise.{name}", getattr(self, name), unit, lower=0.0))

    @classmethod
    def typical(cls, stroke: float = 1.0) -> SensorNoise:
        """A potentiometer on a 16-bit ADC over the stroke, piezoresistive pressure sensors
        (0-10 bar, 16-bit, 0.05 % noise): what the paper's dSPACE rig would log.

        Parameters
        ----------
        stroke : float
            The position sensor's range [m].

        Returns
        -------
        SensorNoise
        """
        return cls(position_std=2e-5, pressure_std=300.0, position_lsb=stroke / 2**16, pressure_lsb=1e6 / 2**16)


def stream_seed(seed: int, name: str) -> np.random.SeedSequence:
    """The seed sequence of the random stream ``name`` under the master seed ``seed``.

    The one rule for every named random draw (a synthetic run's sensor noise, a log's timestamp
    jitter, a Monte Carlo run's noise and its parameter draws): ``SeedSequence([seed, h])`` with
    ``h`` the first 8 bytes (little-endian) of the BLAKE2b digest of the UTF-8 name. A run's stream
    is named by its log name (``"motion-0050p00mm_s"``), the ROS 2 timestamp jitter of a log by
    ``"<log name>.mcap jitter"``; so a stream depends only on the seed and its own name, and adding
    an experiment, a speed or a run shifts no other stream (a list position would).

    Parameters
    ----------
    seed : master seed, a non-negative integer
    name : the stream's name, unique within a data set

    Returns
    -------
    numpy.random.SeedSequence

    Raises
    ------
    InputError : seed not a non-negative integer, or name not a non-empty string.
    """
    seed = check_seed(seed)
    if not isinstance(name, str) or not name:
        raise InputError(f"random stream name: expected a non-empty string, found {name!r}")
    digest = hashlib.blake2b(name.encode("utf-8"), digest_size=8).digest()
    return np.random.SeedSequence([seed, int.from_bytes(digest, "little")])


def check_seed(seed: Any) -> int:
    """A master seed, checked.

    Parameters
    ----------
    seed : a non-negative integer (bool refused)

    Returns
    -------
    int

    Raises
    ------
    InputError : anything else.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, found {seed!r}")
    return int(seed)


def closed_loop(
    bundle: Bundle,
    controller: CascadeController | ControllerStep,
    reference: Any,
    t_end: float,
    dt: float = 1e-3,
    noise: SensorNoise | None = None,
    seed: int = 0,
    *,
    y0: float | None = None,
    p0: tuple[float, float] | None = None,
    max_step: float = DEFAULT_MAX_STEP,
    check_stability: bool = True,
    sensor_offsets: Any = None,
) -> pd.DataFrame:
    """Run ``controller`` on the plant ``bundle`` tracking ``reference`` for t_end [s].

    Parameters
    ----------
    bundle : Bundle
        The simulated (true) rig; the controller works from its own ``controller.bundle``.
    controller : CascadeController or callable
        The controller, sampling every dt: the workbench's compiled cascade controller, or a
        callable step (y, p1, p2, y_d, dy_d, ddy_d, dddy_d) -> u [V] (SI, the readings the
        sensor model gives) called once per tick in order, e.g. an exported C controller (start
        it from its reset state: the loop does not reset it). The loop around a callable runs at
        Python speed (~40 us per tick), with the same sensors and plant; its
        ``z_hat``, ``F_hat``, ``v_hat`` and ``p_delta_d`` columns are NaN (not observable).
    reference : str, Reference or callable
        ``"paper-polynomial"``, ``"paper-sine"``, a Reference, or a callable
        t -> (y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3]).
    t_end : float
        Duration [s], at least one dt.
    dt : float
        Control period [s].
    noise : SensorNoise, optional
        Sensor model (None = perfect sensors).
    seed : int
        Seed of the noise RNG.
    y0 : float, optional
        Initial position [m] in [0, stroke] (default y_d(0)).
    p0 : (float, float), optional
        Initial (p1, p2) [Pa] (default both at the mean of supply and atmosphere).
    max_step : float
        Plant internal step [s].
    check_stability : bool
        Warn (StabilityWarning) when the reference's speed breaks eqs 46-48 (a CascadeController only).
    sensor_offsets : array_like, optional
        (3, N) slow offsets added to the readings of y [m], p1, p2 [Pa] before quantisation
        (sensor drift the controller sees, as on a real rig).

    Returns
    -------
    pandas.DataFrame
        Columns t, y_ref, v_ref, y, v, p1, p2, z, u, z_hat, F_hat, v_hat, y_meas, p1_meas,
        p2_meas, p_delta_d, friction (row k: the state at t_k and the command computed from it);
        ``attrs`` holds dt, reference, friction_compensation (None for a callable) and seed.

    Raises
    ------
    InputError
        A bad argument, named (``t_end``, ``dt``, ``max_step``, ``y0``, ``p0``, ``sensor_offsets``,
        ``bundle``, ``controller``), or a callable controller returning a non-finite command.
    """
    if not isinstance(bundle, Bundle):
        raise InputError(f"bundle: expected a servopneu.plant.Bundle, found {type(bundle).__name__}")
    compiled = isinstance(controller, CascadeController)
    if not compiled and not callable(controller):
        raise InputError(f"controller: expected a CascadeController or a callable step, found {type(controller).__name__}")
    bundle.require("valve", "simulate the closed loop")
    bundle.require("friction", "simulate the closed loop")
    t_end = check_number("t_end", t_end, "s", lower=0.0, lower_open=True)
    dt = check_number("dt", dt, "s", lower=0.0, lower_open=True)
    max_step = check_number("max_step", max_step, "s", lower=0.0, lower_open=True)
    n = int(round(t_end / dt))
    if n < 1:
        raise InputError(f"t_end: expected at least one control period dt = {dt:g} s, found {t_end!r}")
    t = np.arange(n) * dt
    ref = make_reference(reference, bundle.rig.stroke)
    ref_samples = np.ascontiguousarray(sample_reference(ref, t, bundle.rig.stroke))
    if check_stability and compiled:
        controller.warn_stability(float(np.max(np.abs(ref_samples[1]))))
    rig = bundle.rig
    y0 = float(ref_samples[0, 0]) if y0 is None else check_number("y0", y0, "m", lower=0.0, upper=rig.stroke)
    if p0 is None:
        p_mid = 0.5 * (rig.supply_pressure + rig.atmospheric_pressure)
        p0 = (p_mid, p_mid)
    p0 = check_pressure_pair(p0)
    noise = noise or SensorNoise()
    rng = np.random.default_rng(seed)
    noise_samples = np.zeros((3, n))
    if noise.position_std > 0:
        noise_samples[0] = rng.normal(0.0, noise.position_std, n)
    if noise.pressure_std > 0:
        noise_samples[1:] = rng.normal(0.0, noise.pressure_std, (2, n))
    if sensor_offsets is not None:
        offsets = np.asarray(sensor_offsets, dtype=float)
        if offsets.shape != (3, n) or not np.all(np.isfinite(offsets)):
            raise InputError(f"sensor_offsets: expected finite offsets of shape (3, {n}) for y, p1, p2, "
                             f"found shape {offsets.shape}")
        noise_samples += offsets
    x0 = np.array([y0, 0.0, float(p0[0]), float(p0[1]), 0.0])
    loop = _kernel.LoopSettings(dt=dt, nsub=substeps_for(dt, max_step), q_y=noise.position_lsb,
                                q_p=noise.pressure_lsb)
    plant = _kernel.PlantArgs(rig=bundle.rig_array(), friction=bundle.friction.as_array(), valve=bundle.valve.kernel)
    if compiled:
        out = _kernel.closed_loop_kernel(ref_samples, noise_samples, x0, loop, controller.kernel_params(),
                                         controller.bundle.valve.kernel, plant)
    else:
        out = _stepped_loop(controller, ref_samples, noise_samples, x0, loop, plant)
    fr = bundle.friction
    z, v = out[:, _kernel.COL_Z], out[:, _kernel.COL_V]
    # eq. 7 with eq. 8, vectorised here: computing it inside the compiled loop slowed the loop by a third
    out[:, _kernel.COL_FRICTION] = friction_force(z, bristle_rate(z, v, fr.sigma0, fr.g(v)), v, fr.sigma0, fr.sigma1,
                                                  fr.sigma2)
    frame = pd.DataFrame(out, columns=list(_kernel.OUTPUT_COLUMNS), copy=False)
    frame.attrs.update({"dt": dt, "reference": ref.name,
                        "friction_compensation": controller.friction_compensation if compiled else None, "seed": seed})
    return frame


def _stepped_loop(step: ControllerStep, ref: np.ndarray, noise: np.ndarray, x0: np.ndarray,
                  loop: _kernel.LoopSettings, plant: _kernel.PlantArgs) -> np.ndarray:
    """:func:`_kernel.closed_loop_kernel` with the command from ``step``: the same sensor model
    (:func:`_kernel.quantised`) and plant (``plant_tick``), tick by tick in Python."""
    n = ref.shape[1]
    out = np.full((n, len(OUTPUT_COLUMNS)), np.nan)
    y, v, p1, p2, z = (float(x) for x in x0)
    dt, nsub = loop.dt, loop.nsub
    pv = plant.valve
    for k in range(n):
        ym = _kernel.quantised(y + noise[0, k], loop.q_y)
        p1m = _kernel.quantised(p1 + noise[1, k], loop.q_p)
        p2m = _kernel.quantised(p2 + noise[2, k], loop.q_p)
        u = float(step(ym, p1m, p2m, ref[0, k], ref[1, k], ref[2, k], ref[3, k]))
        if not math.isfinite(u):
            raise InputError(f"controller: the callable step returned u = {u!r} at t = {k * dt:g} s")
        out[k, :_kernel.COL_U + 1] = (k * dt, ref[0, k], ref[1, k], y, v, p1, p2, z, u)
        out[k, _kernel.COL_Y_MEAS:_kernel.COL_P2_MEAS + 1] = (ym, p1m, p2m)
        y, v, p1, p2, z = plant_tick(y, v, p1, p2, z, u, nsub, dt, 0.0, False, plant.rig, plant.friction, pv.kind,
                                     pv.knots, pv.opening, pv.coef, pv.cond)
    return out


def controller_commands(controller: CascadeController, measured: Any, reference: Any, dt: float) -> pd.DataFrame:
    """The compiled controller of :func:`closed_loop` fed given readings instead of a plant: the
    commands it sends for a logged run's measured y, p1, p2 and reference.

    Parameters
    ----------
    controller : CascadeController
        The controller (gains and model).
    measured : array_like
        (3, N): the readings y [m], p1, p2 [Pa absolute] at the control ticks.
    reference : array_like
        (4, N): y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3] at the same ticks.
    dt : float
        Control period [s].

    Returns
    -------
    pandas.DataFrame
        Columns t [s], u [V], v_hat [m/s], z_hat [m] (the observer state the command used),
        F_hat [N], p_delta_d [Pa]; row k is tick k. Fed a closed-loop run's ``y_meas``,
        ``p1_meas``, ``p2_meas`` and reference, ``u`` is that run's ``u``.

    Raises
    ------
    InputError
        ``controller`` not a CascadeController, arrays of other shapes or not finite, a bad ``dt``.
    """
    if not isinstance(controller, CascadeController):
        raise InputError(f"controller: expected a CascadeController, found {type(controller).__name__}")
    dt = check_number("dt", dt, "s", lower=0.0, lower_open=True)
    meas = np.ascontiguousarray(measured, dtype=float)
    ref = np.ascontiguousarray(reference, dtype=float)
    if meas.ndim != 2 or meas.shape[0] != 3 or meas.shape[1] < 1 or not np.all(np.isfinite(meas)):
        raise InputError(f"measured: expected finite readings y, p1, p2 of shape (3, N), found shape {meas.shape}")
    if ref.shape != (4, meas.shape[1]) or not np.all(np.isfinite(ref)):
        raise InputError(f"reference: expected a finite y_d and 3 derivatives of shape (4, {meas.shape[1]}), "
                         f"found shape {ref.shape}")
    out = _kernel.controller_kernel(meas, ref, dt, controller.kernel_params(), controller.bundle.valve.kernel)
    frame = pd.DataFrame(out, columns=list(_kernel.CONTROLLER_COLUMNS), copy=False)
    frame.insert(0, "t", np.arange(meas.shape[1]) * dt)
    return frame


def tracking_error(frame: pd.DataFrame) -> np.ndarray:
    """y - y_ref [m] of a closed-loop result.

    Parameters
    ----------
    frame : a :func:`closed_loop` result with columns ``y`` and ``y_ref`` [m]

    Returns
    -------
    numpy.ndarray : the tracking error y - y_ref [m] per sample
    """
    return frame["y"].to_numpy() - frame["y_ref"].to_numpy()

