"""Monte Carlo validation: what the calibration's uncertainty means for the rig's precision.

N plants are drawn from the bundle's fit records — the friction section's covariance over its LuGre
parameters (paper eqs 7-9), and the valve section's block covariance over each path's branch
coefficients and openings (Perondi-Guenther) or C, b, m and openings (ISO 6358) — from
N(theta, s C), s the covariance scale. A draw outside a parameter's physical bounds (sigma0 <= 0,
Fs < Fc, an opening outside [0, 1] or not increasing with |u|, a negative flow branch, ...) is
rejected and drawn again, and the rejections are counted: never clipped. Each plant then replays
every log in closed loop with the rig's controller, whose model stays the one the ordinary replay
uses (a rig file's ``model_bundle``, a workbench log's own record, else the bundle's nominal values:
the lab's calibrated controller), the same for every draw; the predicted tracking error's median and 5-95 % band are set against the
logged one.

Sensor noise: with s > 0 each run has its own noise, the stream ``stream_seed(seed, "<log>/mc-<k>")``
(the noise is part of the draw); with s = 0 every run takes the nominal replay's noise (``seed``), so
the N runs are the nominal replay N times and agree exactly.

Every draw is made here, in the calling process, from ``stream_seed(seed, "mc-parameters")``; a
:class:`ReplayTask` carries its plant and its noise seed, so the numbers do not depend on where
the tasks run (``--jobs``, ``--executor``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from servopneu.controller import SensorNoise
from servopneu.controller.loop import stream_seed
from servopneu.controller.settings import ControllerSettings
from servopneu.plant import Bundle
from servopneu.plant.errors import BundleError, InputError
from servopneu.plant.fitrecord import FitRecord, is_record
from servopneu.plant.valve import ValveModel
from servopneu.plant.valve_record import record_parameters, valve_from_record

from .. import metrics
from . import replay as rp

#: accepted draws needed per attempt: more rejections than this many per run is an error
MAX_ATTEMPTS_PER_RUN = 1000
#: relative tolerance below zero of a covariance eigenvalue (round-off); below it: not a covariance
_PSD_RTOL = 1e-9
#: the band of the predicted distribution [%]
BAND = (5.0, 95.0)
#: stream of the parameter draws (one set of N plants for every log)
PARAMETER_STREAM = "mc-parameters"


class MonteCarloError(InputError):
    """A Monte Carlo request the bundle cannot serve (names the section or argument)."""


def check_runs(runs: Any) -> int:
    """Check the number of Monte Carlo runs.

    Parameters
    ----------
    runs : int
        N >= 0 (0: no Monte Carlo).

    Returns
    -------
    int

    Raises
    ------
    MonteCarloError
        Not a whole number, or negative.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 0:
        raise MonteCarloError(f"--monte-carlo: expected a whole number of runs >= 0, found {runs!r}")
    return int(runs)


def _factor(matrix: np.ndarray, where: str) -> np.ndarray:
    """A with A A^T = matrix (symmetric eigen-decomposition, so a singular covariance works)."""
    values, vectors = np.linalg.eigh(matrix)
    top = float(values.max()) if values.size else 0.0
    if values.size and values.min() < -_PSD_RTOL * max(top, 0.0):
        raise MonteCarloError(f"{where}: expected a positive semi-definite covariance, found an eigenvalue "
                              f"{values.min():.3g} (largest {top:.3g})")
    return vectors * np.sqrt(np.maximum(values, 0.0))   # round-off negatives are zero variance


def _record(fit: Mapping[str, Any], where: str) -> FitRecord | None:
    return FitRecord.from_dict(fit, where) if fit and is_record(fit) else None


@dataclass(frozen=True)
class _Section:
    """One section's draw: nominal vector, factor of its covariance, and how to build a model."""

    names: tuple[str, ...]
    nominal: np.ndarray
    factor: np.ndarray


def _friction_section(bundle: Bundle) -> _Section:
    fr = bundle.friction
    record = _record(fr.fit, "friction.fit")
    if record is None or record.covariance is None:
        raise MonteCarloError("bundle's friction section has no covariance (needed for --monte-carlo); "
                              "re-identify with identify friction")
    names = tuple(record.covariance["parameters"])
    matrix = np.array(record.covariance["matrix"], dtype=float).reshape(len(names), len(names))
    nominal = np.array([getattr(fr, n) for n in names])   # the section's values (a fixed parameter has no row)
    return _Section(names, nominal, _factor(matrix, "friction.fit.covariance"))


