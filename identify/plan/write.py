"""``write_plan``: a :class:`~.plan.Plan` -> ``DIR/<run>.csv``, ``DIR/<run>.mcap``, ``DIR/plan.json`` and ``DIR/plan.md``.

The CSV holds what a rig controller replays (``t,u`` [s, V relative to the valve null] or
``t,y_ref,v_ref,a_ref,j_ref`` [s, m, m/s, m/s^2, m/s^3]); the MCAP the same command on the rig file's
topic, in the rig's raw unit (raw = (SI - offset) / scale of the rig file's signal), as ROS 2 CDR
(``std_msgs/msg/Float64`` ``data``) for a ROS 2 or Foxglove playback; a reference's derivatives v_ref,
a_ref, j_ref [SI] go on ``<y_ref topic>/v_ref``, ``/a_ref``, ``/j_ref``. Every file is written atomically;
other files in DIR are left alone.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from servopneu.identify.logs.layout import DEFAULT_START_NS, ROS2_SIGNALS
from servopneu.plant.files import atomic_write_text
from servopneu.plant.json_values import json_ready

from .float64mcap import write_float64_topics
from .plan import Plan, PlannedRun
from .settings import EXPERIMENTS, READER

#: experiments whose logs one command reads together, named after the first of them in plan.md
_READ_TOGETHER = MappingProxyType({"motion": ("motion", "presliding")})
_CHECKS = MappingProxyType({
    "valve": ("piston clamped at the run's clamp position (measure it; the log's y must not move)",
              "supply regulated at [rig] supply_pressure, the regulator's gauge steady",
              "pressure sensors zeroed (both chambers read atmosphere with the valve at 0 V and the ports open)",
              "valve null checked: u = 0 V holds both chamber pressures"),
    "motion": ("clamp removed, end stops and cushioning in place, nothing in the stroke",
               "position sensor zeroed at the chamber-1 end (y = 0)",
               "controller with friction compensation OFF, gains of the rig file's [controller]"),
    "presliding": ("as for motion; the piston at rest at y0 before the sine or the first step starts",),
    "tracking": ("valve and friction identified: bundle.json holds both sections (the runs above, then the two "
                 "identify commands)",
                 "the controller running on bundle.json's parameters (its valve inverse, friction observer and mass) "
                 "with the gains of the rig file's [controller]; a run recorded on another parameter set (the "
                 "nominal one, before calibration) names that set in its rig file: [controller] model_bundle = "
                 "\"<file>.json\" (path relative to the rig file)",
                 "friction compensation as the run's name says, and a copy of the rig file with that "
                 "friction_compensation kept beside the recording as <run>.rig.toml (identify validate replays "
                 "the controller as it ran; one --rig for every log would replay each with that file's setting)",
                 "the piston at rest at y0 before the run"),
})


def _signal(plan: Plan, run: PlannedRun) -> str:
    return "u" if run.experiment == "valve" else "y_ref"


def _topic(plan: Plan, name: str) -> tuple[str, float, float, bool]:
    spec = plan.rig_file.signals.get(name)
    if spec is None:
        return ROS2_SIGNALS[name].topic, 1.0, 0.0, False
    return spec.topic, spec.scale, spec.offset, True


def write_run(plan: Plan, run: PlannedRun, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write one run's CSV and MCAP.

    Parameters
    ----------
    plan : the plan (its rig file gives the topic and raw unit); run : one of its runs; out_dir : the directory

    Returns
    -------
    list of Path : the CSV and the MCAP

    Raises
    ------
    OSError : the directory cannot be written.
    """
    out = Path(out_dir)
    csv = atomic_write_text(out / f"{run.name}.csv", run.frame.to_csv(index=False, float_format="%.9g"))
    name = _signal(plan, run)
    topic, scale, offset, _ = _topic(plan, name)
    return [csv, _write_command_mcap(out / f"{run.name}.mcap", run.frame, name, topic, scale, offset)]


