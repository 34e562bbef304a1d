"""``rehearse``: run a plan on a synthetic rig (known truth) and record it as a ROS 2 rig would, to check
that the plan identifies the rig before a lab spends a day on it.

Valve steps run open loop with the piston clamped (``plant.simulate(clamp=True)``); motion, presliding
and tracking runs under the cascade controller with the rig file's [controller] gains on the synthetic
rig's nominal model (``SyntheticRig.controller_bundle``), as :mod:`.experiments` does. The logs carry the
signals the plan's rig file maps, on its topics and in its raw units, so ``identify ... --rig RIG`` reads
them with the same rig file the plan was made from.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Collection
from pathlib import Path

import numpy as np
import pandas as pd

from servopneu.controller import CascadeController, closed_loop
from servopneu.controller.loop import stream_seed
from servopneu.identify.plan.plan import Plan, PlannedRun
from servopneu.identify.plan.settings import EXPERIMENTS, PlanError
from servopneu.plant import simulate
from servopneu.plant.files import atomic_write_text
from servopneu.plant.signals import SAMPLE_PERIOD

from .logformat import ROS2_SIGNALS, write_ros2_log
from .rigs import SyntheticRig


def _int_seed(seq: np.random.SeedSequence) -> int:
    return int(seq.generate_state(1)[0])


def rehearse_run(plan: Plan, run: PlannedRun, rig: SyntheticRig, seed: int = 0) -> pd.DataFrame:
    """One planned run on the synthetic rig: the logged frame (t [s], y [m], p1, p2, ps [Pa], u [V], and y_ref [m]
    for closed-loop runs), noise from the stream named by the run (:func:`~servopneu.controller.loop.stream_seed`).

    Parameters
    ----------
    plan : the plan; run : one of its runs; rig : the synthetic rig; seed : master seed

    Returns
    -------
    pandas.DataFrame
    """
    truth, dt = rig.truth, SAMPLE_PERIOD
    if run.experiment == "valve":
        geo = truth.rig
        p_mid = 0.5 * (geo.supply_pressure + geo.atmospheric_pressure)
        true = simulate(truth, run.frame["u"].to_numpy(), dt, y0=run.setup["clamp_position"], p0=(p_mid, p_mid),
                        clamp=True)
        true["t"] = np.arange(len(true)) * dt
        logged = rig.apply(true[["t", "y", "p1", "p2", "u"]], np.random.default_rng(stream_seed(seed, run.name)))
        return logged[["t", "y", "p1", "p2", "ps", "u"]]
    settings = dataclasses.replace(plan.controller, friction_compensation=bool(run.setup["friction_compensation"]))
    controller = CascadeController.from_settings(rig.controller_bundle, settings)
    cl_seed, log_seed = stream_seed(seed, run.name).spawn(2)
    log_rng = np.random.default_rng(log_seed)
    n = len(run.frame)
    offsets, supply_offset = rig.sensors.closed_loop_offsets(np.arange(n) * dt, log_rng)
    result = closed_loop(truth, controller, run.reference, n * dt, dt, rig.sensors.closed_loop_noise(),
                         _int_seed(cl_seed), y0=run.setup["y0"], check_stability=False, sensor_offsets=offsets)
    return rig.sensors.log_closed_loop(result, truth.rig.supply_pressure, log_rng, supply_offset)


def run_rig_file(plan: Plan, run: PlannedRun) -> str:
    """The plan's rig file as text, with the [controller] the run was made with (its friction_compensation):
    what a lab keeps beside a closed-loop recording (``<run>.rig.toml``) so that ``identify validate``
    replays the controller as it ran.

    Parameters
    ----------
    plan : the plan; run : one of its closed-loop runs

    Returns
    -------
    str : TOML
    """
    rf = plan.rig_file
    lines = ["# rig file of one rehearsed run (servopneu.datasets.rehearsal)", "", "[rig]"]
    lines += [f"{key} = {float(value)!r}" for key, value in plan.rig.to_dict().items()]
    for name, spec in rf.signals.items():
        lines += ["", f"[signals.{name}]", f"topic = {json.dumps(spec.topic)}", f"field = {json.dumps(spec.field)}",
                  f"scale = {spec.scale!r}", f"offset = {spec.offset!r}", f"time = {json.dumps(spec.time)}"]
    settings = dataclasses.replace(plan.controller, friction_compensation=bool(run.setup["friction_compensation"]))
    lines += ["", "[controller]"]
    for key, value in settings.to_dict().items():
        text = json.dumps(value) if isinstance(value, str) else ("true" if value is True else "false"
                                                                 if value is False else repr(float(value)))
        lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


def rehearse(plan: Plan, rig: SyntheticRig, out_dir: str | os.PathLike[str], *, seed: int = 0,
             only: Collection[str] | None = None) -> dict[str, list[Path]]:
    """Run the plan's runs on ``rig`` and write each as ``out_dir/<run>.mcap`` (ROS 2 CDR, the rig file's
    topics and raw units, only the signals the rig file maps); beside each closed-loop run its
    ``<run>.rig.toml`` (:func:`run_rig_file`: the controller as it ran, for ``identify validate``).

    Parameters
    ----------
    plan : the plan (made from a rig file whose signals use the fields of :data:`~servopneu.identify.logs.layout.ROS2_SIGNALS`)
    rig : the synthetic rig to run it on; out_dir : where the logs go (created)
    seed : master seed; only : experiments to run (default all the plan has)

    Returns
    -------
    dict : experiment -> the log paths, in plan order

    Raises
    ------
    PlanError : a rig file without [signals], or mapping a signal on another field than a ROS 2 rig log has.
    """
    signals = plan.rig_file.signals
    if not signals:
        raise PlanError("rehearse: the plan's rig file has no [signals]; expected where y, p1, p2, u are recorded")
    for name, spec in signals.items():
        if spec.field != ROS2_SIGNALS[name].field or spec.time != "log_time":
            raise PlanError(f"rehearse: [signals.{name}] field {spec.field!r} / time {spec.time!r}: expected field "
                            f"{ROS2_SIGNALS[name].field!r} and log_time (the fields the rehearsal's ROS 2 logs carry)")
    wanted = EXPERIMENTS if only is None else tuple(only)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    logs: dict[str, list[Path]] = {}
    for run in plan.runs:
        if run.experiment not in wanted:
            continue
        frame = rehearse_run(plan, run, rig, seed)
        names = [c for c in frame.columns if c in signals]
        path = out / f"{run.name}.mcap"
        write_ros2_log(path, frame[["t", *names]], topics={s: signals[s].topic for s in names},
                       units={s: (signals[s].scale, signals[s].offset) for s in names},
                       seed=_int_seed(stream_seed(seed, f"{path.name} jitter")))
        if run.experiment != "valve":
            atomic_write_text(out / f"{run.name}.rig.toml", run_rig_file(plan, run))
        logs.setdefault(run.experiment, []).append(path)
    return logs
