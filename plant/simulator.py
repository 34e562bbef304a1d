"""The simulator's public entry points: the whole rig, and the mechanics alone.

Outputs are sampled every ``dt`` like a rig's 1 kHz logger; the internal step is the
simulator's business (``max_step``; see ``_kernels`` for the scheme).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from . import _kernels
from .errors import AccuracyWarning, InputError
from .friction import LuGre
from .parameters import check_number

if TYPE_CHECKING:
    from .bundle import Bundle

#: Default internal step of the full plant [s]; see the step-halving test in tests/plant/test_simulate.py.
DEFAULT_MAX_STEP = 5e-4


def _positive(name: str, value: Any, unit: str) -> float:
    return check_number(name, value, unit, lower=0.0, lower_open=True)


def check_finite(name: str, value: Any, unit: str) -> float:
    """``value`` as float if it is a finite real number [unit] (:func:`check_number` without bounds).

    Parameters
    ----------
    name : what the value is (an argument name); unit : its unit

    Returns
    -------
    float

    Raises
    ------
    InputError : "NAME: expected a finite number [UNIT], found VALUE".
    """
    return check_number(name, value, unit)


def check_pressure_pair(p0: Any) -> tuple[float, float]:
    """Initial chamber pressures (p1, p2) [Pa absolute], both positive and finite.

    Parameters
    ----------
    p0 : a pair (p1, p2) [Pa absolute]

    Returns
    -------
    tuple : (p1, p2) as floats

    Raises
    ------
    InputError : not a pair, or a value that is not a positive finite number (named ``p0[i]``).
    """
    try:
        n = len(p0)
    except TypeError:
        n = -1
    if n != 2:
        raise InputError(f"p0: expected a pair (p1, p2) [Pa absolute], found {p0!r}")
    return _positive("p0[0]", p0[0], "Pa"), _positive("p0[1]", p0[1], "Pa")


def substeps_for(dt: float, max_step: float) -> int:
    """Number of equal substeps of one sample period dt [s] so that each is <= max_step [s].

    Parameters
    ----------
    dt : sample period [s]; max_step : largest internal step [s]

    Returns
    -------
    int : ceil(dt / max_step), at least 1
    """
    return max(1, int(math.ceil(dt / max_step - 1e-9)))


def _signal(name: str, values: Any, n: int | None = None, unit: str = "") -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(f"{name}: expected a 1-D array of samples [{unit}], found shape {arr.shape}")
    if n is not None and arr.size != n:
        raise InputError(f"{name}: expected {n} samples, found {arr.size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise InputError(f"{name}: expected finite values [{unit}], found {int(bad.sum())} non-finite "
                         f"(first at sample {int(np.argmax(bad))})")
    return np.ascontiguousarray(arr)


def simulate(
    bundle: Bundle,
    u: Any,
    dt: float = 1e-3,
    y0: float | None = None,
    p0: tuple[float, float] | None = None,
    clamp: bool = False,
    *,
    v0: float = 0.0,
    z0: float = 0.0,
    external_force: Any = 0.0,
    max_step: float = DEFAULT_MAX_STEP,
) -> pd.DataFrame:
    """Open-loop run of the rig (paper eqs 4-9) under held valve commands.

    Parameters
    ----------
    bundle : the rig; needs its ``valve`` and ``friction`` sections
    u : commands [V], u[k] held for dt from t = k dt (a DAC's zero-order hold)
    dt : sample period [s]
    y0 : initial position [m] in [0, L] (default mid-stroke)
    p0 : initial chamber pressures (p1, p2) [Pa absolute] (default both at the mean of supply and
        atmosphere)
    clamp : hold the piston at y0 (the valve identification experiment); its velocity is then 0
    v0 : initial velocity [m/s]; must be 0 with ``clamp``
    z0 : initial bristle deflection [m]
    external_force : F_e [N], scalar or one value per sample
    max_step : internal step [s]; the simulator refines it further where a chamber is stiff, up to
        ``_kernels.MAX_REFINE`` times per sample period

    Returns
    -------
    pandas.DataFrame : columns t, y, v, p1, p2, z, u; row k is the state at t_k, when command u[k]
        is applied, as a rig logs it. ``attrs["final_state"]`` holds (y, v, p1, p2, z) after the
        last command, ``attrs["capped_ticks"]`` the number of sample periods in which the
        substep refinement hit its cap with a pressure changing by more than 5 % per substep (the
        warning below), ``attrs["stiff_capped_ticks"]`` those where only the stiffness criterion
        did (near a flow equilibrium; accurate, no warning).

    Raises
    ------
    MissingSectionError : the bundle has no valve or no friction section (names the command that makes it).
    InputError : a non-finite or out-of-range argument, or ``clamp`` with a non-zero ``v0``.

    Warns
    -----
    AccuracyWarning : once per run, when the substep refinement hit its cap with a pressure
        changing faster than it resolves (how many samples, first and last time).
    """
    valve = bundle.require("valve", "simulate")
    friction = bundle.require("friction", "simulate")
    dt = _positive("dt", dt, "s")
    max_step = _positive("max_step", max_step, "s")
    u_arr = _signal("u", u, unit="V")
    n = u_arr.size
    f_ext = _signal("external_force", external_force, n, "N")
    rig = bundle.rig
    y0 = rig.stroke / 2 if y0 is None else check_number("y0", y0, "m")
    if not (0.0 <= y0 <= rig.stroke):
        raise InputError(f"y0: expected a position in [0, {rig.stroke:g}] m, found {y0!r}")
    if p0 is None:
        p_mid = 0.5 * (rig.supply_pressure + rig.atmospheric_pressure)
        p0 = (p_mid, p_mid)
    p10, p20 = check_pressure_pair(p0)
    v0 = check_number("v0", v0, "m/s")
    if clamp and v0 != 0.0:
        raise InputError(f"v0: expected 0 m/s with clamp=True (a clamped piston does not move), found {v0!r}")
    z0 = check_number("z0", z0, "m")
    nsub = substeps_for(dt, max_step)
    k = valve.kernel
    samples, final, capped = _kernels.simulate_kernel(
        u_arr, f_ext, dt, nsub, float(y0), float(v0), p10, p20, float(z0), bool(clamp),
        bundle.rig_array(), friction.as_array(), k.kind, k.knots, k.opening, k.coef, k.cond,
    )
    n_capped = int(np.count_nonzero(capped == _kernels.CAPPED_RATE))
    if n_capped:
        ticks = np.flatnonzero(capped == _kernels.CAPPED_RATE)
        warnings.warn(
            f"simulate: the substep refinement hit its cap ({_kernels.MAX_REFINE} x {nsub} substeps per "
            f"{dt:g} s sample) in {n_capped} of {n} samples, first at t = {ticks[0] * dt:g} s, last at "
            f"t = {ticks[-1] * dt:g} s; a chamber pressure changed by more than 5 % per substep there, "
            f"so it may be inaccurate (lower max_step or dt)",
            AccuracyWarning, stacklevel=2,
        )
    frame = pd.DataFrame(
        {
            "t": np.arange(n) * dt,
            "y": samples[:, 0],
            "v": samples[:, 1],
            "p1": samples[:, 2],
            "p2": samples[:, 3],
            "z": samples[:, 4],
            "u": u_arr,
        }
    )
    frame.attrs["final_state"] = tuple(float(x) for x in final)
    frame.attrs["dt"] = dt
    frame.attrs["clamp"] = bool(clamp)
    frame.attrs["capped_ticks"] = n_capped
    frame.attrs["stiff_capped_ticks"] = int(np.count_nonzero(capped == _kernels.CAPPED_STIFF))
    return frame


def default_mechanics_step(friction: LuGre, mass: float, dt: float) -> float:
    """Internal step [s] that resolves the presliding oscillation sqrt(sigma0/M) and the damping
    time M/(sigma1 + sigma2) with 50 steps per unit (the z relaxation is integrated exactly).

    Parameters
    ----------
    friction : LuGre parameters; mass : M [kg]; dt : output sample period [s]

    Returns
    -------
    float : min(dt, 0.02 / max(sqrt(sigma0/M), (sigma1 + sigma2)/M)) [s]
    """
    omega = math.sqrt(friction.sigma0 / mass)
    rate = max(omega, (friction.sigma1 + friction.sigma2) / mass)
    return min(dt, 0.02 / rate)


def mechanics_samples(friction: LuGre, mass: float, force: np.ndarray, dt: float, nsub: int,
                      y0: float, v0: float, z0: float) -> np.ndarray:
    """The compiled mechanics of :func:`simulate_mechanics` as a bare array, for inner loops.

    Mass with LuGre friction (eqs 7-9) driven by force samples, M y'' = force - F_a (eq. 12 with
    the pneumatic force given). No input checks and no DataFrame: a fit that simulates hundreds of
    short windows per evaluation would spend more on those than on the simulation.

    Parameters
    ----------
    friction : LuGre parameters
    mass : moving mass M [kg]
    force : contiguous float64 force samples [N] every dt, linear in between
    dt : sample period [s]
    nsub : substeps per sample (:func:`substeps_for` of :func:`default_mechanics_step`)
    y0, v0, z0 : initial position [m], velocity [m/s], bristle deflection [m]

    Returns
    -------
    numpy.ndarray
        (N, 4) columns y [m], v [m/s], z [m], F_a [N] at t_k = k dt, N = force.size.
    """
    return _kernels.mechanics_kernel(force, dt, nsub, y0, v0, z0, mass, friction.as_array())


def mechanics_windows(friction: LuGre, mass: float, force: np.ndarray, offsets: np.ndarray, dt: float, nsub: int,
                       y0: np.ndarray, v0: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """Positions of :func:`mechanics_samples` for many independent windows in one compiled call.

    Mass with LuGre friction (eqs 7-9) driven by force samples, M y'' = force - F_a (eq. 12 with
    the pneumatic force given), window by window: a fit that simulates hundreds of short windows
    per evaluation would otherwise spend most of its time entering the compiled code.

    Parameters
    ----------
    friction : LuGre parameters
    mass : moving mass M [kg]
    force : contiguous float64 force samples [N] of all windows, concatenated (each every dt, linear in between)
    offsets : int64 window boundaries into ``force``: window w is ``offsets[w]:offsets[w + 1]``
    dt : sample period [s]
    nsub : substeps per sample (:func:`substeps_for` of :func:`default_mechanics_step`)
    y0, v0, z0 : per-window initial position [m], velocity [m/s], bristle deflection [m]

    Returns
    -------
    numpy.ndarray
        y [m] at every sample, concatenated like ``force``.
    """
    return _kernels.mechanics_windows_kernel(force, offsets, dt, nsub, y0, v0, z0, mass, friction.as_array())


def _is_numba_function(obj: Any) -> bool:
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover
        return False
    return isinstance(obj, CPUDispatcher)


def simulate_mechanics(
    friction: LuGre,
    mass: float,
    force: Any,
    t_end: float,
    dt: float = 1e-3,
    y0: float = 0.0,
    v0: float = 0.0,
    *,
    z0: float = 0.0,
    max_step: float | None = None,
) -> pd.DataFrame:
    """The mechanical subsystem alone, M y'' = F(t) - F_a (paper eq. 12), a free mass.

    Parameters
    ----------
    friction : LuGre parameters (a bundle's: ``bundle.require("friction", ...)``)
    mass : M [kg]
    force : driving force [N], either samples every dt from t = 0 (linear in between; at least
        t_end/dt + 1 of them) or a callable force(t [s], y [m], v [m/s]) evaluated at every internal
        step — a numba ``@njit`` function runs compiled, a plain Python one runs at Python speed
    t_end : duration [s]
    dt : output sample period [s]
    y0, v0, z0 : initial position [m], velocity [m/s], bristle deflection [m]
    max_step : internal step [s] (default :func:`default_mechanics_step`)

    Returns
    -------
    pandas.DataFrame : columns t, y, v, z, friction (F_a [N]) at t = k dt

    Raises
    ------
    InputError : ``friction`` is not a LuGre (None: "make it with 'identify friction ...'"), a
        non-finite or non-positive argument, too few force samples, a force callable returning
        NaN or inf.
    """
    if friction is None:
        raise InputError("friction: expected a servopneu.plant.LuGre, found None (a bundle without a 'friction' "
                         "section? make it with 'identify friction LOGS... -o BUNDLE')")
    if not isinstance(friction, LuGre):
        raise InputError(f"friction: expected a servopneu.plant.LuGre, found {type(friction).__name__}")
    mass = _positive("mass", mass, "kg")
    t_end = _positive("t_end", t_end, "s")
    y0, v0, z0 = check_number("y0", y0, "m"), check_number("v0", v0, "m/s"), check_number("z0", z0, "m")
    dt = _positive("dt", dt, "s")
    n = int(round(t_end / dt)) + 1
    h = default_mechanics_step(friction, mass, dt) if max_step is None else _positive("max_step", max_step, "s")
    nsub = substeps_for(dt, h)
    fr = friction.as_array()
    if callable(force):
        if _is_numba_function(force):
            out = _kernels.mechanics_callable_kernel(force, n, dt, nsub, float(y0), float(v0), float(z0), mass, fr)
            bad = ~np.isfinite(out).all(axis=1)
            if bad.any():
                raise InputError(f"force: the compiled callable drove the state non-finite by t = "
                                 f"{int(np.argmax(bad)) * dt:g} s (did it return NaN or inf?)")
        else:
            out = _python_force_loop(force, n, dt, nsub, float(y0), float(v0), float(z0), mass, fr)
    else:
        f = _signal("force", force, unit="N")
        if f.size < n:
            raise InputError(f"force: expected at least {n} samples for t_end = {t_end:g} s at dt = {dt:g} s, "
                             f"found {f.size}")
        out = _kernels.mechanics_kernel(np.ascontiguousarray(f[:n]), dt, nsub, float(y0), float(v0), float(z0),
                                        mass, fr)
    return pd.DataFrame({"t": np.arange(n) * dt, "y": out[:, 0], "v": out[:, 1], "z": out[:, 2],
                         "friction": out[:, 3]})


def _python_force_loop(force: Callable[[float, float, float], float], n: int, dt: float, nsub: int,
                       y: float, v: float, z: float, mass: float, fr: np.ndarray) -> np.ndarray:
    out = np.empty((n, 4))
    h = dt / nsub
    for k in range(n):
        out[k] = (y, v, z, _kernels.friction_now(z, v, fr))
        if k == n - 1:
            break
        for j in range(nsub):
            f = float(force(k * dt + j * h, y, v))
            if not math.isfinite(f):
                raise InputError(f"force: the callable returned {f!r} at t = {k * dt + j * h:g} s")
            y, v, z = _kernels.piston_update(y, v, z, f, h, mass, fr, -np.inf, np.inf)
    return out
