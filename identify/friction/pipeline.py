"""``identify_friction``: the six LuGre parameters from motion logs (paper eqs 7-9 and 12, docs/explanation/models.md#lugre-friction-eqs-79).

Stages (each on signals alone; a log's workbench metadata is never needed), each a function:

1. signals: Savitzky-Golay velocity and acceleration (centred, no lag), measured friction
   ``F_a = A (p1 - p2) - M a`` (eq. 12, F_e = 0) — :mod:`.segments`;
2. segments: steady sliding, stick-slip, end stops; the friction-velocity map of the steady ones
   gives Fc, Fs, vs, sigma2 — :mod:`.static` — jointly with a force offset per log (a pressure-
   sensor offset; symmetric map only), which is then removed from that log's forces — :mod:`.mapstage`;
3. simulation-error windows (reversals, sticks, slips, presliding swings) give sigma0, sigma1 and Fs
   (Fc, sigma2 of the map held; vs too where the map's profile likelihood leaves it free and the slow
   runs stick-slip), every window's start velocity and friction estimated with the
   measured ones as a prior (errors in variables, :mod:`.startstate`) — :mod:`.windowstage`,
   :mod:`.dynamic`, :mod:`.windowfit`; a coarse sigma0 grid first (the cost is far from quadratic
   across decades of stiffness), then fit-and-reselect of the coherent windows from two sigma1 starts,
   the smallest trimmed cost kept;
4. the steady segments are re-cut with the bristle transient known (5 g/sigma0 of travel skipped)
   and the map refitted — :mod:`.mapstage`;
5. a joint refinement of all six on the windows and the map together (each part weighted by its
   own residual RMS) — :mod:`.jointstage`; on stiff bristles sigma1 (and sigma0 where the sample rate
   resolves the ring) from presliding ring-downs — :mod:`.ringdown`;
6. the covariance: cluster-robust (clusters are the logs, :mod:`.uncertainty`), raised where other
   evidence shows the data know less and with Type B terms in quadrature, by the uncertainty policy
   :mod:`.uncertainty_policy`, which names every threshold, floor and Type B term and its origin;
7. warnings, the fit record and the :class:`~.result.FrictionFit`.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant import LuGre, RigGeometry
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number

from ..logs.provenance import load_logs
from ..logs.reader import split_rig
from ..logs.rig_resolution import ResolvedRig, resolve_rig
from ..logs.rigfile import RigFile
from .checks import check_motion_logs
from .diagnostics import identifiability, offset_warnings, passivity_warning
from .dynamic import MAX_WINDOWS, Window, simulate_window, smoothed_span
from .jointstage import POSITION_SCALE, JointFit, error_sources, fit_joint, fit_ringdowns
from .mapstage import FinalMap, fit_final_map, fit_first_map
from .result import NAMES, FrictionFit
from .ringdown import ringdown_curves
from .segments import Signals, signals_from_frame
from .static import StaticFit, static_residual
from .uncertainty_policy import CALIBRATION, METHOD_UNCERTAINTY, friction_covariance
from .windowstage import Candidates, WindowFit, fit_start_states, select_windows, sigma0_start, window_fit

#: a log whose smoothed position spans less than this [m] has no motion (a clamped piston)
MIN_MOTION = 2e-4

Progress = Callable[[str], None]
Loaded = list[tuple[str, pd.DataFrame, RigGeometry, dict[str, Any]]]


def _quiet(_: str) -> None:
    pass


def _load(logs: Sequence[Any], rig: Any, salvage: bool, bundle: Any
          ) -> tuple[list[tuple[str, pd.DataFrame, RigGeometry, dict[str, Any]]], ResolvedRig]:
    """(name, frame, geometry, log record) per log, and the resolved rig (one for all logs); paths are read
    with :func:`~servopneu.identify.logs.provenance.load_logs`."""
    rigfile, geometry = split_rig(rig)
    read = [(e.name, e.frame, e.record) for e in load_logs(logs, rigfile, salvage=salvage, what="motion logs")]
    resolved = resolve_rig(geometry if geometry is not None else rigfile, [frame for _, frame, _ in read], bundle,
                           purpose="identify friction (F_a = A (p1 - p2) - M y'', eq. 12, and the bundle's rig)")
    return [(name, frame, resolved.geometry, record) for name, frame, record in read], resolved


def _conditions(resolved: ResolvedRig) -> dict[str, Any]:
    """The operating point the friction logs were recorded at (seal friction depends on the pressures)."""
    g = resolved.geometry
    return {"supply_pressure": g.supply_pressure, "supply_pressure_source": resolved.sources["supply_pressure"],
            "temperature": g.temperature, "temperature_source": resolved.sources["temperature"]}


def identify_friction(logs: Sequence[Any] | Any, rig: RigGeometry | RigFile | str | os.PathLike[str] | None = None,
                      *, asymmetric: bool = False, max_windows: int = MAX_WINDOWS,
                      calibration: float = CALIBRATION, salvage: bool = False,
                      progress: Progress | None = None, jobs: int | None = 1,
                      executor: str | Executor | None = None, bundle: Any = None) -> FrictionFit:
    """Identify the six LuGre parameters (sigma0, sigma1, sigma2, Fc, Fs, vs) from motion logs.

    Parameters
    ----------
    logs : log paths (MCAP files or ROS 2 bag folders, read with :func:`servopneu.identify.read_logs`)
        or frames with columns t [s], y [m], p1, p2 [Pa absolute]; constant-velocity runs at several
        speeds, presliding and stick-slip data help (module docstring)
    rig : the rig's geometry (RigGeometry), or a rig file (path or RigFile) — needed for logs that do not
        carry their rig; resolved with the logs and ``bundle`` by
        :func:`~servopneu.identify.logs.rig_resolution.resolve_rig` (``moving_mass`` and the geometry must be
        given: nothing is filled in)
    asymmetric : also fit the friction-velocity map per direction (reported in ``static`` and the fit
        record; the bundle's LuGre model is symmetric and takes the joint fit of both directions).
        Without it, a constant force offset per log (a pressure-sensor offset, A dp) is estimated with
        the symmetric map from the two directions of each log, removed from the forces and reported
        (``FrictionFit.offsets``); with it, none is: a per-direction map absorbs an offset as asymmetry
    max_windows : at most this many simulation-error windows in all (cost grows linearly)
    calibration : relative calibration uncertainty of the sensors (pressure and position gain) [-], added
        in quadrature to every relative stderr: the data cannot average it away
    salvage : use the readable part of damaged logs (see :func:`servopneu.identify.read_log`)
    progress : called with one line per stage and per fit iteration block (the CLI prints them)
    jobs, executor : where the two sigma1 starts run (independent fits):
        ``jobs`` local processes, or ``executor`` (``"dask://HOST:PORT"`` or an Executor); see
        :func:`servopneu.identify.executor.open_executor`. The results do not depend on it
    bundle : the bundle the friction section is to be written into (``-o``; a Bundle or a path, None or a
        path that does not exist yet for none): its rig gives the supply where neither the logs nor the rig
        file do (the supply the valve logs measured), and a rig file that contradicts it fails here, before
        the fit

    Returns
    -------
    FrictionFit

    Raises
    ------
    InputError : an unreadable log, no rig geometry, a missing or implausible moving mass, logs without
        motion (e.g. a clamped-piston valve log), too few steady segments for the map, no data for the
        dynamic parameters, a wiring or unit mistake the data show (checks.py: a force against the motion).
    """
    say = progress or _quiet
    check_number("calibration", calibration, "-", lower=0.0, upper=0.5)
    if isinstance(max_windows, bool) or not isinstance(max_windows, int) or max_windows < 1:
        raise InputError(f"max_windows: expected a positive integer, found {max_windows!r}")
    clock, timings = time.perf_counter(), {}

    def lap(stage: str) -> None:
        timings[stage] = time.perf_counter() - clock

    loaded, resolved = _load(logs, rig, salvage, bundle)
    signals, moving = _signals(loaded, say)
    mass, dt = signals[0].mass, signals[0].dt
    lap("signals")
    first = fit_first_map(signals, moving, asymmetric, say)
    lap("static")
    candidates = select_windows(first, moving, max_windows)
    start = sigma0_start(candidates.windows, first.static.values, mass, dt)
    say(f"friction: {len(candidates.windows)} candidate simulation windows; sigma0 grid best {start.sigma0:.4g} N/m")
    outcome = fit_start_states(candidates, start, mass, dt, jobs, executor, say)
    lap("dynamic_fit")
    windows = window_fit(candidates, outcome, mass, dt)
    lap("dynamic")
    final_map = fit_final_map(first, moving, windows.lugre, asymmetric)
    joint = fit_joint(windows, final_map, mass, dt, candidates.vs_from_windows, say)
    lap("joint")
    joint = fit_ringdowns(joint, windows, mass, say)
    if joint.ringdown_tried:
        lap("ringdown")
    cov, stderr, map_jack = _uncertainty(joint, windows, final_map, asymmetric, calibration)
    lap("covariance")
    warnings = _warnings(resolved, candidates, windows, final_map, joint, stderr, cov)
    record = _record(loaded, resolved, candidates, windows, final_map, joint, cov, stderr, warnings, map_jack,
                     asymmetric, calibration)
    fit = _result(loaded, final_map, joint, cov, stderr, warnings, record, mass, timings)
    say(f"friction: done in {time.perf_counter() - clock:.1f} s")
    return fit


def _signals(loaded: Loaded, say: Progress) -> tuple[list[Signals], list[bool]]:
    """Stage 1: the logs' signals (:func:`.segments.signals_from_frame`), checked, and whether each moves.

    Parameters
    ----------
    loaded : :func:`_load`'s (name, frame, geometry, log record) per log
    say : progress, one line

    Returns
    -------
    (list of Signals, list of bool) : per log, its signals and whether its smoothed position spans more
        than MIN_MOTION

    Raises
    ------
    InputError : a wiring or unit mistake (:func:`.checks.check_motion_logs`), no log that moves, logs of
        different moving masses
    """
    signals = [signals_from_frame(frame, geo, name) for name, frame, geo, _ in loaded]
    check_motion_logs(loaded, signals)
    spans = [smoothed_span(s.y) for s in signals]
    if not any(span > MIN_MOTION for span in spans):
        raise InputError(f"{loaded[0][0]}: no motion: the piston moves at most {1e3 * max(spans):.3g} mm in "
                         f"{'any of the ' + str(len(loaded)) + ' logs' if len(loaded) > 1 else 'the log'}; friction "
                         f"needs motion logs (constant-velocity runs), not clamped-piston or resting logs")
    moving = [span > MIN_MOTION for span in spans]
    masses = {s.mass for s in signals}
    if len(masses) > 1:
        raise InputError(f"logs: expected one rig, found moving masses {sorted(masses)} kg")
    say(f"friction: {len(loaded)} logs, {sum(s.t.size for s in signals)} samples, M = {signals[0].mass:g} kg")
    return signals, moving


def _uncertainty(joint: JointFit, windows: WindowFit, final_map: FinalMap, asymmetric: bool, calibration: float
                 ) -> tuple[np.ndarray, dict[str, float], dict[str, float]]:
    """Stage 6: the covariance by the uncertainty policy (:func:`.uncertainty_policy.friction_covariance`).

    Parameters
    ----------
    joint : stage 5 with its ring-downs; windows : stage 3; final_map : stage 4
    asymmetric : the map was fitted without offsets; calibration : relative calibration uncertainty [-]

    Returns
    -------
    (numpy.ndarray, dict, dict) : the (6, 6) covariance in NAMES order, the stderr by name, and the map's
        delete-one-log jackknife stderr (recorded)
    """
    sources, map_jack = error_sources(joint, windows, final_map, asymmetric)
    cov = friction_covariance(sources, joint.lugre, calibration)
    stderr = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(NAMES)}
    return cov, stderr, map_jack


def _warnings(resolved: ResolvedRig, candidates: Candidates, windows: WindowFit, final_map: FinalMap,
              joint: JointFit, stderr: dict[str, float], cov: np.ndarray) -> list[str]:
    """Stage 7a: what the fit says about itself, one line each.

    Parameters
    ----------
    resolved : the rig resolution (its notes); candidates, windows : stage 3; final_map : stage 4
    joint : stage 5 with its ring-downs; stderr, cov : stage 6

    Returns
    -------
    list of str : the rig's notes, the map's and the joint fit's warnings, identifiability
        (:func:`.diagnostics.identifiability`), where sigma1 (sigma0) and vs came from, large force offsets,
        passivity; possibly repeated
    """
    static, final, ringdown, first_joint = final_map.static, joint.lugre, joint.ringdown, joint.first
    warnings = list(resolved.notes) + list(static.warnings) + [f"joint fit: {w}" for w in joint.fit.warnings]
    warnings += identifiability(final, stderr, cov, static, joint.windows, final_map.segments, ringdown is not None)
    if ringdown is not None:
        taken = "sigma0 and sigma1" if "sigma0" in ringdown.stderr else "sigma1"
        warnings.append(f"{taken} from {len(ringdown.windows)} presliding ring-down windows (the bristles are stiff: "
                        f"sigma2/sigma0 = {1e3 * final.sigma2 / final.sigma0:.2g} ms; the joint fit, whose sigma1 rests "
                        f"on the break-away timing of slips, gave sigma1 = {first_joint.sigma1:.4g} N s/m"
                        + (f" and sigma0 = {first_joint.sigma0:.4g} N/m; the ring's frequency gives sigma0)"
                           if "sigma0" in ringdown.stderr else "; the ring is too fast for the sample rate to give "
                           "sigma0: the joint one kept)"))
    if candidates.vs_from_windows:
        warnings.append(f"vs fitted to the stick-slip of the simulation windows, the map leaving it free: "
                        f"{1e3 * windows.lugre.vs:.3g} mm/s there, {1e3 * final.vs:.3g} +- {1e3 * stderr['vs']:.2g} mm/s jointly")
    warnings += offset_warnings(final_map.offsets, final)
    passivity = passivity_warning(final)
    if passivity:
        warnings.append(passivity)
    return warnings


def _record(loaded: Loaded, resolved: ResolvedRig, candidates: Candidates, window_fit: WindowFit,
            final_map: FinalMap, joint_fit: JointFit, cov: np.ndarray, stderr: dict[str, float],
            warnings: Sequence[str], map_jack: dict[str, float], asymmetric: bool, calibration: float
            ) -> dict[str, Any]:
    """Stage 7b: the bundle's fit record of the friction section (JSON-ready).

    Parameters
    ----------
    loaded, resolved : :func:`_load`'s; candidates, window_fit : stage 3; final_map : stage 4
    joint_fit : stage 5 with its ring-downs; cov, stderr : stage 6; warnings : stage 7a
    map_jack : the map's jackknife stderr; asymmetric, calibration : as given to :func:`identify_friction`

    Returns
    -------
    dict : the joint fit's record (:meth:`~servopneu.identify.fitting.FitResult.to_record`) with the logs and
        their segments used, the settings and intermediate results, parameters with stderr, the covariance
        and the warnings
    """
    joint, segments, windows, ringdown = joint_fit.fit, final_map.segments, joint_fit.windows, joint_fit.ringdown
    jack, offsets, static_dirs, first_joint = window_fit.stderr, final_map.offsets, final_map.directions, joint_fit.first
    dropped, v_slow, skip, scale = joint_fit.dropped, candidates.v_slow, final_map.skip, POSITION_SCALE
    rms_d, rms_s, final = joint_fit.residual.rms_windows, joint_fit.residual.rms_map, joint_fit.lugre
    record = joint.to_record(
        method="LuGre: steady-state map + simulation error of the mechanics (eq. 12) on short windows, joint "
               "least squares (lmfit least_squares); stderr cluster-robust over windows and map points",
        residual_unit="1", data=[{**rec, "segments": [s.to_dict() for s in segments if s.log == name and s.used]}
                                 for name, _, _, rec in loaded],
        settings={"conditions": _conditions(resolved), "asymmetric": bool(asymmetric), "calibration": calibration, "method_uncertainty": dict(METHOD_UNCERTAINTY),
                  "windows_left_out": dropped, "jackknife_stderr": {**jack, **map_jack}, "force_offsets": offsets, "window_s": windows[0].y.size * windows[0].dt,
                  "windows": len(windows), "v_slow": v_slow, "transient_skip_m": skip,
                  "weights": {"dynamic_rms_m": rms_d * scale, "static_rms_N": rms_s},
                  "ringdown": {**ringdown.to_record(), "joint_sigma0": first_joint.sigma0,
                               "joint_sigma1": first_joint.sigma1} if ringdown is not None else None,
                  "static": static_dirs, "lmfit_stderr": {p.name: p.stderr for p in joint.parameters}})
    record["parameters"] = {n: {"value": getattr(final, n), "stderr": stderr[n], "unit": _unit(n)} for n in NAMES}
    record["covariance"] = {"parameters": list(NAMES), "matrix": [[float(v) for v in row] for row in cov]}
    record["warnings"] = list(dict.fromkeys(warnings))
    return _plain(record)


def _result(loaded: Loaded, final_map: FinalMap, joint: JointFit, cov: np.ndarray, stderr: dict[str, float],
            warnings: Sequence[str], record: dict[str, Any], mass: float, timings: dict[str, float]) -> FrictionFit:
    """Stage 7c: the :class:`~.result.FrictionFit` with its curves.

    Parameters
    ----------
    loaded : :func:`_load`'s; final_map : stage 4; joint : stage 5 with its ring-downs
    cov, stderr : stage 6; warnings : stage 7a; record : stage 7b
    mass : moving mass [kg]; timings : seconds since the start at the end of each stage

    Returns
    -------
    FrictionFit : the identified LuGre (with its stderr and fit record), the covariance, the segments and
        windows used, the warnings (each once), the curves (:func:`_curves`, and the ring-downs' where
        sigma1 came from them), the map's records, the offsets
    """
    final = joint.lugre
    friction = LuGre(final.sigma0, final.sigma1, final.sigma2, final.Fc, final.Fs, final.vs, stderr=stderr, fit=record)
    curves = _curves(joint.windows, final, final_map.static, joint.nsub, mass)
    if joint.ringdown is not None:
        curves["ringdown"] = ringdown_curves(joint.ringdown, final, joint.first, mass, joint.nsub)
    return FrictionFit(friction, NAMES, cov, tuple(final_map.segments), tuple(w.to_dict() for w in joint.windows),
                       tuple(dict.fromkeys(warnings)), curves, final_map.directions, loaded[0][2],
                       tuple(rec for *_, rec in loaded), timings, final_map.offsets)


def _plain(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars to Python numbers, tuples to lists."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _unit(name: str) -> str:
    return {"sigma0": "N/m", "sigma1": "N s/m", "sigma2": "N s/m", "Fc": "N", "Fs": "N", "vs": "m/s"}[name]


def _curves(windows: Sequence[Window], lugre: LuGre, static: StaticFit, nsub: int, mass: float
            ) -> dict[str, pd.DataFrame]:
    """The fit's curves (:attr:`.result.FrictionFit.curves`): the map's points and fit, and every window
    simulated against its measurement."""
    pts = static.points.copy()
    vmax = float(np.abs(pts["v"]).max()) if len(pts) else 0.5
    v = np.concatenate([-np.geomspace(vmax * 1.2, 1e-4, 200), np.geomspace(1e-4, vmax * 1.2, 200)])
    fit_map = pd.DataFrame({"v": v, "friction": lugre.steady_state(v),
                            "friction_static": static_residual(pd.DataFrame({"v": v, "friction": 0.0}),
                                                               static.values)})
    rows = []
    for k, w in enumerate(windows):
        sim = simulate_window(w, lugre, mass, nsub=nsub, with_friction=True)
        shift = float(np.mean(w.y - sim[:, 0]))     # the start position, eliminated as in the fit
        rows.append(pd.DataFrame({"log": w.log, "window": k, "kind": w.kind,
                                  "t": w.t0 + np.arange(w.y.size) * w.dt, "y_measured": w.y,
                                  "y_simulated": sim[:, 0] + shift, "friction_measured": w.friction,
                                  "friction_simulated": sim[:, 1]}))
    dynamic = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["log", "window", "kind", "t", "y_measured", "y_simulated", "friction_measured",
                 "friction_simulated"])
    return {"map_points": pts, "map_fit": fit_map, "dynamic": dynamic}