def _same_map(a: ValveModel, b: ValveModel) -> bool:
    p = np.linspace(a.atmospheric_pressure, a.supply_pressure, 41)
    u = np.linspace(*a.command_range, 81)
    pp, uu = np.meshgrid(p, u)
    scale = max(float(np.max(np.abs(b.mass_flow(c, pp, uu)))) for c in (1, 2))
    return all(np.allclose(a.mass_flow(c, pp, uu), b.mass_flow(c, pp, uu), rtol=0.0, atol=1e-9 * scale) for c in (1, 2))


def _valve_section(bundle: Bundle) -> tuple[_Section | None, FitRecord | None, str]:
    """The valve's draw, or None and why it is not drawn (no record, no covariance, a map the
    record does not rebuild)."""
    valve = bundle.valve
    record = _record(valve.fit, "valve.fit")
    if record is None or record.covariance is None:
        return None, None, "the valve section has no fit covariance (not identified from logs): held at its values"
    try:
        nominal = record_parameters(valve)
        names = tuple(record.covariance["parameters"])
        rebuilt = valve_from_record(valve)
    except (KeyError, TypeError, BundleError) as exc:
        return None, None, f"the valve record does not rebuild its map ({exc}): held at its values"
    if not _same_map(rebuilt, valve):
        return None, None, "the valve record does not rebuild its map (flows differ): held at its values"
    missing = [n for n in names if n not in nominal]
    if missing:
        return None, None, f"the valve covariance names {missing[0]!r}, not a map parameter: held at its values"
    matrix = np.array(record.covariance["matrix"], dtype=float).reshape(len(names), len(names))
    section = _Section(names, np.array([nominal[n] for n in names]), _factor(matrix, "valve.fit.covariance"))
    return section, record, "drawn"


@dataclass(frozen=True)
class PlantDraws:
    """N plants drawn from a bundle's covariance.

    Attributes
    ----------
    plants : tuple of Bundle
        The drawn plants (fit records dropped: a plant needs values only).
    rejected : int
        Draws outside a parameter's physical bounds, drawn again.
    info : dict
        JSON-ready: runs, covariance_scale, seed, parameter stream, rejected, per section whether
        and which parameters were drawn, the noise rule.
    """

    plants: tuple[Bundle, ...]
    rejected: int
    info: dict[str, Any]


def light(bundle: Bundle) -> Bundle:
    """The bundle without fit records and provenance (smaller to send to a worker; values unchanged).

    Parameters
    ----------
    bundle : Bundle

    Returns
    -------
    Bundle
        The same rig, valve and friction values; ``fit``, ``stderr`` and ``provenance`` empty.
    """
    valve = dataclasses.replace(bundle.valve, fit={}) if bundle.valve is not None else None
    friction = dataclasses.replace(bundle.friction, fit={}, stderr={}) if bundle.friction is not None else None
    return bundle.replace(valve=valve, friction=friction, provenance={})


