"""plan.md's recipe for the tracking runs: recorded last, with the controller on the calibrated bundle, and
what the rig file must name when they were recorded otherwise."""

from __future__ import annotations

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