def _write_command_mcap(path: Path, frame: Any, name: str, topic: str, scale: float, offset: float) -> Path:
    """The command ``name`` on ``topic`` in the rig's raw unit, as std_msgs/msg/Float64 at log time = sample
    time; for y_ref also v_ref, a_ref, j_ref [SI] on ``topic/v_ref`` etc. (a feed-forward controller needs
    the derivatives)."""
    t_ns = DEFAULT_START_NS + np.round(frame["t"].to_numpy() * 1e9).astype(np.int64)
    columns = [(frame[name].to_numpy() - offset) / scale]
    topics = [topic]
    if name == "y_ref":
        columns += [frame[c].to_numpy() for c in ("v_ref", "a_ref", "j_ref")]
        topics += [f"{topic}/v_ref", f"{topic}/a_ref", f"{topic}/j_ref"]
    return write_float64_topics(path, t_ns, topics, columns)


def plan_markdown(plan: Plan) -> str:
    """The text of ``plan.md``: order, durations, checks, recording topics, and the identify command per run.

    Parameters
    ----------
    plan : the plan

    Returns
    -------
    str : Markdown
    """
    rig, lim, s = plan.rig, plan.limits, plan.settings
    lines = [f"# Experiment plan for {plan.rig_file.path or 'the rig'}", "",
             f"{len(plan.runs)} runs, {plan.duration / 60:.1f} min of recording (plus setup between runs).", "",
             "## Rig and limits", "",
             f"- stroke {rig.stroke:g} m, piston area {rig.piston_area:g} m^2, supply {rig.supply_pressure:g} Pa absolute",
             f"- every reference inside [{lim['y_min']:.4g}, {lim['y_max']:.4g}] m "
             f"(stroke margin {lim['stroke_margin']:.4g} m at each end)",
             f"- every command inside [{lim['u_min']:g}, {lim['u_max']:g}] V relative to the valve null",
             f"- every reference speed at most {lim['max_speed']:g} m/s",
             f"- valve: dead-zone guess {s.dead_zone_guess:g} V, rated flow {s.nominal_flow:g} standard L/min", ""]
    lines += [f"- {n}" for n in plan.notes]
    lines += ["", "## Sizing", "",
              f"- Valve holds: n tau(u), n = {s.settle_time_constants:g}, tau(u) = V (ps - p_atm) / (R T q(u)), V the larger chamber at the "
              "clamp, q(u) = rho_0 Q_N min(1, ps / 7 bar) (|u| - u_dz) / (u_max - u_dz), rho_0 = 1.185 kg/m^3 "
              f"(isothermal and below the choked flow: conservative); within [{s.min_hold:g}, {s.max_hold:g}] s. Each step follows a "
              "reset of the opposite sign, so each sweeps both chambers between atmosphere and supply."
              ,
              "- Ramps: out and back at constant speed; the measuring window of each move starts after the catch-up "
              f"3 F_ss(v) / (KD lambda) + {s.lag_distance:g} m (KD = {plan.controller.KD:g}, lambda = {plan.controller.lam:g}), acceleration time max({s.min_accel_time:g} s, 2.1875 v / {s.max_accel:g} "
              "m/s^2).",
              "- Presliding: sines about mid-stroke, {} cycles after 1 s at rest; then trains of {} position steps "
              "(up and back, {:g} ms smooth-step rise, {:g} s holds) below break-away: their ring-downs give sigma1 "
              "where the bristles are stiff.".format(f"{s.presliding_cycles:g}", s.presliding_steps,
                                                    1e3 * s.presliding_step_rise, s.presliding_step_hold),
              "- Tracking: the paper's polynomial (eqs 55-56) and sine, inside the margins, each without and with "
              "friction compensation.", "",
              "## Files", "",
              "Per run: `<run>.csv` (`t,u` [s, V rel. null] or `t,y_ref,v_ref,a_ref,j_ref` [s, m, m/s, m/s^2, m/s^3], "
              "1 kHz) to replay, and `<run>.mcap` with the same command as ROS 2 `std_msgs/msg/Float64` `data` on the "
              "topic below, in the rig's raw unit (raw = (SI - offset) / scale); reference runs add v_ref, a_ref, j_ref "
              "[SI] on `<y_ref topic>/v_ref`, `/a_ref`, `/j_ref`. `plan.json` has every run's set-up and "
              "sizing: the valve steps with their holds, each ramp move's measuring window "
              "[t_measure_start, t_cruise_end] [s].", ""]
    topics = []
    for name in ("u", "y_ref"):
        topic, scale, offset, mapped = _topic(plan, name)
        topics.append(f"- `{name}` on `{topic}` (scale {scale:g}, offset {offset:g})"
                      + ("" if mapped else f": not in the rig file; add [signals.{name}] to record it there"))
    lines += topics
    recorded = [f"`{spec.topic}` ({name})" for name, spec in plan.rig_file.signals.items()]
    lines += ["", "## Record", "",
              "Record every run at >= 1 kHz: " + (", ".join(recorded) if recorded else
                                                   "y, p1, p2, u (and ps, y_ref) — the rig file maps no [signals]") + ".",
              "Name each recording after its run (`<run>.mcap`).", "", "## Runs, in order", ""]
    t_total, k = 0.0, 0
    experiments = {r.experiment for r in plan.runs}
    for experiment in EXPERIMENTS:
        runs = [r for r in plan.runs if r.experiment == experiment]
        if not runs:
            continue
        lines += [f"### {experiment} (read by `{READER[experiment]}`)", ""]
        if experiment == "tracking":
            lines += ["Record these last, with the calibrated controller: after `identify valve` and `identify "
                      "friction` have written bundle.json, load its parameters into the rig's controller (valve "
                      "inverse, friction observer, mass), then record. `identify validate` replays each run's "
                      "controller with the model its rig file names as [controller] model_bundle, and without one "
                      "with bundle.json itself: a run recorded on another parameter set and not naming it is "
                      "replayed with a controller that did not run (validation warns when a log looks recorded "
                      "with another model or compensation setting).", ""]
        lines += ["Check before the first run:", ""]
        lines += [f"- [ ] {c}" for c in _CHECKS[experiment]]
        lines += ["", "| # | run | duration [s] | set-up | starts at [min] |", "|---|---|---|---|---|"]
        for r in runs:
            k += 1
            setup = ", ".join(f"{key} = {_fmt(v)}" for key, v in r.setup.items())
            lines.append(f"| {k} | `{r.name}` | {r.duration:.1f} | {setup} | {t_total / 60:.1f} |")
            t_total += r.duration
        if experiment == "presliding" and "motion" in experiments:
            lines += ["", "Then: give these logs to `identify friction` together with the motion logs.", ""]
            continue
        # every log the command reads, by name (a shell pattern would also take an older plan's recordings)
        read = [r for r in plan.runs if r.experiment in _READ_TOGETHER.get(experiment, (experiment,))]
        logs = " ".join(r.name + ".mcap" for r in read)
        rig = plan.rig_file.path or "RIG"
        tail = ("--bundle bundle.json --out validation  # each log's <run>.rig.toml beside it"
                if experiment == "tracking" else f"--rig {rig} -o bundle.json")
        when = " (after the presliding runs)" if experiment == "motion" and "presliding" in experiments else ""
        lines += ["", f"Then{when}: `{READER[experiment]} {logs} {tail}`", ""]
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def write_plan(plan: Plan, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write every run's CSV and MCAP and ``plan.md`` into ``out_dir`` (created; other files left alone).

    Parameters
    ----------
    plan : the plan; out_dir : the directory

    Returns
    -------
    list of Path : the files written, plan.json and plan.md last

    Raises
    ------
    OSError : the directory cannot be created or written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for run in plan.runs:
        paths += write_run(plan, run, out)
    paths.append(atomic_write_text(out / "plan.json", json.dumps(json_ready(plan_record(plan), "plan"), indent=1, allow_nan=False) + "\n"))
    paths.append(atomic_write_text(out / "plan.md", plan_markdown(plan) + "\n"))
    return paths


def plan_record(plan: Plan) -> dict[str, Any]:
    """The machine-readable plan (``plan.json``): format, rig file, settings, limits, notes, and per run its
    name, experiment, the command that reads it, duration [s], setup and sizing record (valve steps with
    their holds; ramp segments with their measuring windows [t_measure_start, t_cruise_end] [s]).

    Parameters
    ----------
    plan : the plan

    Returns
    -------
    dict
    """
    return {"format": "servopneu.plan/1", "rig_file": str(plan.rig_file.path) if plan.rig_file.path else None,
            "rig": plan.rig.to_dict(), "settings": plan.settings.to_dict(), "limits": plan.limits,
            "notes": list(plan.notes),
            "runs": [{"name": r.name, "experiment": r.experiment, "kind": r.kind, "reads": r.reads,
                      "duration": r.duration, "setup": r.setup, "record": r.record} for r in plan.runs]}