def draw_plants(bundle: Bundle, runs: int, covariance_scale: float, seed: int) -> PlantDraws:
    """Draw ``runs`` plants from N(theta, s C) of the bundle's friction and valve fit records.

    Parameters
    ----------
    bundle : Bundle
        With valve and friction sections; the friction's fit record must carry a covariance.
    runs : int
        N >= 1.
    covariance_scale : float
        s >= 0, multiplies the covariance (0: every plant is the bundle's).
    seed : int
        Master seed; the draws are the stream ``stream_seed(seed, "mc-parameters")``.

    Returns
    -------
    PlantDraws

    Raises
    ------
    MonteCarloError
        No friction covariance (names the section and the command that makes it), a covariance
        that is not positive semi-definite, or more than ``MAX_ATTEMPTS_PER_RUN`` rejections per run.
    """
    friction = _friction_section(bundle)
    valve, record, valve_state = _valve_section(bundle)
    rng = np.random.default_rng(stream_seed(seed, PARAMETER_STREAM))
    root = np.sqrt(covariance_scale)
    base = light(bundle)
    plants: list[Bundle] = []
    rejected = 0
    # scale 0 draws nothing: every plant is the bundle itself (bit for bit, not a rebuilt map)
    if covariance_scale == 0.0:
        plants = [base] * runs
    while len(plants) < runs:
        if rejected > MAX_ATTEMPTS_PER_RUN * runs:
            raise MonteCarloError(f"--monte-carlo: {rejected} draws rejected (outside the parameters' physical "
                                  f"bounds) for {len(plants)} accepted; the covariance is too wide for a Monte Carlo "
                                  f"(try --covariance-scale below {covariance_scale:g})")
        # always draw both sections' normals, so a rejection does not shift the stream of the other
        z_f = rng.standard_normal(len(friction.names))
        z_v = rng.standard_normal(len(valve.names)) if valve is not None else None
        values = dict(zip(friction.names, friction.nominal + root * (friction.factor @ z_f)))
        try:
            fr = dataclasses.replace(base.friction, **values)
            plant = base.replace(friction=fr)
            if valve is not None and record is not None and z_v is not None:
                drawn = dict(zip(valve.names, valve.nominal + root * (valve.factor @ z_v)))
                plant = plant.replace(valve=valve_from_record(bundle.valve, drawn))
        except BundleError:
            rejected += 1
            continue
        plants.append(plant)
    info = {"runs": int(runs), "covariance_scale": float(covariance_scale), "seed": int(seed),
            "parameter_stream": PARAMETER_STREAM, "distribution": "N(value, covariance_scale * covariance)",
            "rejected": int(rejected),
            "sections": {"friction": {"drawn": True, "parameters": list(friction.names)},
                         "valve": {"drawn": valve is not None, "parameters": len(valve.names) if valve else 0,
                                   "note": valve_state}},
            "noise": ("per run: stream_seed(seed, '<log>/mc-<k>')" if covariance_scale > 0 else
                      "the nominal replay's (seed): covariance_scale 0 draws nothing")}
    return PlantDraws(tuple(plants), rejected, info)


def noise_seed(seed: int, log: str, run: int, covariance_scale: float) -> int:
    """The sensor-noise seed of Monte Carlo run ``run`` of log ``log``.

    Parameters
    ----------
    seed : int
        Master seed (the nominal replay's noise seed).
    log : str
        The log's stem.
    run : int
        k, from 0.
    covariance_scale : float
        s; with s = 0 the noise is not part of the draw.

    Returns
    -------
    int
        ``seed`` when s = 0, else the first 64 bits of ``stream_seed(seed, f"{log}/mc-{k}")``.
    """
    if covariance_scale == 0.0:
        return int(seed)
    return int(stream_seed(seed, f"{log}/mc-{run}").generate_state(1, np.uint64)[0])


@dataclass(frozen=True)
class ReplayTask:
    """One Monte Carlo run: a drawn plant replaying one log (picklable; carries its own seed).

    Attributes
    ----------
    log : str
        The log's stem.
    run : int
        k, from 0.
    plant, model : Bundle
        The drawn plant and the controller's (nominal) model.
    settings : ControllerSettings
        The rig's ``[controller]``.
    t : numpy.ndarray
        The control grid [s]; dt : float, its period [s].
    initial : (float, float, float)
        The log's first y [m], p1, p2 [Pa].
    reference : numpy.ndarray
        (4, N) y_d and derivatives [m, m/s, m/s^2, m/s^3].
    y_ref : numpy.ndarray
        The logged reference on the grid [m] (the tracking error's).
    noise : SensorNoise
        The log's sensor model.
    seed : int
        This run's noise seed (:func:`noise_seed`).
    """

    log: str
    run: int
    plant: Bundle
    model: Bundle
    settings: ControllerSettings
    t: np.ndarray
    dt: float
    initial: tuple[float, float, float]
    reference: np.ndarray
    y_ref: np.ndarray
    noise: SensorNoise
    seed: int


def replay_task(task: ReplayTask) -> tuple[float, float]:
    """Run one Monte Carlo replay (module level: pickled to processes and Dask workers).

    Parameters
    ----------
    task : ReplayTask

    Returns
    -------
    (float, float)
        RMS and max |y_meas - y_ref| over the log's window [m] (``metrics.tracking_errors``).
    """
    y0, p1, p2 = task.initial
    grid = rp.Grid(task.t, task.dt, {"y": np.array([y0]), "p1": np.array([p1]), "p2": np.array([p2])})
    sim = rp.replay(task.plant, task.model, task.settings, grid, task.reference, task.noise, task.seed)
    e = metrics.tracking_errors(task.t, sim["y_meas"].to_numpy(), task.y_ref, (float(task.t[0]), np.inf))
    return float(e.rms), float(e.max_abs)


