"""``identify_friction``: the six LuGre parameters from motion logs (paper eqs 7-9 and 12, docs/explanation/models.md#lugre-friction-eqs-79).

Stages (each on signals alone; a log's workbench metadata is never needed):

1. signals: Savitzky-Golay velocity and acceleration (centred, no lag), measured friction
   ``F_a = A (p1 - p2) - M a`` (eq. 12, F_e = 0) — :mod:`.segments`;
2. segments: steady sliding, stick-slip, end stops; the friction-velocity map of the steady ones
   gives Fc, Fs, vs, sigma2 — :mod:`.static` — jointly with a force offset per log (a pressure-
   sensor offset; symmetric map only), which is then removed from that log's forces;
3. simulation-error windows (reversals, sticks, slips, presliding swings) give sigma0, sigma1 and Fs
   (Fc, sigma2 of the map held; vs too where the map's profile likelihood leaves it free and the slow
   runs stick-slip), every window's start velocity and friction estimated with the
   measured ones as a prior (errors in variables, :mod:`.startstate`) — :mod:`.dynamic`,
   :mod:`.windowfit`; a coarse sigma0 grid first (the cost is far from quadratic across decades of
   stiffness), then fit-and-reselect of the coherent windows from two sigma1 starts, the smallest
   trimmed cost kept;
4. the steady segments are re-cut with the bristle transient known (5 g/sigma0 of travel skipped)
   and the map refitted;
5. a joint refinement of all six on the windows and the map together (each part weighted by its
   own residual RMS), with cluster-robust standard errors (:mod:`.uncertainty`; clusters are the
   logs), raised where less certain to: the map-only stderr (linearised or profile likelihood along
   vs, the larger; offsets pooled where one per log would leave < 2 degrees of freedom) combined with
   the joint-vs-map shift
   (Fc, Fs, vs, sigma2) and the cluster-robust stderr of stage 3 with the start states profiled out
   (sigma0, sigma1); plus Type B
   terms in quadrature: the sensors' calibration (all six) and the method's own systematic error
   (sigma0, sigma1).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant import LuGre, RigGeometry
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number

from ..executor import map_tasks, open_executor
from ..fitting import fit_least_squares
from ..logs.provenance import load_logs
from ..logs.reader import split_rig
from ..logs.rig_resolution import ResolvedRig, resolve_rig
from ..logs.rigfile import RigFile
from .checks import check_motion_logs
from .diagnostics import SIGMA1_SAMPLES, identifiability, offset_warnings, passivity_warning
from .dynamic import (
    MAX_WINDOWS,
    MAX_WINDOWS_PER_LOG,
    Window,
    find_windows,
    fixed_substeps,
    simulate_window,
    smoothed_span,
    takes_part,
    window_error,
    window_residual,
)
from .result import NAMES, FrictionFit
from .ringdown import RINGDOWN_MIN_SAMPLES, RINGDOWN_UNCERTAINTY, fit_ringdown, ringdown_curves, ringdown_period
from .segments import Segment, Signals, find_segments, signals_from_frame
from .startstate import WindowBatch, profiled_stderr, with_starts
from .static import MIN_MAP_DOF, StaticFit, fit_static, friction_points, static_residual
from .uncertainty import SIMULATION_RTOL, cluster_covariance, jacobian, raised_to
from .windowfit import DYNAMIC_ROUNDS, SIGMA1_STARTS, DynamicTask, coherent, joint_parameters, lugre_of, run_dynamic_task

#: a log whose smoothed position spans less than this [m] has no motion (a clamped piston)
MIN_MOTION = 2e-4
#: a log moving less than MIN_MOTION joins the windows if it clears its noise (dynamic.takes_part) and its
#: friction stays below this multiple of the map's Fs (else the piston was clamped)
PRESLIDING_FORCE = 1.2
#: bristle transient skipped at the start of a steady plateau, in units of g/sigma0 of travel
TRANSIENT_LENGTHS = 5.0
#: default relative calibration uncertainty of the sensors [-] (0.1 %: a calibrated pressure transducer's gain)
CALIBRATION = 1e-3
#: Type B (systematic) relative uncertainty of the simulation-error method itself [-], added in quadrature:
#: on synthetic truths (tests, scripts/friction_acceptance.py) sigma0 came out up to ~1 % off and sigma1
#: up to 22 % (the stiff truth, sigma2/sigma0 = 4.7 samples: +22 % in both log formats) with cluster-robust
#: stderr of 7-8 %: an error common to all logs (the start-state priors, the left-out chaotic windows, the
#: force's linear interpolation between samples), so no scatter between logs can reveal it
METHOD_UNCERTAINTY: Mapping[str, float] = MappingProxyType({"sigma0": 0.01, "sigma1": 0.15})
#: Type B relative uncertainty of vs where the windows' stick-slip fitted it (the map leaving it free) [-]:
#: the plan rehearsed on the sticky rig with seeds 3-6 gave vs -6.8, +6.9, -4.5, +3.6 % with cluster-robust
#: stderr of 0.7-1 %: the scatter between data sets, which no scatter within one shows
WINDOW_VS_UNCERTAINTY = 0.07
#: sigma0 grid [N/m] of stage 3 (seals to soft bristles)
SIGMA0_GRID = tuple(float(x) for x in np.geomspace(1e3, 3e5, 11))

Progress = Callable[[str], None]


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


def _segments(signals: Sequence[Signals], moving: Sequence[bool], skip: float | None) -> list[Segment]:
    out: list[Segment] = []
    for sig, moves in zip(signals, moving):
        if not moves:
            out.append(Segment(sig.name, "rest", float(sig.t[0]), float(sig.t[-1]), False,
                               "no motion (a clamped piston or a log at rest)"))
        else:
            out += find_segments(sig, skip_distance=skip)
    steady = [abs(s.friction_mean) for s in out if s.kind == "steady"]
    if steady:
        # F_ss(v) >= Fc everywhere and a break-away peak is near Fs: a "peak" below the lowest steady
        # friction was a creep during a transient (e.g. catching up after a reversal), not a break-away
        low = 0.9 * min(steady)
        # (signed: a peak must oppose its move)
        out = [dataclasses.replace(s, used=False, reason=f"peak {abs(s.friction_mean):.3g} N below the steady "
                                   f"friction level ({min(steady):.3g} N) or not opposing the move: not a break-away")
               if s.kind == "break-away" and s.friction_mean * math.copysign(1.0, s.v_mean) < low else s
               for s in out]
    return out


def _windows(signals: Sequence[Signals], moving: Sequence[bool], v_slow: float, max_windows: int) -> list[Window]:
    per_log = max(4, min(MAX_WINDOWS_PER_LOG, max_windows // max(1, sum(moving))))
    out: list[Window] = []
    for sig, moves in zip(signals, moving):
        if moves:
            out += find_windows(sig, v_slow=v_slow, max_windows=per_log)
    if len(out) > max_windows:
        pick = np.unique(np.linspace(0, len(out) - 1, max_windows).round().astype(int))
        out = [out[k] for k in pick]
    return out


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
    clock = time.perf_counter()
    timings: dict[str, float] = {}
    loaded, resolved = _load(logs, rig, salvage, bundle)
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
    mass = signals[0].mass
    timings["signals"] = time.perf_counter() - clock
    say(f"friction: {len(loaded)} logs, {sum(s.t.size for s in signals)} samples, M = {mass:g} kg")

    # stage 2: the friction-velocity map, transient skipped by half of each plateau until sigma0 is known
    segments = _segments(signals, moving, None)
    static = fit_static(friction_points(segments), "logs", offsets=not asymmetric)
    applied = dict(static.offsets)
    if applied:
        # a pressure offset biases the force the windows are driven by as much as the map: remove it
        # from the signals once, then every later stage sees corrected forces
        signals = [_shifted(s, applied.get(s.name, 0.0)) for s in signals]
        segments = _segments(signals, moving, None)
        static = fit_static(friction_points(segments), "logs", offsets=True)
    say(f"friction: map from {len(static.points)} steady segments: Fc {static.values['Fc']:.4g} N, "
        f"Fs {static.values['Fs']:.4g} N, vs {1e3 * static.values['vs']:.3g} mm/s, "
        f"sigma2 {static.values['sigma2']:.4g} N s/m")
    timings["static"] = time.perf_counter() - clock

    # stage 3: sigma0, sigma1 by simulation error on the slow windows; where the map cannot bound vs
    # (no steady speed near or below it) and the slow runs stick-slip, their slips fit it too. Without
    # stick-slip the windows (presliding sticks, reversals) do not locate vs: on a sticky truth logged
    # from 1.5 vs up they put it at 4.6 vs with a stderr of 13 %
    vs_from_windows = not static.vs_determined and any(s.kind == "break-away" and s.used for s in segments)
    v_slow = max(2.0 * static.values["vs"], 2e-3)
    # presliding logs join the windows where they clear their noise and their friction stays below
    # the break-away level (a clamped piston's "friction" is the clamp's force)
    in_windows = [m or (takes_part(sig.y) and float(np.quantile(np.abs(sig.friction), 0.99))
                        < PRESLIDING_FORCE * static.values["Fs"]) for m, sig in zip(moving, signals)]
    windows = _windows(signals, in_windows, v_slow, max_windows)
    if not windows:
        raise InputError("logs: no reversal, stick or slow-motion window for the dynamic parameters sigma0, sigma1: "
                         "record motion runs that reverse or stop (or presliding runs)")
    scale = 2e-5
    base = {**static.values}
    best = None
    for s0 in SIGMA0_GRID:
        trial = LuGre(s0, math.sqrt(s0 * mass), base["sigma2"], base["Fc"], base["Fs"], base["vs"])
        ns = fixed_substeps(trial, mass, signals[0].dt, 1.0)
        rms = np.sort([float(np.mean(window_error(w, trial, mass, ns) ** 2)) for w in windows])
        cost = float(np.mean(rms[: max(1, (2 * rms.size) // 3)]))   # trimmed: chaotic windows do not decide
        if best is None or cost < best[0]:
            best = (cost, trial)
    start = best[1]
    all_windows = windows
    counter = {"n": 0}
    say(f"friction: {len(all_windows)} candidate simulation windows; sigma0 grid best {start.sigma0:.4g} N/m")

    # sigma1 is weakly determined and its cost has local minima: as in FAST-LTS (Rousseeuw & Van
    # Driessen 2006) fit from several sigma1 and keep the fit whose first pass over all windows has the
    # smallest trimmed cost, a criterion that does not depend on a selection
    with open_executor(jobs, executor) as pool:
        say(f"friction: {len(SIGMA1_STARTS)} sigma1 starts, start states of {len(all_windows)} windows estimated")
        starts = [DynamicTask(tuple(all_windows), dataclasses.replace(start, sigma1=f * math.sqrt(start.sigma0 * mass)),
                              mass, signals[0].dt, DYNAMIC_ROUNDS, vary_vs=vs_from_windows)
                  for f in SIGMA1_STARTS]
        found = map_tasks(run_dynamic_task, starts, pool,
                          lambda done, total: say(f"friction: sigma1 start {done} of {total} fitted"))
        outcome = min(found, key=lambda fit: fit.trimmed)
        dyn = outcome.lugre
        say(f"friction: sigma0 {dyn.sigma0:.4g} N/m, sigma1 {dyn.sigma1:.4g} N s/m, vs {1e3 * dyn.vs:.3g} mm/s on {int(outcome.kept.sum())} "
            f"windows ({int((~outcome.kept).sum())} chaotic ones left out)")
        timings["dynamic_fit"] = time.perf_counter() - clock
    # stderr of sigma0, sigma1 with the start states profiled out, clusters = logs (a delete-one-log
    # jackknife of this fit would cost one fit per log: ~10 s each)
    kept_windows = [w for w, k in zip(all_windows, outcome.kept) if k]
    jack = profiled_stderr(WindowBatch.of(kept_windows), dyn, mass, fixed_substeps(dyn, mass, signals[0].dt),
                           outcome.starts[outcome.kept], [w.log for w in kept_windows], vary_vs=vs_from_windows)
    jack.pop("Fs", None)
    # from here on the windows start from their estimated states
    all_windows = with_starts(all_windows, outcome.starts)
    timings["dynamic"] = time.perf_counter() - clock

    # stage 4: the map again, the bristle transient now known
    skip = TRANSIENT_LENGTHS * dyn.Fs / dyn.sigma0
    first, first_segments = static, segments
    segments = _segments(signals, moving, skip)
    try:
        static = fit_static(friction_points(segments), "logs", offsets=not asymmetric)
        if len(static.points) < len(first.points) and len(static.offsets) < len(first.offsets):
            raise InputError("the skip cost the map its force offsets")
    except InputError:
        # too little left after the skip: keep pass 1
        static, segments = first, first_segments
    static_dirs = {"both": _static_record(static)}
    offsets = {log: {"N": applied.get(log, 0.0) + b, "stderr_N": static.offset_stderr.get(log, 0.0),
                     "Pa": (applied.get(log, 0.0) + b) / signals[0].area}
               for log, b in static.offsets.items()}
    if asymmetric:
        pts = static.points
        for label, sel in (("positive", pts["v"] > 0), ("negative", pts["v"] < 0)):
            part = pts[sel].copy()
            part["v"], part["friction"] = part["v"].abs(), part["friction"].abs()
            static_dirs[label] = _static_record(fit_static(part.reset_index(drop=True), f"logs ({label} direction)"))

    # stage 5: joint refinement of all six
    nsub = fixed_substeps(dyn, mass, signals[0].dt)
    windows, dropped = coherent(all_windows, dyn, mass, nsub)
    dyn_res = window_residual(windows, mass, scale, nsub)
    rms_d = max(float(np.sqrt(np.mean(dyn_res(dyn) ** 2))), 1e-12)
    rms_s = max(float(np.sqrt(np.mean(static.residual(static.values) ** 2))), 1e-9)
    points = static.points

    def joint_residual(values: dict[str, float]) -> np.ndarray:
        counter["n"] += 1
        if counter["n"] % 20 == 0:
            say(f"friction: joint fit, {counter['n']} evaluations")
        lugre = lugre_of(values)
        sv = {"Fc": lugre.Fc, "Fs": lugre.Fs, "vs": lugre.vs, "sigma2": lugre.sigma2}
        return np.concatenate([dyn_res(lugre) / rms_d, static_residual(points, sv) / rms_s])

    # Fs from the windows' break-aways (stage 3), which the start states were estimated with
    init = LuGre(dyn.sigma0, dyn.sigma1, static.values["sigma2"], static.values["Fc"],
                 max(dyn.Fs, static.values["Fc"]), dyn.vs if vs_from_windows else static.values["vs"])
    # typical magnitudes, the floors of the covariance's finite-difference steps (sigma1 and Fs - Fc may
    # end on 0): the bristle's critical damping sqrt(sigma0 M), a viscous force of Fc at 1 m/s
    floors = {"sigma0": init.sigma0, "sigma1": math.sqrt(init.sigma0 * mass), "sigma2": init.Fc / 1.0,
              "Fc": init.Fc, "Fs_excess": init.Fc, "vs": init.vs}
    joint = fit_least_squares(joint_residual, joint_parameters(init), expressions={"Fs": "Fc + Fs_excess"},
                              x_scale="jac", diff_step=1e-4, ftol=1e-7, xtol=1e-7, scales=floors,
                              resolve_rtol=SIMULATION_RTOL)
    final = lugre_of(joint.values())
    timings["joint"] = time.perf_counter() - clock
    ringdown, first_joint = None, final
    if final.sigma2 / final.sigma0 < SIGMA1_SAMPLES * windows[0].dt:
        # stiff bristles: the joint sigma1 rests on slips' break-away timing; where the data hold
        # presliding ring-downs (position steps below break-away) sigma1, and sigma0 where the ring is
        # resolved, come from those
        ringdown = fit_ringdown(all_windows, final, mass, nsub)
        if ringdown is not None:
            say(f"friction: sigma0 {ringdown.sigma0:.4g} N/m, sigma1 {ringdown.sigma1:.4g} N s/m from "
                f"{len(ringdown.windows)} presliding ring-down windows (joint fit {final.sigma0:.4g}, {final.sigma1:.4g})")
            # where the samples resolve the ring (its period >= RINGDOWN_MIN_SAMPLES) sigma0 and sigma1 are the
            # ring-downs' and the other four are refitted; else the joint sigma0 stands and sigma1 is refitted
            if ringdown_period(ringdown.sigma0, mass) >= RINGDOWN_MIN_SAMPLES * windows[0].dt:
                held = dataclasses.replace(final, sigma0=ringdown.sigma0, sigma1=ringdown.sigma1)
                joint = fit_least_squares(joint_residual, joint_parameters(held), fixed=("sigma0", "sigma1"),
                                          expressions={"Fs": "Fc + Fs_excess"}, x_scale="jac", diff_step=1e-4,
                                          ftol=1e-7, xtol=1e-7, scales=floors, resolve_rtol=SIMULATION_RTOL)
                final = lugre_of(joint.values())
            else:
                # (the joint sigma0's quarter period may pick fewer windows: then no ring-down at all)
                ringdown = fit_ringdown(ringdown.windows, final, mass, nsub, vary_sigma0=False)
                final = final if ringdown is None else dataclasses.replace(final, sigma1=ringdown.sigma1)
            timings["ringdown"] = time.perf_counter() - clock

    # uncertainty: cluster-robust covariance, clusters = windows and map points
    order = ("sigma0", "sigma1", "sigma2", "Fc", "Fs_excess", "vs")
    x = np.array([joint.values()[n] for n in order])

    def vec_residual(xv: np.ndarray) -> np.ndarray:
        return joint_residual(dict(zip(order, xv)))

    bounds = {p.name: p.bounds for p in joint_parameters(final)}
    # the joint fit's own Jacobian where it varied all six (same residual, point, steps), else computed
    jac = joint.jacobian if joint.names == order and joint.jacobian is not None else jacobian(
        vec_residual, x, np.array([floors[n] for n in order]), lower=np.array([bounds[n].lower for n in order]),
        upper=np.array([bounds[n].upper for n in order]))
    r, J = jac.residual, jac.matrix
    # clusters are logs: a log's windows and map points share its slow sensor drift (pressure offsets
    # wander over tens of seconds), so they are not independent of each other, while logs are
    clusters = _log_clusters(windows, points, len(r))
    cov_x = cluster_covariance(J, r, clusters, scale=x, fine=_unit_clusters(windows, len(r)))
    T = np.eye(6)
    T[4, 3] = 1.0     # Fs = Fc + Fs_excess
    cov = T @ cov_x @ T.T
    values = np.array([getattr(final, n) for n in NAMES])
    method = np.array([METHOD_UNCERTAINTY.get(n, 0.0) for n in NAMES])
    cov = cov + np.diag((calibration * values) ** 2 + (method * values) ** 2)
    # floor: the map's own stderr. Its scatter between segments measures the force-level errors
    # (pressure offsets, slow drift) that the windows share but cannot see within themselves; the
    # correlations are kept, the diagonal raised where the map alone is less certain
    # (the larger of the linearised stderr and the profile likelihood's, which sees a Fs-vs valley)
    # (the map's break-away peaks bound its Fs; the windows' break-aways do not replace them: on a
    # sticky truth logged only above 1.5 vs they agreed with the map's Fs 13 % low, stderr 1 %)
    floor = np.array([max(static.result[n].stderr or 0.0, static.profile_stderr.get(n, 0.0))
                      if n in ("sigma2", "Fc", "Fs", "vs") else 0.0 for n in NAMES])
    map_jack = _map_jackknife(static.points, static.offset_mode if not asymmetric else False)
    for n in ("sigma2", "Fc", "Fs", "vs"):
        # a log's points may be off the steady map (a plateau still oscillating in the Stribeck region):
        # the delete-one-log spread of the map shows it where the residual scatter does not; and the
        # windows and the map disagree where the model or the force balance is off: the joint
        # estimate's shift from the map-only one is a measured systematic error of either
        i = NAMES.index(n)
        floor[i] = math.hypot(max(floor[i], map_jack.get(n, 0.0)), getattr(final, n) - static.values[n])
    for n, se in jack.items():
        if ringdown is not None and n in ringdown.stderr:
            continue
        # the windows' cluster-robust stderr with the start states profiled out, plus the same Type B
        # terms; vs (where the windows fitted it, the map leaving it free) also the joint stage's shift
        i = NAMES.index(n)
        floor[i] = math.hypot(se, math.hypot(calibration, METHOD_UNCERTAINTY.get(n, 0.0)) * values[i])
        if n == "vs":
            floor[i] = math.hypot(floor[i], WINDOW_VS_UNCERTAINTY * values[i], final.vs - dyn.vs)
    peaks = [abs(s.friction_mean) for s in segments if s.kind == "break-away"]
    if len(peaks) > 1:
        # break-away falls with the loading rate (docs/explanation/models.md#lugre-friction-eqs-79): the peaks' spread, not their mean's
        # stderr, is how well they locate Fs
        floor[NAMES.index("Fs")] = max(floor[NAMES.index("Fs")], float(np.std(peaks)))
    if final.sigma2 / final.sigma0 < SIGMA1_SAMPLES * windows[0].dt and ringdown is None:
        # stiff bristles: sigma1 rests on the break-away timing of a few slip windows. With the windows'
        # start states estimated (stage 3) the +130-300 % bias of the measured starts is gone, but on the
        # stick-slip truth and the sticky rig sigma1 still scatters -70 ... +100 % between data sets, a
        # spread no scatter between the logs of one data set shows, so its stderr stays at least its value
        floor[NAMES.index("sigma1")] = max(floor[NAMES.index("sigma1")], final.sigma1)
    cov = raised_to(cov, floor)
    if ringdown is not None:
        # sigma1 (and sigma0 where the samples resolve the ring) fitted on the ring-downs with the others
        # held: no correlation estimated
        for n in ringdown.stderr:
            i = NAMES.index(n)
            cov[i, :] = cov[:, i] = 0.0
            cov[i, i] = ringdown.stderr[n] ** 2 + (calibration ** 2 + RINGDOWN_UNCERTAINTY[n] ** 2) * values[i] ** 2
    stderr = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(NAMES)}
    timings["covariance"] = time.perf_counter() - clock

    warnings = list(resolved.notes) + list(static.warnings) + [f"joint fit: {w}" for w in joint.warnings]
    warnings += identifiability(final, stderr, cov, static, windows, segments, ringdown is not None)
    if ringdown is not None:
        taken = "sigma0 and sigma1" if "sigma0" in ringdown.stderr else "sigma1"
        warnings.append(f"{taken} from {len(ringdown.windows)} presliding ring-down windows (the bristles are stiff: "
                        f"sigma2/sigma0 = {1e3 * final.sigma2 / final.sigma0:.2g} ms; the joint fit, whose sigma1 rests "
                        f"on the break-away timing of slips, gave sigma1 = {first_joint.sigma1:.4g} N s/m"
                        + (f" and sigma0 = {first_joint.sigma0:.4g} N/m; the ring's frequency gives sigma0)"
                           if "sigma0" in ringdown.stderr else "; the ring is too fast for the sample rate to give "
                           "sigma0: the joint one kept)"))
    if vs_from_windows:
        warnings.append(f"vs fitted to the stick-slip of the simulation windows, the map leaving it free: "
                        f"{1e3 * dyn.vs:.3g} mm/s there, {1e3 * final.vs:.3g} +- {1e3 * stderr['vs']:.2g} mm/s jointly")
    warnings += offset_warnings(offsets, final)
    passivity = passivity_warning(final)
    if passivity:
        warnings.append(passivity)
    curves = _curves(signals, windows, final, static, nsub, mass)
    if ringdown is not None:
        curves["ringdown"] = ringdown_curves(ringdown, final, first_joint, mass, nsub)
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
    record = _plain(record)
    friction = LuGre(final.sigma0, final.sigma1, final.sigma2, final.Fc, final.Fs, final.vs, stderr=stderr, fit=record)
    say(f"friction: done in {time.perf_counter() - clock:.1f} s")
    return FrictionFit(friction, NAMES, cov, tuple(segments), tuple(w.to_dict() for w in windows),
                       tuple(dict.fromkeys(warnings)), curves, static_dirs, loaded[0][2],
                       tuple(rec for *_, rec in loaded), timings, offsets)


def _map_jackknife(points: pd.DataFrame, offsets: bool | str) -> dict[str, float]:
    """Delete-one-log jackknife stderr of the map's Fc, Fs, vs, sigma2 (refits with the full fit's
    offset mode; those that fail or fit exactly, too few points, are left out); empty with fewer than
    3 refits."""
    logs = list(dict.fromkeys(str(x) for x in points["log"]))
    estimates = []
    for log in logs:
        rest = points[points["log"].astype(str) != log].reset_index(drop=True)
        try:
            fit = fit_static(rest, "logs", offsets=offsets)
        except InputError:
            continue
        if fit.result.ndata - fit.result.nvarys < MIN_MAP_DOF:
            # a refit left with almost no degrees of freedom (a map of four speeds less one) scatters by
            # its own indeterminacy, not the data's: no jackknife replicate (on a sticky truth logged at
            # four speeds such replicates put sigma2's stderr at 104 %; its error was 2 %)
            continue
        estimates.append([fit.values[n] for n in ("sigma2", "Fc", "Fs", "vs")])
    if len(estimates) < 3:
        return {}
    est = np.array(estimates)
    g = len(estimates)
    sd = np.sqrt((g - 1) / g * np.sum((est - est.mean(axis=0)) ** 2, axis=0))
    return {n: float(v) for n, v in zip(("sigma2", "Fc", "Fs", "vs"), sd)}


def _shifted(sig: Signals, offset: float) -> Signals:
    """``sig`` with a force offset [N] removed from its pneumatic force and its friction."""
    if offset == 0.0:
        return sig
    return dataclasses.replace(sig, force=sig.force - offset, friction=sig.friction - offset)


def _log_clusters(windows: Sequence[Window], points: pd.DataFrame, n: int) -> list[np.ndarray]:
    """Residual indices per log: the log's window samples, then its map points (joint residual layout)."""
    by_log: dict[str, list[np.ndarray]] = {}
    start = 0
    for w in windows:
        by_log.setdefault(w.log, []).append(np.arange(start, start + w.y.size))
        start += w.y.size
    for k, log in enumerate(points["log"]):
        by_log.setdefault(str(log), []).append(np.array([start + k]))
    out = [np.concatenate(v) for v in by_log.values()]
    assert sum(c.size for c in out) == n
    return out


def _unit_clusters(windows: Sequence[Window], n: int) -> list[np.ndarray]:
    """Residual indices per window, then per map point (joint residual layout)."""
    bounds = np.cumsum([0] + [w.y.size for w in windows])
    return [np.arange(a, b) for a, b in zip(bounds[:-1], bounds[1:])] + [np.array([k]) for k in range(bounds[-1], n)]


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


def _static_record(fit: StaticFit) -> dict[str, Any]:
    return {n: {"value": fit.values[n], "stderr": fit.result[n].stderr, "profile_stderr": fit.profile_stderr.get(n)}
            for n in ("Fc", "Fs", "vs", "sigma2")} | {"points": len(fit.points)}


def _curves(signals: Sequence[Signals], windows: Sequence[Window], lugre: LuGre, static: StaticFit,
            nsub: int, mass: float) -> dict[str, pd.DataFrame]:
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
