"""``make_plan``: a rig file -> the experiments to run on that rig (:class:`Plan`).

Sized from the rig file's geometry, supply and [controller] and from :class:`~.settings.PlanSettings`;
every limit is checked here (inside the stroke margin, inside the command range, below the speed
limit) and a rig file that cannot fit a plan is a :class:`~.settings.PlanError` naming the key.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from servopneu.controller.references import Reference
from servopneu.controller.settings import ControllerSettings
from servopneu.plant import Bundle
from servopneu.plant.rig import RigGeometry
from servopneu.plant.signals import SAMPLE_PERIOD

from . import motion, valve
from .settings import EXPERIMENTS, QUICK, READER, PlanError, PlanSettings

_KIND = MappingProxyType({"valve": "valve-step", "motion": "motion", "presliding": "presliding", "tracking": "tracking"})


@dataclass(frozen=True, eq=False)
class PlannedRun:
    """One recording to make.

    name : file stem (``valve-clamp-250mm``); experiment : valve, motion, presliding or tracking;
    frame : the samples to replay, ``t, u`` [s, V relative to the null] for valve steps or
    ``t, y_ref, v_ref, a_ref, j_ref`` [s, m, m/s, m/s^2, m/s^3]; setup : how the rig must be set
    (clamp_position [m], or y0 [m] and friction_compensation); record : the sizing (steps, segments, ...);
    reference : the Reference sampled (None for valve steps).
    """

    name: str
    experiment: str
    frame: pd.DataFrame
    setup: dict[str, Any]
    record: dict[str, Any] = field(default_factory=dict)
    reference: Reference | None = None

    @property
    def kind(self) -> str:
        """The experiment kind as the workbench's logs name it (``valve-step``, ``motion``, ...)."""
        return _KIND[self.experiment]

    @property
    def reads(self) -> str:
        """The identify command that reads this recording."""
        return READER[self.experiment]

    @property
    def duration(self) -> float:
        """Replay duration [s]."""
        return float(len(self.frame) * SAMPLE_PERIOD)


@dataclass(frozen=True, eq=False)
class Plan:
    """The experiments for one rig: ``runs`` in the order to run them, the ``rig_file`` they were sized
    for and the ``rig`` it gives (:class:`~servopneu.plant.rig.RigGeometry`, resolved as every command
    resolves it), the ``settings``, the ``limits`` checked (y_min, y_max [m], u_min, u_max [V], max_speed
    [m/s]), the ``controller`` settings assumed and ``notes`` on what the sizing decided."""

    rig_file: Any
    rig: RigGeometry
    settings: PlanSettings
    runs: tuple[PlannedRun, ...]
    limits: dict[str, float]
    controller: ControllerSettings
    notes: tuple[str, ...] = ()

    @property
    def duration(self) -> float:
        """Total replay time of all runs [s] (setup time between runs not included)."""
        return float(sum(r.duration for r in self.runs))

    def summary(self) -> str:
        """What ``identify plan`` prints: one line per run and the totals.

        Returns
        -------
        str
        """
        lim = self.limits
        lines = [f"plan for {self.rig_file.path or 'rig file'}: {len(self.runs)} runs, "
                 f"{self.duration / 60:.1f} min of recording",
                 f"limits: y in [{lim['y_min']:.4g}, {lim['y_max']:.4g}] m, u in [{lim['u_min']:g}, {lim['u_max']:g}] V, "
                 f"|v| <= {lim['max_speed']:g} m/s"]
        for r in self.runs:
            lines.append(f"  {r.name:36s} {r.duration:8.1f} s  -> {r.reads}")
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _load(rig_file: Any) -> Any:
    from servopneu.identify.logs.rigfile import RigFile, load_rig_file

    if isinstance(rig_file, RigFile):
        return rig_file
    if isinstance(rig_file, (str, os.PathLike)):
        return load_rig_file(rig_file)
    raise PlanError(f"rig file: expected a path or a RigFile, found {type(rig_file).__name__}")


def _only(only: Collection[str] | str | None) -> tuple[str, ...]:
    if only is None:
        return EXPERIMENTS
    names = [s.strip() for s in only.split(",")] if isinstance(only, str) else list(only)
    for name in names:
        if name not in EXPERIMENTS:
            from servopneu.plant.parameters import unknown_key_message

            raise PlanError(unknown_key_message(name, EXPERIMENTS, "plan --only"))
    if not names:
        raise PlanError(f"plan --only: expected some of {','.join(EXPERIMENTS)}, found nothing")
    return tuple(e for e in EXPERIMENTS if e in names)


