"""``validate_bundle``: does a bundle, driving the rig's cascade controller on the simulator,
reproduce the logged closed-loop runs, and what would friction compensation buy on this rig?

Per log: the reference rebuilt from ``y_ref`` (:mod:`.reference`), the closed-loop replay from
the log's first state with a sensor model estimated from the log, the same replay with friction
compensation toggled (the counterfactual), and the open-loop k-step-ahead prediction from logged
states (:mod:`.replay`). Metrics come from :mod:`servopneu.identify.metrics`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from servopneu.controller.settings import ControllerSettings
from servopneu.plant import Bundle
from servopneu.plant.json_values import json_ready
from servopneu.plant.parameters import check_number

from .. import metrics
from ..executor import check_jobs, dask_address, map_tasks, open_executor
from ..logs.provenance import log_record
from ..logs.reader import as_rig_file, read_log
from ..logs.rig_resolution import resolve_rig
from ..logs.rigfile import REQUIRED_SIGNALS, RigFile, load_rig_file
from . import montecarlo as mc
from . import replay as rp
from . import verdict as vd
from .errors import ValidationError
from .reference import fit_reference, white_noise_std

#: shortest log that is validated [s]
MIN_DURATION = 1.0
#: what validation needs a bundle section for (completes "needed to ...")
PURPOSE = "validate the bundle (closed-loop replay of the logs)"
CSV_COLUMNS = ("t", "y_ref", "y_log", "y_sim", "p1_log", "p1_sim", "p2_log", "p2_sim", "u_log", "u_sim")


@dataclass(frozen=True)
class Skipped:
    """A log that could not be validated.

    Attributes
    ----------
    path : str
        The log as given.
    reason : str
        One line: why (no reference, open-loop only, too short).
    """

    path: str
    reason: str


@dataclass(frozen=True)
class LogValidation:
    """One validated log.

    Attributes
    ----------
    path : str
        The log as given.
    name : str
        Its stem (the CSV's name).
    metrics : dict
        JSON-ready metrics (layout in :meth:`Validation.to_dict`).
    series : pandas.DataFrame
        The CSV columns (:data:`CSV_COLUMNS`, SI) on the control grid.
    acf : dict
        Signal -> (lags [samples], acf [1], band99 [1]) of the residual log - sim.
    open_loop : dict
        :func:`~.replay.k_step_ahead`'s result.
    counterfactual : pandas.DataFrame
        The replay with friction compensation toggled (columns of ``closed_loop``).
    warnings : tuple of str
        What is doubtful about this log's validation.
    model : Bundle, optional
        The controller's model of the rig in the replay.
    """

    path: str
    name: str
    metrics: dict[str, Any]
    series: pd.DataFrame
    acf: dict[str, tuple[np.ndarray, np.ndarray, float]]
    open_loop: dict[str, Any]
    counterfactual: pd.DataFrame
    warnings: tuple[str, ...] = ()
    model: Bundle | None = None


@dataclass(frozen=True)
class Validation:
    """The verdict on a bundle: per-log metrics, logs skipped with the reason, warnings.

    Attributes
    ----------
    bundle : Bundle
        The bundle validated.
    bundle_source : str
        Where it came from (path or ``"object"``).
    logs : tuple of LogValidation
    skipped : tuple of Skipped
    warnings : tuple of str
        Every warning (the logs' and the bundle's), one line each.
    settings : dict
        seed, horizon, spacing, max_lag; ``monte_carlo`` (the draw settings) when one ran.
    """

    bundle: Bundle
    bundle_source: str
    logs: tuple[LogValidation, ...]
    skipped: tuple[Skipped, ...]
    warnings: tuple[str, ...]
    settings: dict[str, Any] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        """One row per validated log (index: log stem), the headline metrics as columns.

        Returns
        -------
        pandas.DataFrame
            Columns: path, verdict (reproduced, not reproduced, inconclusive: :mod:`.verdict`),
            reference, friction_compensation, duration [s], tracking_rms_log,
            tracking_rms_sim [m], tracking_rms_ratio [1], tracking_max_log, tracking_max_sim [m],
            fit_y, fit_p1, fit_p2, fit_u [%], rms_y [m], rms_p1, rms_p2 [Pa], rms_u [V],
            kstep_fit_y, kstep_fit_p1, kstep_fit_p2 [%], kstep_rms_y [m], kstep_rms_p1,
            kstep_rms_p2 [Pa], whiteness_y, whiteness_p1, whiteness_p2 (closed-loop residual:
            fraction of lags outside the 99 % band), kstep_whiteness_y, _p1, _p2 (the same for the
            k-step windows' end errors, one per window), rms_with_compensation, rms_without_compensation [m],
            compensation_benefit [1] (without / with); with a Monte Carlo also mc_runs, mc_rms_median,
            mc_rms_p05, mc_rms_p95 [m], mc_rms_inside [bool], mc_max_median, mc_max_p05, mc_max_p95 [m],
            mc_max_inside [bool].
        """
        rows = []
        for log in self.logs:
            m = log.metrics
            row = {"log": log.name, "path": log.path, "verdict": m["verdict"]["status"], "reference": m["reference"]["name"],
                   "friction_compensation": m["controller"]["settings"]["friction_compensation"],
                   "duration": m["duration_s"],
                   "tracking_rms_log": m["tracking"]["logged"]["rms_m"],
                   "tracking_rms_sim": m["tracking"]["simulated"]["rms_m"],
                   "tracking_rms_ratio": m["tracking"]["rms_ratio"],
                   "tracking_max_log": m["tracking"]["logged"]["max_abs_m"],
                   "tracking_max_sim": m["tracking"]["simulated"]["max_abs_m"]}
            for s in rp.SIGNALS:
                row[f"fit_{s}"] = m["signals"][s]["fit_percent"]
            for s in rp.SIGNALS:
                row[f"rms_{s}"] = m["signals"][s]["rms_error"]
            for s in ("y", "p1", "p2"):
                row[f"kstep_fit_{s}"] = m["open_loop"]["signals"][s]["fit_percent"]
            for s in ("y", "p1", "p2"):
                row[f"kstep_rms_{s}"] = m["open_loop"]["signals"][s]["rms_end"]
            for s in ("y", "p1", "p2"):
                row[f"whiteness_{s}"] = m["signals"][s]["whiteness"]["fraction_outside"]
            for s in ("y", "p1", "p2"):
                white = m["open_loop"]["signals"][s]["whiteness"]
                row[f"kstep_whiteness_{s}"] = white["fraction_outside"] if white else float("nan")
            cf = m["counterfactual"]
            row.update({"rms_with_compensation": cf["rms_with_compensation_m"],
                        "rms_without_compensation": cf["rms_without_compensation_m"],
                        "compensation_benefit": cf["benefit"]})
            if "monte_carlo" in m:
                row.update(mc.pandas_columns(m["monte_carlo"]))
            rows.append(row)
        return pd.DataFrame(rows).set_index("log") if rows else pd.DataFrame()

    def to_dict(self) -> dict[str, Any]:
        """The ``metrics.json`` document (``format`` ``servopneu.validate/1``).

        Returns
        -------
        dict
            ``format``, ``bundle`` (source, sections, provenance), ``settings``, ``logs`` (one
            object per validated log: path, name, duration_s, dt_s, reference, controller,
            sensors, tracking, signals, holds, open_loop (``signals.y.displacement_fit_percent``: the
            distance moved in each window, predicted against logged), counterfactual, alternatives (replays with one
            change: [{replay, tracking_rms_m}]), noise (position_m, pressure_pa, command_v,
            command_replayed_v), verdict ({status, measures, reasons}: :func:`.verdict.judge`), warnings; ``monte_carlo``
            with a Monte Carlo, :func:`.montecarlo.summarise`),
            ``skipped`` ([{path, reason}]), ``warnings``; JSON values only
            (:func:`~servopneu.plant.json_values.json_ready`: a number not computed is None).
        """
        return json_ready({
            "format": "servopneu.validate/1",
            "bundle": {"source": self.bundle_source, "provenance": dict(self.bundle.provenance),
                       "valve_model": self.bundle.valve.to_dict().get("model") if self.bundle.valve else None},
            "settings": dict(self.settings),
            "logs": [dict(log.metrics, warnings=list(log.warnings)) for log in self.logs],
            "skipped": [{"path": s.path, "reason": s.reason} for s in self.skipped],
            "warnings": list(self.warnings)}, "metrics")

    def summary(self) -> str:
        """What the command prints (:meth:`summary_lines`, joined by newlines).

        Returns
        -------
        str
        """
        return "\n".join(self.summary_lines())

    def write(self, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``report.html``, ``metrics.json`` and one CSV per log into ``out_dir``
        (:func:`~.report.write_outputs`).

        Parameters
        ----------
        out_dir : the folder (created if needed)

        Returns
        -------
        dict
            ``report``, ``metrics`` and each log's stem -> the path written.
        """
        from .report import write_outputs

        return write_outputs(self, out_dir)

    def summary_lines(self) -> list[str]:
        """What the command prints: one line per log, then the skipped logs and the warnings.

        Returns
        -------
        list of str
            ``<stem>: tracking RMS logged .. mm, simulated .. mm (+x %); fit y .. %, p1 .. %, p2 .. %;
            compensation predicted .. mm vs .. mm without`` (with a Monte Carlo, a second line per log:
            :func:`.montecarlo.summary_line`), its verdict (:func:`.verdict.summary_line`), then
            ``<path>: not validated: <reason>``
            and ``warning: <line>``.
        """
        lines = []
        for log in self.logs:
            m = log.metrics
            tr, sig, cf = m["tracking"], m["signals"], m["counterfactual"]
            lines.append(f"{log.name}: tracking RMS logged {1e3 * tr['logged']['rms_m']:.3g} mm, simulated "
                         f"{1e3 * tr['simulated']['rms_m']:.3g} mm ({100 * (tr['rms_ratio'] - 1):+.0f} %); fit y "
                         f"{sig['y']['fit_percent']:.1f} %, p1 {sig['p1']['fit_percent']:.1f} %, p2 "
                         f"{sig['p2']['fit_percent']:.1f} %; compensation predicted "
                         f"{1e3 * cf['rms_with_compensation_m']:.3g} mm vs {1e3 * cf['rms_without_compensation_m']:.3g} mm "
                         f"without")
            if "monte_carlo" in m:
                lines.append(mc.summary_line(log.name, m["monte_carlo"]))
            lines.append(vd.summary_line(log.name, m["verdict"]))
        lines += [f"{s.path}: not validated: {s.reason}" for s in self.skipped]
        lines += [f"warning: {w}" for w in self.warnings]
        return lines


def _load_bundle(bundle: Bundle | str | os.PathLike[str]) -> tuple[Bundle, str]:
    if isinstance(bundle, Bundle):
        source = str(bundle.provenance.get("source") or "object")
    elif isinstance(bundle, (str, os.PathLike)):
        source, bundle = str(bundle), Bundle.load(bundle)
    else:
        raise ValidationError(f"bundle: expected a Bundle or the path of a bundle file, found {type(bundle).__name__}")
    bundle.require("valve", PURPOSE)
    bundle.require("friction", PURPOSE)
    return bundle, source


def _rig_for(path: Path, rig: RigFile | None) -> RigFile | None:
    """The rig file given, or the data set's ``<stem>.rig.toml`` beside the log (ROS 2 data sets)."""
    if rig is not None:
        return rig
    beside = path.with_suffix(".rig.toml")
    return load_rig_file(beside) if beside.is_file() else None


def _controller(frame: pd.DataFrame, rigfile: RigFile | None, bundle: Bundle, where: str,
                warns: list[str]) -> tuple[ControllerSettings, Bundle, dict[str, Any]]:
    """The controller that ran: the rig file's [controller] (and its model_bundle), else the
    workbench log's embedded record, else the defaults (with a warning)."""
    experiment = frame.attrs.get("experiment") or {}
    if rigfile is not None and rigfile.controller is not None:
        settings, source = rigfile.controller, f"rig file {rigfile.path}"
    elif isinstance(experiment.get("controller"), dict):
        settings, source = ControllerSettings.from_dict(experiment["controller"], f"{where}: controller record"), "log"
    else:
        settings, source = ControllerSettings(), "defaults"
        warns.append(f"{where}: no [controller] in a rig file or the log: replayed with the default (paper's) gains")
    if settings.model_bundle is not None:
        base = rigfile.path.parent if rigfile is not None and rigfile.path is not None else Path(".")
        model_path = base / settings.model_bundle
        model, model_source = Bundle.load(model_path), str(model_path)
    elif source == "log" and isinstance(experiment.get("controller_model"), dict):
        model, model_source = Bundle.from_dict(experiment["controller_model"], f"{where}: controller_model"), "log"
    else:
        model, model_source = bundle, "bundle under validation"
    model.require("valve", f"replay the controller of {where} (its model_bundle)")
    model.require("friction", f"replay the controller of {where} (its model_bundle)")
    return settings, model, {"settings": settings.to_dict(), "source": source, "model": model_source}


def _differs(model: Bundle, bundle: Bundle) -> bool:
    """Whether the controller's model is another parameter set than the bundle (provenance aside)."""
    if model is bundle:
        return False
    a, b = model.to_dict(), bundle.to_dict()
    a.pop("provenance", None)
    b.pop("provenance", None)
    return a != b


def _command_map(u_log: np.ndarray, u_sim: np.ndarray) -> dict[str, float | None]:
    """The straight line u_log ~ scale u_sim + offset [1, V] (least squares) and the fit % of the logged
    command after it: a command logged with another sign, scale or null than the rig file maps."""
    if np.ptp(u_sim) == 0.0:
        return {"scale": None, "offset": None, "fit_percent": None}
    scale, offset = np.polyfit(u_sim, u_log, 1)
    return {"scale": float(scale), "offset": float(offset), "fit_percent": _fit(u_log, scale * u_sim + offset)}


def _track(t: np.ndarray, y: np.ndarray, y_ref: np.ndarray) -> dict[str, float]:
    e = metrics.tracking_errors(t, y, y_ref, (float(t[0]), np.inf))
    return {"rms_m": e.rms, "max_abs_m": e.max_abs, "mean_m": e.mean, "window_s": [e.window[0], None]}


def _fit(measured: np.ndarray, predicted: np.ndarray) -> float | None:
    try:
        return metrics.fit_percent(measured, predicted)
    except metrics.MetricsError:    # a constant signal (e.g. u held) has no fit %
        return None


def _validate_one(path: Path, shown: str, frame: pd.DataFrame, bundle: Bundle, rigfile: RigFile | None,
                  seed: int, horizon: float, spacing: float, max_lag: int,
                  replays: list[dict[str, Any]] | None = None) -> LogValidation | Skipped:
    """One log's validation; a validated log's replay inputs are appended to ``replays`` (Monte Carlo)."""
    where = f"log {shown}"
    warns: list[str] = []
    if "y_ref" not in frame:
        why = frame.attrs.get("absent", {}).get("y_ref", "the log maps no y_ref signal")
        return Skipped(shown, f"no reference y_ref ({why}): an open-loop log cannot be replayed in closed loop")
    duration = float(frame["t"].iloc[-1] - frame["t"].iloc[0])
    if duration < MIN_DURATION:
        return Skipped(shown, f"too short: {duration:.3g} s, expected at least {MIN_DURATION:g} s")
    if np.ptp(frame["y_ref"].to_numpy()) == 0.0:
        return Skipped(shown, "y_ref is constant: no motion to validate against")
    settings, model, controller = _controller(frame, rigfile, bundle, where, warns)
    # the plant is the bundle's; a log (or rig file) that describes another rig, or a logged supply the
    # valve map was not characterised at, is worth saying
    warns += [f"{where}: {note}" for note in resolve_rig(rigfile, [frame], bundle, purpose=f"validating {where}",
                                                          bundle_role="plant").notes]
    dt = rp.control_period(frame)
    grid = rp.to_grid(frame, dt)
    # the spline is fitted on the grid: a row's time is its base message's log time, which carries the
    # recorder's jitter; on the grid that jitter is scatter in y_ref that the spline's noise estimate sees
    ref = fit_reference(grid.t, grid.signals["y_ref"], grid.t, where)
    warns += ref.warnings
    stroke = bundle.rig.stroke
    if ref.samples[0].min() < 0 or ref.samples[0].max() > stroke:
        raise ValidationError(f"{where}: y_ref leaves the bundle's stroke [0, {stroke:g}] m "
                              f"({ref.samples[0].min():.4g} to {ref.samples[0].max():.4g} m)")
    noise, sensors = rp.estimate_sensors(frame)
    comp = settings.friction_compensation
    if replays is not None:
        replays.append({"model": model, "settings": settings, "grid": grid, "reference": ref.samples, "noise": noise})
    sim = rp.replay(bundle, model, settings, grid, ref.samples, noise, seed)
    other = rp.replay(bundle, model, settings, grid, ref.samples, noise, seed, friction_compensation=not comp)
    t, s = grid.t, grid.signals
    simulated = {"y": sim["y_meas"].to_numpy(), "p1": sim["p1_meas"].to_numpy(), "p2": sim["p2_meas"].to_numpy(),
                 "u": sim["u"].to_numpy()}
    tracking = {"logged": _track(t, s["y"], s["y_ref"]), "simulated": _track(t, simulated["y"], s["y_ref"])}
    tracking["rms_ratio"] = tracking["simulated"]["rms_m"] / tracking["logged"]["rms_m"]
    rms_other = _track(t, other["y_meas"].to_numpy(), s["y_ref"])["rms_m"]
    with_c, without_c = (tracking["simulated"]["rms_m"], rms_other) if comp else (rms_other, tracking["simulated"]["rms_m"])
    signals: dict[str, Any] = {}
    acf: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
    lag = min(max_lag, t.size - 1)
    for name in rp.SIGNALS:
        residual = s[name] - simulated[name]
        entry: dict[str, Any] = {"fit_percent": _fit(s[name], simulated[name]),
                                 "rms_error": float(np.sqrt(np.mean(residual**2))),
                                 "max_error": float(np.max(np.abs(residual)))}
        if name != "u":
            lags, a, band = metrics.residual_autocorrelation(residual, lag) if np.any(residual) else \
                (np.arange(lag + 1), np.zeros(lag + 1), 0.0)
            acf[name] = (lags, a, band)
            entry["whiteness"] = {"max_lag": int(lag), "band99": band,
                                  "fraction_outside": metrics.fraction_outside_band(a, band)}
        signals[name] = entry
    holds = []
    for h_log in metrics.steady_state_errors(t, s["y"], s["y_ref"], tolerance=1e-5):
        sel = (t >= h_log.t0 - 1e-9) & (t <= h_log.t1 + 1e-9)
        sim_hold = metrics.steady_state_errors(t[sel], simulated["y"][sel], s["y_ref"][sel], tolerance=1e-5)
        holds.append({"t0_s": h_log.t0, "t1_s": h_log.t1, "y_ref_m": h_log.y_ref, "logged_m": h_log.mean_error,
                      "simulated_m": sim_hold[0].mean_error if sim_hold else None})
    ol = rp.k_step_ahead(bundle, grid, horizon, spacing)
    open_loop = {"horizon_s": ol["horizon"], "windows": int(len(ol["starts"])), "spacing_s": spacing,
                 "signals": {name: {"fit_percent": _fit(ol["logged"][name].ravel(), ol["predicted"][name].ravel()),
                                    "rms_end": ol["rms_end"][name]} for name in ("y", "p1", "p2")}}
    # the position moved in each window, predicted against logged: where friction and mass show
    moved = {key: ol[key]["y"] - ol[key]["y"][:, :1] for key in ("predicted", "logged")}
    open_loop["signals"]["y"]["displacement_fit_percent"] = _fit(moved["logged"].ravel(), moved["predicted"].ravel())
    # whiteness of the windows' end errors, one per window: with the right model they come from
    # sensor noise and are independent; a model error repeats with the operating point
    ol["acf"] = {}
    n_windows = len(ol["starts"])
    for name in ("y", "p1", "p2"):
        end_error = ol["predicted"][name][:, -1] - ol["logged"][name][:, -1]
        if n_windows >= 4 and np.any(end_error):
            lags, a, band = metrics.residual_autocorrelation(end_error, min(10, n_windows - 1))
            ol["acf"][name] = (lags, a, band)
            open_loop["signals"][name]["whiteness"] = {"max_lag": int(lags[-1]), "band99": band,
                                                       "fraction_outside": metrics.fraction_outside_band(a, band)}
        else:
            open_loop["signals"][name]["whiteness"] = None
    noise_levels = {"y": math.hypot(sensors["position_std"], sensors["position_lsb"] / math.sqrt(12.0)),
                    "p": math.hypot(sensors["pressure_std"], sensors["pressure_lsb"] / math.sqrt(12.0)),
                    "u": white_noise_std(s["u"], 11), "u_sim": white_noise_std(simulated["u"], 11)}
    spread = {"y": float(np.std(s["y"] - s["y_ref"])), "p1": float(np.std(s["p1"])), "p2": float(np.std(s["p2"])),
              "u": float(np.std(s["u"])), "moved": float(np.std(moved["logged"]))}
    alternatives = {f"friction_compensation = {str(not comp).lower()}": rms_other}
    ratio = tracking["rms_ratio"]
    if (not vd.TRACKING_BAND[0] <= ratio <= vd.TRACKING_BAND[1] and _differs(model, bundle)
            and tracking["logged"]["rms_m"] > vd.NOISE_MULTIPLE * noise_levels["y"]):
        # the run's controller may have run on the bundle under validation rather than its model_bundle
        as_bundle = rp.replay(bundle, bundle, settings, grid, ref.samples, noise, seed)
        alternatives["the bundle under validation as the controller's model (not its model_bundle)"] = \
            _track(t, as_bundle["y_meas"].to_numpy(), s["y_ref"])["rms_m"]
    verdict, verdict_warnings = vd.judge(where, tracking, signals, open_loop, noise_levels, spread, controller, dt,
                                         alternatives, _command_map(s["u"], simulated["u"]))
    warns += verdict_warnings
    series = pd.DataFrame({"t": t, "y_ref": s["y_ref"], "y_log": s["y"], "y_sim": simulated["y"], "p1_log": s["p1"],
                           "p1_sim": simulated["p1"], "p2_log": s["p2"], "p2_sim": simulated["p2"], "u_log": s["u"],
                           "u_sim": simulated["u"]}, columns=list(CSV_COLUMNS))
    experiment = frame.attrs.get("experiment") or {}
    record = {**log_record(path, shown), "name": path.stem,
              "kind": experiment.get("kind"), "duration_s": float(t[-1] + dt),
              "dt_s": dt, "seed": seed, "reference": {"name": experiment.get("reference") or "logged y_ref",
                                                      **ref.as_dict()},
              "controller": controller, "sensors": sensors, "initial_state": {
                  "y_m": float(s["y"][0]), "p1_pa": float(s["p1"][0]), "p2_pa": float(s["p2"][0])},
              "tracking": tracking, "signals": signals, "holds": holds, "open_loop": open_loop,
              "counterfactual": {"rms_with_compensation_m": with_c, "rms_without_compensation_m": without_c,
                                 "benefit": without_c / with_c if with_c > 0 else None,
                                 "logged_setting": bool(comp)},
              "alternatives": [{"replay": label, "tracking_rms_m": rms} for label, rms in alternatives.items()],
              "noise": {"position_m": noise_levels["y"], "pressure_pa": noise_levels["p"],
                        "command_v": noise_levels["u"], "command_replayed_v": noise_levels["u_sim"]},
              "verdict": verdict}
    return LogValidation(shown, path.stem, record, series, acf, ol, other, tuple(warns), model)


def validate_bundle(logs: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], bundle: Bundle | str | os.PathLike[str],
                    rig: RigFile | str | os.PathLike[str] | None = None, *, seed: int = 0, horizon: float = 0.05,
                    spacing: float = 0.1, max_lag: int = 200, salvage: bool = False, monte_carlo: int = 0,
                    covariance_scale: float = 1.0, jobs: int = 1, executor: str | Executor | None = None) -> Validation:
    """Validate ``bundle`` against logged closed-loop runs.

    Parameters
    ----------
    logs : path or sequence of paths
        MCAP logs (workbench logs carry their rig and controller; others need a rig file).
    bundle : Bundle or path
        The bundle under validation; needs its valve and friction sections.
    rig : RigFile or path, optional
        One rig file for every log. Without it, a log's ``<stem>.rig.toml`` beside it is used
        when it exists (the layout of a ROS 2 data set).
    seed : int
        Seed of the replay's sensor noise (the same for every log).
    horizon : float
        k-step-ahead window [s] of the open-loop check (default 50 ms).
    spacing : float
        Spacing of the open-loop windows' starts [s].
    max_lag : int
        Largest lag [samples] of the residual auto-correlation.
    salvage : bool
        Read the readable part of damaged logs (with a warning).
    monte_carlo : int
        N closed-loop replays per log with plants drawn from the bundle's fit covariances
        (:mod:`.montecarlo`; 0: none). Each log's metrics get a ``monte_carlo`` object.
    covariance_scale : float
        s >= 0: the draws are N(value, s C) [1]. With s = 0 every run is the nominal replay
        (sensor noise included), so all N agree; with s > 0 each run also has its own noise.
    jobs : int
        Local processes for the Monte Carlo runs (1: in this process).
    executor : str or Executor, optional
        ``"dask://HOST:PORT"`` (a running Dask scheduler) or an executor the caller owns, instead of
        ``jobs``. The numbers are the same wherever the runs go.

    Returns
    -------
    Validation

    Raises
    ------
    MissingSectionError
        The bundle has no valve or friction section (names the command that makes it).
    LogError, RigFileError, ValidationError (all InputError)
        A log without the signals the replay needs (y, p1, p2, u), a rig file with an unknown
        key, bad settings, or no log that can be validated (the first reason).
    MonteCarloError, UsageError (InputError)
        ``monte_carlo`` not a whole number >= 0, ``covariance_scale`` < 0, a friction section without
        covariance when ``monte_carlo`` > 0, bad ``jobs`` / ``executor``.
    """
    bundle, source = _load_bundle(bundle)
    runs = mc.check_runs(monte_carlo)
    covariance_scale = check_number("--covariance-scale", covariance_scale, "1", lower=0.0, error=mc.MonteCarloError)
    check_jobs(jobs)
    if isinstance(executor, str):
        dask_address(executor)          # a bad address fails before any log is replayed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValidationError(f"seed: expected a non-negative integer, found {seed!r}")
    horizon = check_number("horizon", horizon, "s", lower=0.0, lower_open=True, error=ValidationError)
    spacing = check_number("spacing", spacing, "s", lower=0.0, lower_open=True, error=ValidationError)
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or max_lag < 1:
        raise ValidationError(f"max_lag: expected a positive integer [samples], found {max_lag!r}")
    paths = [logs] if isinstance(logs, (str, os.PathLike)) else list(logs)
    if not paths:
        raise ValidationError("logs: expected at least one log, found none")
    # the draws first: a bundle that cannot serve them fails before any log is replayed
    draws = mc.draw_plants(bundle, runs, covariance_scale, int(seed)) if runs else None
    rigfile = as_rig_file(rig)
    replays: list[dict[str, Any]] = []
    done: list[LogValidation] = []
    skipped: list[Skipped] = []
    all_warnings: list[str] = []
    for p in paths:
        path = Path(p)
        log_rig = _rig_for(path, rigfile)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            frame = read_log(path, log_rig, salvage=salvage, require=REQUIRED_SIGNALS)
            result = _validate_one(path, str(p), frame, bundle, log_rig, int(seed), horizon, spacing, max_lag, replays)
        all_warnings += [str(w.message) if str(p) in str(w.message) else f"{p}: {w.message}" for w in caught]
        if isinstance(result, Skipped):
            skipped.append(result)
        else:
            done.append(result)
            all_warnings += list(result.warnings)
    if not done:
        raise ValidationError(f"no log could be validated: {skipped[0].path}: {skipped[0].reason}"
                              + (f" (and {len(skipped) - 1} more)" if len(skipped) > 1 else ""))
    settings = {"seed": int(seed), "horizon_s": horizon, "spacing_s": spacing, "max_lag": int(max_lag)}
    if draws is not None:
        done = _monte_carlo(done, replays, draws, covariance_scale, int(seed), jobs, executor)
        settings["monte_carlo"] = dict(draws.info)
    return Validation(bundle, source, tuple(done), tuple(skipped), tuple(all_warnings), settings)


def _monte_carlo(done: list[LogValidation], replays: list[dict[str, Any]], draws: mc.PlantDraws, scale: float,
                 seed: int, jobs: int, executor: str | Executor | None) -> list[LogValidation]:
    """Every (log, run) replay through one ``map_tasks`` call; each log's metrics get its ``monte_carlo``."""
    tasks = []
    for log, inputs in zip(done, replays):
        grid = inputs["grid"]
        model = mc.light(inputs["model"])
        initial = tuple(float(grid.signals[name][0]) for name in ("y", "p1", "p2"))   # replay() clamps y
        tasks += [mc.ReplayTask(log.name, k, plant, model, inputs["settings"], grid.t, grid.dt, initial,
                                inputs["reference"], grid.signals["y_ref"], inputs["noise"],
                                mc.noise_seed(seed, log.name, k, scale)) for k, plant in enumerate(draws.plants)]
    with open_executor(jobs, executor) as pool:
        results = map_tasks(mc.replay_task, tasks, pool)
    n = len(draws.plants)
    out = []
    for i, log in enumerate(done):
        summary = mc.summarise(results[i * n:(i + 1) * n], log.metrics["tracking"]["logged"], draws.info)
        out.append(dataclasses.replace(log, metrics={**log.metrics, "monte_carlo": summary}))
    return out