def _distribution(values: np.ndarray) -> dict[str, float]:
    lo, mid, hi = np.percentile(values, [BAND[0], 50.0, BAND[1]])
    return {"median": float(mid), "p05": float(lo), "p95": float(hi), "min": float(values.min()),
            "max": float(values.max())}


def summarise(results: list[tuple[float, float]], logged: Mapping[str, float], info: Mapping[str, Any]) -> dict[str, Any]:
    """A log's ``monte_carlo`` object.

    Parameters
    ----------
    results : list of (rms, max_abs) [m]
        One per run, in run order.
    logged : mapping
        The logged tracking error ``rms_m``, ``max_abs_m`` [m].
    info : mapping
        :attr:`PlantDraws.info` (the draw settings).

    Returns
    -------
    dict
        ``runs``, ``draws`` (settings), ``rms_m`` and ``max_abs_m``: ``{median, p05, p95, min, max}``,
        ``logged {rms_m, max_abs_m}``, ``inside_band {rms, max_abs}`` (p05 <= logged <= p95),
        ``runs_rms_m``, ``runs_max_abs_m``.
    """
    rms = np.array([r[0] for r in results])
    mx = np.array([r[1] for r in results])
    out: dict[str, Any] = {"runs": len(results), "draws": dict(info), "band_percent": list(BAND)}
    out["rms_m"], out["max_abs_m"] = _distribution(rms), _distribution(mx)
    out["logged"] = {"rms_m": float(logged["rms_m"]), "max_abs_m": float(logged["max_abs_m"])}
    out["inside_band"] = {key: bool(out[f"{key}_m"]["p05"] <= out["logged"][f"{key}_m"] <= out[f"{key}_m"]["p95"])
                          for key in ("rms", "max_abs")}
    out["runs_rms_m"], out["runs_max_abs_m"] = rms.tolist(), mx.tolist()
    return out


def summary_line(name: str, mc: Mapping[str, Any]) -> str:
    """The printed line of a log's Monte Carlo.

    Parameters
    ----------
    name : str
        The log's stem.
    mc : mapping
        Its ``monte_carlo`` object (:func:`summarise`).

    Returns
    -------
    str
        ``<stem>: Monte Carlo N runs (covariance x s, R draws rejected): tracking RMS median .. mm,
        5-95 % .. to .. mm, logged .. mm inside|outside; max |e| median .. mm, 5-95 % .. to .. mm,
        logged .. mm inside|outside``.
    """
    d = mc["draws"]
    parts = []
    for key, label in (("rms", "tracking RMS"), ("max_abs", "max |e|")):
        dist, logged = mc[f"{key}_m"], mc["logged"][f"{key}_m"]
        parts.append(f"{label} median {1e3 * dist['median']:.3g} mm, 5-95 % {1e3 * dist['p05']:.3g} to "
                     f"{1e3 * dist['p95']:.3g} mm, logged {1e3 * logged:.3g} mm "
                     f"{'inside' if mc['inside_band'][key] else 'outside'}")
    return (f"{name}: Monte Carlo {mc['runs']} runs (covariance x{d['covariance_scale']:g}, {d['rejected']} draws "
            f"rejected): " + "; ".join(parts))


def pandas_columns(mc: Mapping[str, Any]) -> dict[str, Any]:
    """A log's Monte Carlo as :meth:`Validation.to_pandas` columns.

    Parameters
    ----------
    mc : mapping
        Its ``monte_carlo`` object.

    Returns
    -------
    dict
        ``mc_runs``, ``mc_rms_median``, ``mc_rms_p05``, ``mc_rms_p95`` [m], ``mc_rms_inside``,
        ``mc_max_median``, ``mc_max_p05``, ``mc_max_p95`` [m], ``mc_max_inside``.
    """
    out: dict[str, Any] = {"mc_runs": mc["runs"]}
    for key, short in (("rms", "rms"), ("max_abs", "max")):
        for stat in ("median", "p05", "p95"):
            out[f"mc_{short}_{stat}"] = mc[f"{key}_m"][stat]
        out[f"mc_{short}_inside"] = mc["inside_band"][key]
    return out
