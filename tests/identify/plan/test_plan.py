"""make_plan / identify plan: sizing from the rig file, hardware limits on short strokes and low supply,
one-line errors (exit 2), the files written (atomic, other files kept)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from servopneu.datasets import valve_steps
from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify.cli import main
from servopneu.identify.logs import read_log
from servopneu.identify.plan import PlanError, make_plan
from servopneu.identify.plan.valve import chamber_time_constant, conservative_flow
from servopneu.plant import Bundle, RigGeometry


def _rig_file(tmp_path, name="rig.toml", **rig):
    text = ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=RigGeometry.paper().replace(**rig), units={"u": (1.0, -5.0)},
                         controller={"KD": 40.0, "lambda": 20.0})
    path = tmp_path / name
    path.write_text(text)
    return path


def _assert_inside(plan):
    lim = plan.limits
    for run in plan.runs:
        f = run.frame
        if "u" in f:
            assert f["u"].abs().max() <= lim["u_max"] + 1e-12, run.name
        else:
            assert lim["y_min"] - 1e-12 <= f["y_ref"].min() and f["y_ref"].max() <= lim["y_max"] + 1e-12, run.name
            assert f["v_ref"].abs().max() <= lim["max_speed"] * (1 + 1e-9), run.name
            # the sampled derivative is the reference's own: y_ref integrates v_ref (trapezoid, 1 ms)
            y = f["y_ref"].to_numpy()
            v = f["v_ref"].to_numpy()
            assert np.max(np.abs(np.diff(y) - 0.5e-3 * (v[1:] + v[:-1]))) < 1e-6, run.name


def test_paper_rig_plan_sizes(tmp_path):
    plan = make_plan(_rig_file(tmp_path))
    _assert_inside(plan)
    assert plan.limits["y_min"] == pytest.approx(0.05) and plan.limits["y_max"] == pytest.approx(0.95)
    valve = [r for r in plan.runs if r.experiment == "valve"]
    assert [r.setup["clamp_position"] for r in valve] == [0.25, 0.75]
    steps = valve[0].record["steps"]
    amps = sorted({abs(s["u"]) for s in steps if s["role"] == "step"})
    assert amps[0] == pytest.approx(0.6) and amps[-1] == 5.0 and len(amps) == 5
    # both signs, each step after a reset of the opposite sign
    for reset, step in zip(steps[::2], steps[1::2]):
        assert reset["role"] == "reset" and step["role"] == "step" and reset["u"] == -math.copysign(5.0, step["u"])
    motion = [r for r in plan.runs if r.experiment == "motion"]
    speeds = [r.record["speed"] for r in motion]
    assert speeds[0] == 0.002 and speeds[-1] == 0.5 and len(speeds) == 12
    ratios = np.diff(np.log(speeds))
    assert np.allclose(ratios, ratios[0], rtol=1e-3)  # log-spaced: dense at low speed
    for r in motion:  # every move keeps a measuring window after its catch-up
        for seg in r.record["segments"]:
            assert seg["t_cruise_end"] - seg["t_measure_start"] >= plan.settings.min_measure_time - 1e-9
    pres = [r for r in plan.runs if r.experiment == "presliding"]
    assert min(r.record["amplitude"] for r in pres) < 1e-3 <= max(r.record["amplitude"] for r in pres)
    steps = [r for r in pres if r.record.get("test") == "steps"]
    assert [r.name for r in steps] == ["presliding-steps-0100um", "presliding-steps-0300um"]
    for r in steps:  # 16 steps up and back about mid-stroke, each rising in 20 ms, holding 0.6 s
        y = r.frame["y_ref"].to_numpy() - r.record["centre"]
        assert r.setup["y0"] == r.record["centre"] == pytest.approx(0.5)
        assert y.min() == pytest.approx(0.0, abs=1e-12) and y.max() == pytest.approx(r.record["amplitude"])
        rises = np.flatnonzero(np.diff((y > 0.5 * r.record["amplitude"]).astype(int)) != 0)
        assert rises.size == 16 and np.allclose(np.diff(rises), 620, atol=1)
        # the smooth step (eq. 55): velocity peaks at 2.1875 amplitude / rise
        assert r.frame["v_ref"].abs().max() == pytest.approx(2.1875 * r.record["amplitude"] / 0.02, rel=1e-3)
    assert [r.name for r in plan.runs if r.experiment == "tracking"] == [
        "tracking-paper-polynomial-nocomp", "tracking-paper-polynomial-comp", "tracking-paper-sine-nocomp",
        "tracking-paper-sine-comp"]


def test_hold_formula_against_the_simulated_settling():
    """tau = V (ps - p_atm)/(R T q) with the conservative flow; 1.5 tau within 0.8-2.5 x the time the paper
    rig's pressures take to come within 0.5 % (datasets.valve_steps' hold-until-settled)."""
    rig = RigGeometry.paper()
    from servopneu.identify.plan import PlanSettings

    s = PlanSettings()
    q = conservative_flow(s, rig.supply_pressure, 5.0)
    assert q == pytest.approx(1.185 * 420 / 60e3)  # rated flow as mass, full opening, 7 bar
    assert conservative_flow(s, 3.5e5, 2.6) == pytest.approx(q * 0.5 * 0.5)
    assert conservative_flow(s, rig.supply_pressure, 0.1) == 0.0
    run = valve_steps("paper", clamp_positions=(0.25,), amplitudes=(0.6, 1.2, 2.6), seed=0)[0]
    volume = max(rig.volumes(0.25))
    for st in run.experiment["steps"]:
        if st["role"] != "step":
            continue
        settled = st["t_settled"] - st["t_start"]
        hold = 1.5 * chamber_time_constant(rig, volume, conservative_flow(s, rig.supply_pressure, st["u"]))
        assert 0.8 <= hold / settled <= 2.5, (st["u"], hold, settled)


@pytest.mark.parametrize("stroke", [0.3, 0.25])
def test_short_strokes_stay_inside(tmp_path, stroke):
    plan = make_plan(_rig_file(tmp_path, stroke=stroke), only=["motion", "tracking", "presliding"])
    _assert_inside(plan)
    assert plan.limits["y_max"] == pytest.approx(0.95 * stroke)
    speeds = [r.record["speed"] for r in plan.runs if r.experiment == "motion"]
    assert speeds[-1] < 0.5  # capped by the stroke, and said so
    assert any("fastest" in n for n in plan.notes)


def test_stroke_too_short_for_the_slowest_ramp(tmp_path, capsys):
    rig = _rig_file(tmp_path, stroke=0.2)
    with pytest.raises(PlanError, match=r"\[rig\] stroke: the slowest ramp \(2 mm/s\) needs 0\.196 m.*found 0\.18 m"):
        make_plan(rig, only="motion")
    assert main(["plan", "--rig", str(rig), "--out", str(tmp_path / "out"), "--only", "motion"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "longer stroke" in err[0] and "KD or lambda" in err[0]
    make_plan(rig, only="valve,tracking")  # the valve steps and the paper's references still fit


def test_low_supply(tmp_path, capsys):
    low = _rig_file(tmp_path, supply_pressure=1.6e5)  # A (ps - p_atm) = 25 N < 3 x 38.5 N
    with pytest.raises(PlanError, match=r"\[rig\] supply_pressure = 160000 Pa.*raise the supply to at least 3\.77e\+05"):
        make_plan(low, only="motion")
    with pytest.raises(PlanError, match=r"\[rig\] supply_pressure .* at least 1e\+05 Pa"):
        make_plan(_rig_file(tmp_path, "lower.toml", supply_pressure=1.5e5), only="valve")
    plan = make_plan(_rig_file(tmp_path, "ok.toml", supply_pressure=4.0e5))
    _assert_inside(plan)
    # tau ~ (ps - p_atm) / q and q ~ ps below 7 bar
    pa = RigGeometry.paper().atmospheric_pressure
    ratio = (4e5 - pa) / (7e5 - pa) / (4 / 7)
    paper = make_plan(_rig_file(tmp_path, "paper.toml"), only="valve")
    for low_step, step in zip(plan.runs[0].record["steps"], paper.runs[0].record["steps"]):
        assert low_step["tau"] == pytest.approx(ratio * step["tau"], rel=1e-4)
    assert main(["plan", "--rig", str(low), "--out", str(tmp_path / "o")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_max_speed_and_command_range(tmp_path):
    plan = make_plan(_rig_file(tmp_path), max_speed=0.3, u_max=4.0, dead_zone_guess=0.3)
    _assert_inside(plan)
    assert plan.limits["u_max"] == 4.0 and max(abs(s["u"]) for s in plan.runs[0].record["steps"]) == 4.0
    assert min(abs(s["u"]) for s in plan.runs[0].record["steps"]) == pytest.approx(0.7)
    assert any("paper-sine: omega" in n for n in plan.notes) and any("rise time" in n for n in plan.notes)
    # the valve the steps were sized for is said, as given (the plan's defaults are the paper's valve)
    assert "valve steps sized for a dead zone of 0.3 V, commands within +-4 V and a rated flow of 420 L/min " \
           "(--dead-zone, --u-max, --nominal-flow)" in plan.notes
    assert not any("valve steps" in n for n in make_plan(_rig_file(tmp_path), only="motion").notes)


@pytest.mark.parametrize("options, message", [
    ({"dead_zone_guess": 6.0}, "plan dead_zone_guess"),
    ({"max_speed": -1.0}, "plan max_speed"),
    ({"only": "valve,motoin"}, "did you mean 'motion'|closest.*motion|'motion'"),
    ({"stroke_margn": 0.1}, "stroke_margin"),
    ({"stroke_margin": 0.6}, r"\[rig\] stroke = 1 m leaves nothing"),
    ({"presliding_amplitudes": (0.5,)}, "presliding_amplitudes"),
    ({"presliding_step_amplitudes": (0.6,)}, r"presliding_step_amplitudes: 0\.6 m above mid-stroke"),
    ({"presliding_step_amplitudes": (-1e-4,)}, "presliding_step_amplitudes"),
    ({"presliding_step_rise": 1e-4}, r"presliding_step_rise: 0\.0001 m in 0\.0001 s peaks at 2\.19 m/s"),
    ({"presliding_steps": 0}, "presliding_steps: expected an integer >= 1"),
])
def test_bad_settings_one_line(tmp_path, options, message):
    with pytest.raises(PlanError, match=message) as info:
        make_plan(_rig_file(tmp_path), **options)
    assert "\n" not in str(info.value)


def test_bad_rig_file_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\nstrok = 1.0\n")
    assert main(["plan", "--rig", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stroke" in err[0]


def test_files_written(tmp_path, capsys):
    rig = _rig_file(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["plan", "--rig", str(rig), "--out", str(out), "--only", "valve,tracking"]) == 0
    printed = capsys.readouterr().out
    assert "valve-clamp-250mm" in printed and "-> identify validate" in printed
    assert (out / "notes.txt").read_text() == "mine"
    names = sorted(p.name for p in out.iterdir())
    assert "plan.md" in names and "valve-clamp-750mm.mcap" in names and "tracking-paper-sine-comp.csv" in names
    assert not [n for n in names if n.startswith(".") or n.endswith(".tmp")]  # atomic: no leftovers
    csv = pd.read_csv(out / "valve-clamp-250mm.csv")
    assert list(csv.columns) == ["t", "u"]
    ref = pd.read_csv(out / "tracking-paper-polynomial-comp.csv")
    assert list(ref.columns) == ["t", "y_ref", "v_ref", "a_ref", "j_ref"]
    # the MCAP has the same command on the rig file's topic, in its raw unit (u + 5 V), read back through it
    frame = read_log(out / "valve-clamp-250mm.mcap", rig, require=("u",))
    np.testing.assert_allclose(frame["u"].to_numpy(), csv["u"].to_numpy(), atol=1e-9)
    # a reference run: y_ref on the rig file's topic (read back through it), derivatives beside it
    ref_log = read_log(out / "tracking-paper-polynomial-comp.mcap", rig, require=("y_ref",))
    np.testing.assert_allclose(ref_log["y_ref"].to_numpy(), ref["y_ref"].to_numpy(), atol=1e-8)
    from mcap.reader import make_reader

    with open(out / "tracking-paper-polynomial-comp.mcap", "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert topics == {"/rig/reference/position", *(f"/rig/reference/position/{c}" for c in ("v_ref", "a_ref", "j_ref"))}
    record = json.loads((out / "plan.json").read_text())
    assert record["format"] == "servopneu.plan/1" and record["limits"]["u_max"] == 5.0
    assert [r["name"] for r in record["runs"]][:2] == ["valve-clamp-250mm", "valve-clamp-750mm"]
    assert record["runs"][0]["record"]["steps"][0]["role"] == "reset"
    text = (out / "plan.md").read_text()
    for expected in ("clamp", "supply regulated", "zeroed", "/rig/valve/command", "identify valve",
                     "identify validate", "| 1 | `valve-clamp-250mm`"):
        assert expected in text, expected


def test_plan_md_of_a_full_plan(tmp_path):
    from servopneu.identify.plan.write import plan_markdown

    text = plan_markdown(make_plan(_rig_file(tmp_path)))
    assert "- [ ] as for motion; the piston at rest at y0" in text
    assert "Then (after the presliding runs): `identify friction motion-0002p00mm_s.mcap" in text
    assert text.count("| ") > 28 and "28 runs" in text


def test_nominal_model_sets_the_catch_up(tmp_path):
    rig = _rig_file(tmp_path)
    paper = make_plan(rig, only="motion")
    strong = Bundle.paper()
    strong = strong.replace(friction=type(strong.friction)(**{**{k: getattr(strong.friction, k) for k in
                            ("sigma0", "sigma1", "sigma2", "vs")}, "Fc": 2 * 32.9, "Fs": 2 * 38.5}))
    sticky = make_plan(rig, only="motion", nominal=strong)
    assert sticky.runs[0].record["catch_up"] > paper.runs[0].record["catch_up"] + 0.05


def test_no_supply_pressure_exit_2(tmp_path, capsys):
    bad = tmp_path / "nosupply.toml"
    bad.write_text("[rig]\nsupply_pressure = 1.0e5\n")  # at or below atmosphere: no supply
    assert main(["plan", "--rig", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "supply_pressure" in err[0] and "above atmospheric" in err[0]
    assert not (tmp_path / "o").exists()  # nothing written for a rig that cannot be planned
