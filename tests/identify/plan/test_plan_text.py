"""plan.md's recipe: the tracking runs recorded last, with the controller on the calibrated bundle, and what
the rig file must name when they were recorded otherwise; its identify commands, which name every run's log;
the quick plan (``identify plan --quick``)."""

from __future__ import annotations

import json
import re
import shlex

import pytest

from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify.plan import make_plan
from servopneu.identify.plan.write import plan_markdown
from servopneu.plant import RigGeometry


def test_plan_md_says_when_to_record_the_tracking_runs(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text(ros2_rig_toml(("y", "p1", "p2", "u", "y_ref"), rig=RigGeometry.paper().replace(stroke=0.6, supply_pressure=6.0e5),
                                 controller={"KD": 40.0, "lambda": 20.0}))
    text = plan_markdown(make_plan(rig, only="valve,tracking"))
    tracking = text[text.index("### tracking"):]
    assert text.index("### valve") < text.index("### tracking")
    assert "Record these last, with the calibrated controller: after `identify valve` and `identify friction`" in tracking
    assert "model_bundle" in tracking and "<run>.rig.toml" in tracking
    assert "- [ ] valve and friction identified: bundle.json holds both sections" in tracking
    # the recipe comes before the runs it is about
    assert tracking.index("Record these last") < tracking.index("| # | run |")


def _commands(text: str) -> list[list[str]]:
    return [shlex.split(c, comments=True) for c in re.findall(r"^Then[^`\n]*: `(identify [^`]+)`", text, flags=re.M)]


def _rig(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text(ros2_rig_toml(("y", "p1", "p2", "u", "y_ref"), rig=RigGeometry.paper(),
                                 controller={"KD": 40.0, "lambda": 20.0}))
    return rig


@pytest.mark.parametrize("quick", [False, True])
def test_plan_md_commands_name_every_run_once_and_run_as_written(tmp_path, quick):
    """Each identify command of plan.md names its logs one by one (a shell pattern would also read an older
    plan's recordings left in the folder): valve its runs, friction the motion and presliding runs, validate
    the tracking runs; every run once, and nothing but the plan's runs."""
    plan = make_plan(_rig(tmp_path), quick=quick)
    commands = _commands(plan_markdown(plan))
    assert [c[1] for c in commands] == ["valve", "friction", "validate"]
    for command, experiments in zip(commands, (("valve",), ("motion", "presliding"), ("tracking",))):
        assert [a for a in command if a.endswith(".mcap")] == [f"{r.name}.mcap" for r in plan.runs
                                                                if r.experiment in experiments]
        assert not any(ch in a for a in command for ch in "*?[") and "..." not in command
    assert commands[0][-4:] == ["--rig", str(tmp_path / "rig.toml"), "-o", "bundle.json"]
    assert commands[2][-4:] == ["--bundle", "bundle.json", "--out", "validation"]


def test_presliding_alone_has_its_own_friction_command(tmp_path):
    plan = make_plan(_rig(tmp_path), only="presliding")
    (command,) = _commands(plan_markdown(plan))
    assert command[:2] == ["identify", "friction"]
    assert [a for a in command if a.endswith(".mcap")] == [f"{r.name}.mcap" for r in plan.runs]


def test_the_quick_plan_is_a_short_session_and_options_still_apply(tmp_path, capsys):
    from servopneu.identify.cli import main

    rig = _rig(tmp_path)
    full, quick = make_plan(rig), make_plan(rig, quick=True)
    assert quick.duration < 0.5 * full.duration
    assert sum(r.experiment == "motion" for r in quick.runs) == 7
    assert [r.name for r in quick.runs if r.experiment == "valve"] == [r.name for r in full.runs
                                                                        if r.experiment == "valve"]
    assert make_plan(rig, quick=True, cruise_time=4.0).settings.cruise_time == 4.0
    assert make_plan(rig, quick=True, cruise_time=None).settings.cruise_time == quick.settings.cruise_time
    assert main(["plan", "--rig", str(rig), "--out", str(tmp_path / "plan"), "--quick", "--only", "motion"]) == 0
    record = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert record["settings"]["motion_speeds"] == 7 and record["settings"]["cruise_time"] == 2.0
    assert len(record["runs"]) == 7
    capsys.readouterr()
