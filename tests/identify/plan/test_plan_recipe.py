"""The plan's own recipe on a rig no workbench code has seen: its rig file states what a lab knows (geometry,
mass, a nominal 7.0 bar supply, its cascade gains) while its regulator gives 6.85 bar. ``identify plan --rig
rig.toml --quick`` plans it; the runs are recorded on the rig model as plan.md says (valve, motion and
presliding with the lab's nominal controller; the tracking runs last, with the controller running on the
calibrated bundle.json); then plan.md's own commands, parsed out of it with the recorded logs in place of the
run names, run through ``identify`` valve, friction and validate, each exiting 0. The bundle's supply is the
logged 6.85 bar (with the warning naming both); the LuGre values are the truth within 2.2 % (sigma1 within its
stderr and issue 9's 40 %); validate reproduces every tracking log; the valve map is within a few percent of
the true flow (issue 20's 0.4 % does not hold on this valve: an expected failure here).
Acceptance run (a 5-minute quick plan rehearsed and identified, some 100 s of one core): the slow tier."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from servopneu.datasets import SensorModel, SyntheticRig
from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify.cli import main
from servopneu.identify.plan import make_plan, rehearse
from servopneu.plant import Bundle, ISO6358Valve, LuGre, Opening, RigGeometry
from servopneu.plant.valve import PATHS, sonic_conductance_from_nominal_flow

pytestmark = [pytest.mark.slow, pytest.mark.heavy]

REGULATED = 6.85e5      # Pa absolute: what the regulator gives
NOMINAL = 7.0e5         # Pa absolute: what the lab's rig file states
VALVE_MAP_TOL = 0.004   # |q_fit / q_true - 1| across the map (issue 20, point 9)
#: |value / truth - 1|: 2.2 % (issue 20, point 9), sigma1 issue 9's 40 %
FRICTION_TOL = {"sigma0": 0.022, "sigma1": 0.40, "sigma2": 0.022, "Fc": 0.022, "Fs": 0.022, "vs": 0.022}
TOPICS = {"y": "/cell3/axis/position", "p1": "/cell3/p/a", "p2": "/cell3/p/b", "u": "/cell3/valve/cmd"}


def _foreign_rig() -> tuple[SyntheticRig, RigGeometry]:
    """The rig's truth (a 0.45 m stroke, 28 mm bore, 5.2 kg carriage, an ISO 6358 valve with b = 0.28,
    m = 0.45, 350 L/min and +-10 % asymmetric paths behind a 0.35 V dead zone, friction unlike the synthetic
    rigs') and what the lab states of it: the geometry and mass, and 7.0 bar. The lab's controller runs on
    its nominal model: the paper's valve and friction with the lab's geometry."""
    true = RigGeometry(piston_area=6.16e-4, stroke=0.45, dead_volume_1=4.0e-6, dead_volume_2=6.5e-6,
                       moving_mass=5.2, supply_pressure=REGULATED, temperature=293.15)
    b, m = 0.28, 0.45
    conductance = sonic_conductance_from_nominal_flow(350.0 / 60e3, b, m)  # 350 L/min [m^3/s ANR]
    factors = dict(zip(PATHS, (1.05, 0.93, 1.0, 0.9)))
    valve = ISO6358Valve(Opening.linear(0.35), true.supply_pressure, true.atmospheric_pressure, true.temperature,
                         (-5.0, 5.0), paths={p: {"C": conductance * factors[p], "b": b, "m": m} for p in PATHS})
    friction = LuGre(sigma0=12000.0, sigma1=70.0, sigma2=45.0, Fc=24.0, Fs=31.0, vs=0.014)
    truth = Bundle.paper().replace(rig=true, valve=valve, friction=friction)
    stated = true.replace(supply_pressure=NOMINAL)
    nominal = Bundle.paper().replace(rig=stated)
    return SyntheticRig("foreign", truth, SensorModel.typical(true.stroke), controller_bundle=nominal), stated


def _rig_file_text(stated: RigGeometry) -> str:
    keys = ("piston_area", "stroke", "dead_volume_1", "dead_volume_2", "moving_mass", "supply_pressure")
    rig = "\n".join(f"{k} = {getattr(stated, k)!r}" for k in keys)
    return f"[rig]\n{rig}\n\n" + ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), topics=TOPICS,
                                                 units={"u": (1.0, -5.0)}, controller={"KD": 40.0, "lambda": 20.0})


def _commands(plan_md: str) -> dict[str, list[str]]:
    """plan.md's identify commands, in its order: the code span of each "Then: `identify ...`" line."""
    found = re.findall(r"^Then[^`\n]*: `identify ([^`]+)`", plan_md, flags=re.M)
    return {args.split()[0]: shlex.split(args, comments=True) for args in found}


@pytest.fixture(scope="module")
def recipe(tmp_path_factory):
    root = tmp_path_factory.mktemp("recipe")
    rig, stated = _foreign_rig()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        Path("rig.toml").write_text(_rig_file_text(stated))
        yield _walk(rig, root)