def _nominal(rig_file: Any, nominal: Bundle | None) -> tuple[Bundle, list[str]]:
    """The controller's nominal model: ``nominal``, else [controller] model_bundle, else the paper's."""
    if nominal is not None:
        return nominal, []
    ctrl = rig_file.controller
    if ctrl is not None and ctrl.model_bundle is not None:
        base = rig_file.path.parent if rig_file.path is not None else Path(".")
        return Bundle.load(base / ctrl.model_bundle), []
    return Bundle.paper(), ["catch-up distances use the paper's nominal friction (no [controller] model_bundle)"]


def _reference_frame(reference: Reference, t_end: float) -> pd.DataFrame:
    t = np.arange(int(round(t_end / SAMPLE_PERIOD))) * SAMPLE_PERIOD
    values = reference.evaluate(t)
    return pd.DataFrame({"t": t, "y_ref": values[0], "v_ref": values[1], "a_ref": values[2], "j_ref": values[3]})


def make_plan(
    rig_file: Any,
    *,
    only: Collection[str] | str | None = None,
    dead_zone_guess: float | None = None,
    max_speed: float | None = None,
    nominal: Bundle | None = None,
    quick: bool = False,
    **options: Any,
) -> Plan:
    """The experiments to run on the rig a rig file describes.

    Parameters
    ----------
    rig_file : path of the rig file (TOML) or a loaded RigFile
    only : experiments to plan, any of valve, motion, presliding, tracking (a list or "a,b"; None: all)
    dead_zone_guess : the valve's dead zone as the lab knows it [V] (default 0.2 V, the paper's 4 % of 5 V)
    max_speed : no reference is faster [m/s] (default 1 m/s)
    nominal : the controller's nominal model for the catch-up distances (default: [controller]
        model_bundle, else the paper's bundle)
    quick : a short session: :data:`~.settings.QUICK`'s settings where ``options`` do not give them
    **options : any other :class:`PlanSettings` field (u_max, nominal_flow, stroke_margin, ...)

    Returns
    -------
    Plan

    Raises
    ------
    PlanError : a setting out of range, an unknown option or experiment, or a rig that cannot fit the
        plan (names the rig-file key and what to change); RigFileError : a bad rig file.
    """
    rig_file = _load(rig_file)
    experiments = _only(only)
    given = {k: v for k, v in {"dead_zone_guess": dead_zone_guess, "max_speed": max_speed, **options}.items()
             if v is not None}
    settings = PlanSettings.from_options({**(QUICK if quick else {}), **given})
    from servopneu.identify.logs.rig_resolution import resolve_rig

    resolved = resolve_rig(rig_file, purpose="identify plan (the clamp volumes, the forces and the speeds)")
    rig = resolved.geometry
    L = rig.stroke
    margin = settings.stroke_margin if settings.stroke_margin is not None else 0.05 * L
    lo, hi = margin, L - margin
    if hi - lo <= 0:
        raise PlanError(f"[rig] stroke = {L:g} m leaves nothing inside a stroke margin of {margin:g} m at each end; "
                        f"expected a stroke above {2 * margin:g} m or a smaller stroke_margin")
    controller = rig_file.controller or ControllerSettings()
    notes = list(resolved.notes)
    if rig_file.controller is None:
        notes.append("no [controller] in the rig file: the paper's gains assumed")
    runs: list[PlannedRun] = []

    if "valve" in experiments:
        swing = rig.supply_pressure - rig.atmospheric_pressure
        if swing < 1.0e5:
            raise PlanError(f"[rig] supply_pressure = {rig.supply_pressure:g} Pa gives a pressure swing of {swing:g} Pa "
                            f"over atmosphere; the valve steps need at least 1e+05 Pa: raise the supply to at least "
                            f"{rig.atmospheric_pressure + 1e5:g} Pa absolute")
        # the steps are sized from what the lab says of its valve: say what was taken
        notes.append(f"valve steps sized for a dead zone of {settings.dead_zone_guess:g} V, commands within "
                     f"+-{settings.u_max:g} V and a rated flow of {settings.nominal_flow:g} L/min "
                     f"(--dead-zone, --u-max, --nominal-flow)")
        for frac in settings.clamp_fractions:
            y_clamp = frac * L
            if not lo <= y_clamp <= hi:
                raise PlanError(f"plan clamp_fractions: {frac:g} puts the clamp at {y_clamp:g} m, outside the stroke "
                                f"margins [{lo:g}, {hi:g}] m")
            u, steps = valve.valve_sequence(rig, settings, y_clamp, SAMPLE_PERIOD)
            frame = pd.DataFrame({"t": np.arange(len(u)) * SAMPLE_PERIOD, "u": u})
            capped = [s for s in steps if s["capped"]]
            if capped:
                notes.append(f"valve-clamp-{y_clamp * 1e3:03.0f}mm: {len(capped)} holds capped at max_hold = "
                             f"{settings.max_hold:g} s (smallest steps; identify valve uses the transient)")
            runs.append(PlannedRun(f"valve-clamp-{y_clamp * 1e3:03.0f}mm", "valve", frame,
                                   {"clamp_position": y_clamp, "chamber_volumes": list(rig.volumes(y_clamp))},
                                   {"amplitudes": valve.step_amplitudes(settings), "steps": steps}))

    closed = [e for e in experiments if e != "valve"]
    if closed:
        model, extra = _nominal(rig_file, nominal)
        friction = model.friction if model.friction is not None else Bundle.paper().friction
        fs = max(friction.Fs, friction.Fc)
        force = rig.piston_area * (rig.supply_pressure - rig.atmospheric_pressure)
        if force < settings.min_force_ratio * fs:
            need = rig.atmospheric_pressure + settings.min_force_ratio * fs / rig.piston_area
            raise PlanError(f"[rig] supply_pressure = {rig.supply_pressure:g} Pa: A (ps - p_atm) = {force:.3g} N is below "
                            f"{settings.min_force_ratio:g} x the nominal static friction ({fs:.3g} N) the closed-loop runs "
                            f"must overcome; raise the supply to at least {need:.4g} Pa absolute")
        notes += extra if "motion" in closed else []
        stiffness = controller.KD * controller.lam
        if "motion" in closed:
            speeds, note = motion.ramp_speeds(settings, friction.steady_state, stiffness, hi - lo)
            notes.append(note)
            for v in speeds:
                ref, record = motion.ramp(settings, friction.steady_state, stiffness, lo, hi, v)
                runs.append(PlannedRun(f"motion-{v * 1e3:07.2f}mm_s".replace(".", "p"), "motion",
                                       _reference_frame(ref, ref.duration),
                                       {"y0": record["waypoints"][0], "friction_compensation": False}, record, ref))
        if "presliding" in closed:
            for name, ref, t_end, record in motion.presliding(settings, L, lo, hi):
                runs.append(PlannedRun(name, "presliding", _reference_frame(ref, t_end),
                                       {"y0": record["y0"], "friction_compensation": False},
                                       record, ref))
        if "tracking" in closed:
            refs, extra_notes = motion.tracking(settings, L, lo, hi)
            notes += extra_notes
            for name, ref in refs:
                for comp in (False, True):
                    frame = _reference_frame(ref, settings.tracking_duration)
                    runs.append(PlannedRun(f"tracking-{name}-{'comp' if comp else 'nocomp'}", "tracking", frame,
                                           {"y0": float(frame["y_ref"].iloc[0]), "friction_compensation": comp},
                                           {"reference": name}, ref))

    limits = {"y_min": lo, "y_max": hi, "u_min": -settings.u_max, "u_max": settings.u_max,
              "max_speed": settings.max_speed, "stroke_margin": margin}
    plan = Plan(rig_file, rig, settings, tuple(runs), limits, controller, tuple(notes))
    check_limits(plan)
    return plan


def check_limits(plan: Plan) -> None:
    """Check every run against the plan's limits (stroke margin, command range, speed).

    Parameters
    ----------
    plan : the plan

    Returns
    -------
    None

    Raises
    ------
    PlanError : a run outside a limit (a bug in the sizing: make_plan calls this before returning).
    """
    lim, tol = plan.limits, 1e-9
    for run in plan.runs:
        f = run.frame
        if "u" in f and (f["u"].abs() > lim["u_max"] + tol).any():
            raise PlanError(f"plan {run.name}: a command leaves [{lim['u_min']:g}, {lim['u_max']:g}] V")
        if "y_ref" in f:
            if f["y_ref"].min() < lim["y_min"] - tol or f["y_ref"].max() > lim["y_max"] + tol:
                raise PlanError(f"plan {run.name}: y_ref leaves the stroke margins [{lim['y_min']:g}, {lim['y_max']:g}] m")
            if f["v_ref"].abs().max() > lim["max_speed"] * (1 + 1e-9):
                raise PlanError(f"plan {run.name}: v_ref exceeds max_speed = {lim['max_speed']:g} m/s")