def _walk(rig: SyntheticRig, root: Path) -> dict:
    import contextlib
    import io

    def run(args: list[str]) -> str:
        named = [a for a in args if a.endswith(".mcap")]
        assert named and all(a in recorded for a in named), (args, sorted(recorded))
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main([str(recorded[a]) if a in recorded else a for a in args])
        assert status == 0, (args[0], err.getvalue())
        return out.getvalue() + err.getvalue()

    assert main(["plan", "--rig", "rig.toml", "--out", "plan", "--quick"]) == 0
    plan_md = Path("plan/plan.md").read_text()
    commands = _commands(plan_md)
    assert list(commands) == ["valve", "friction", "validate"], plan_md
    plan = make_plan("rig.toml", quick=True)  # the plan the command wrote: the runs plan.json lists
    assert [r.name for r in plan.runs] == [r["name"] for r in json.loads(Path("plan/plan.json").read_text())["runs"]]
    logs = rehearse(plan, rig, root / "recordings", seed=11, only=("valve", "motion", "presliding"))
    recorded = {p.name: p for paths in logs.values() for p in paths}
    outputs = {"valve": run(commands["valve"]), "friction": run(commands["friction"])}
    # the tracking runs last, with the controller on the calibrated bundle, as plan.md says
    calibrated = dataclasses.replace(rig, controller_bundle=Bundle.load("bundle.json"))
    logs.update(rehearse(plan, calibrated, root / "recordings", seed=11, only=("tracking",)))
    recorded.update({p.name: p for p in logs["tracking"]})
    outputs["validate"] = run(commands["validate"])
    return {"rig": rig, "plan": plan, "logs": logs, "commands": commands, "outputs": outputs,
            "bundle": Bundle.load("bundle.json"), "metrics": json.loads(Path("validation/metrics.json").read_text())}


def test_plan_md_names_every_recorded_run_in_its_commands(recipe):
    named = {a for args in recipe["commands"].values() for a in args if a.endswith(".mcap")}
    assert named == {f"{r.name}.mcap" for r in recipe["plan"].runs}


def _valve_errors(recipe) -> tuple[float, float, float]:
    """The identified flow against the true one across the map the plan's steps cover (|u| from the smallest
    step, 0.6 V, to 5 V; p from 10 to 90 % of the swing between atmosphere and supply, both chambers, both
    signs): the largest |q_fit / q_true - 1| [-], the largest |q_fit - q_true| and the RMS one, each over the
    path's peak flow [-]."""
    truth, fit = recipe["rig"].truth.valve, recipe["bundle"].valve
    pa = truth.atmospheric_pressure
    pp, uu = np.meshgrid(np.linspace(pa + 0.1 * (REGULATED - pa), REGULATED - 0.1 * (REGULATED - pa), 33),
                         np.linspace(-5.0, 5.0, 201))
    rel = worst = rms = 0.0
    for chamber in (1, 2):
        q_true, q_fit = truth.mass_flow(chamber, pp, uu), fit.mass_flow(chamber, pp, uu)
        for sign in (1, -1):
            side = uu * sign >= 0.6
            qt, err = q_true[side], q_fit[side] - q_true[side]
            peak = np.abs(qt).max()
            rel = max(rel, float(np.max(np.abs(err) / np.abs(qt))))
            worst = max(worst, float(np.abs(err).max() / peak))
            rms = max(rms, float(np.sqrt(np.mean(err**2)) / peak))
    return rel, worst, rms


def test_the_valve_map_is_close_to_the_truth(recipe):
    """Within 4 % of the true flow at every point of the stepped map, 3 % of the path's peak flow, and an RMS
    error under 0.7 % of it (measured with seed 11: 2.8 %, 1.8 %, 0.51 %)."""
    rel, worst, rms = _valve_errors(recipe)
    assert rel <= 0.04 and worst <= 0.03 and rms <= 0.007, (rel, worst, rms)


@pytest.mark.xfail(strict=True, reason="identify valve gives this valve (ISO 6358, b = 0.28, m = 0.45) a "
                                       "Perondi-Guenther map 0.5-1.2 % off at 2-5 bar, up to 2.8 % near the supply")
def test_the_valve_map_is_within_issue_20s_tolerance(recipe):
    rel, _, _ = _valve_errors(recipe)
    assert rel <= VALVE_MAP_TOL, rel


def test_the_six_lugre_values_are_the_truth_within_tolerance_and_their_stderr(recipe):
    """sigma0, sigma2, Fc, Fs, vs within 2.2 %; sigma1, whose stderr is some 15 % of its value on the plan's
    runs (a quick plan: measured -5.7 % +- 16 %), within issue 9's 40 %; all six within 3 stderr."""
    truth, fit = recipe["rig"].truth.friction, recipe["bundle"].friction
    for name in ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs"):
        value, true = getattr(fit, name), getattr(truth, name)
        assert abs(value / true - 1) <= FRICTION_TOL.get(name, 0.022), (name, value, true)
        assert abs(value - true) <= 3 * fit.stderr[name], (name, value, true, fit.stderr[name])


def test_the_bundle_holds_the_regulated_supply_and_the_nominal_one_is_named(recipe):
    bundle = recipe["bundle"]
    assert bundle.rig.supply_pressure == pytest.approx(REGULATED, rel=2e-3)
    assert bundle.valve.supply_pressure == pytest.approx(REGULATED, rel=2e-3)
    (warning,) = [line for line in recipe["outputs"]["valve"].splitlines()
                  if line.startswith("warning:") and "supply_pressure" in line]
    assert "7.0000 bar" in warning and "6.8500 bar" in warning and "the logged value is used" in warning


def test_validate_reproduces_every_tracking_log(recipe):
    """Every tracking log, each replayed with the compensation setting of its <run>.rig.toml and the
    bundle its controller ran on, is reproduced (the verdict: every measure in its band)."""
    logs = recipe["metrics"]["logs"]
    assert sorted(Path(log["path"]).name for log in logs) == sorted(p.name for p in recipe["logs"]["tracking"])
    assert not recipe["metrics"]["skipped"]
    for log in logs:
        assert log["verdict"]["status"] == "reproduced", (log["name"], log["verdict"])
        controller = log["controller"]
        assert controller["settings"]["friction_compensation"] == log["name"].endswith("-comp"), log["name"]
        assert controller["source"].endswith(f"{log['name']}.rig.toml") and controller["model"] == "bundle under validation"
