"""The README's calibration workflow on a foreign ROS 2 rig: ``identify valve ... --rig rig.toml -o b.json``,
then ``identify friction ... --rig rig.toml -o b.json``, then ``identify validate ... --bundle b.json --rig
rig.toml``, with one rig file for all three.

The rig is made here (not the paper's: 21 mm bore, 0.7 m stroke, 3.6 kg, its own valve map with a 0.25 V dead
zone and its own friction) and supplied at 6.5 bar absolute, which its logs' ps records. Its rig file states the
geometry and the mass, and (a) no supply at all, or (b) a nominal supply 2 % off the regulator's. Before the rig
was resolved once for every command, the friction step failed on (a) with "rig.supply_pressure: the bundle's rig
has 650000.0, the given rig 700000.0" (the valve took the logged supply, friction the 7 bar default).

A quick data set: one clamped-piston log (3 amplitudes), three constant-velocity runs, one 5 s tracking run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from servopneu.datasets import SensorModel, SyntheticRig, motion_runs, tracking_runs, valve_steps
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify.cli import main
from servopneu.plant import Bundle, LuGre, Opening, PerondiGuenther, RigGeometry

# the README's workflow end to end, valve then friction then validate: the slow tier
pytestmark = pytest.mark.slow

SUPPLY = 6.5e5
GEOMETRY = {"piston_area": 3.5e-4, "stroke": 0.7, "dead_volume_1": 2.2e-6, "dead_volume_2": 4.0e-6, "moving_mass": 3.6}
#: issue 9's tolerances of the friction values this quick set determines
FRICTION_TOLERANCE = {"sigma0": 0.20, "sigma2": 0.05, "Fc": 0.03}


def _foreign_rig() -> SyntheticRig:
    rig = RigGeometry(**GEOMETRY, supply_pressure=SUPPLY, temperature=293.15)
    branches = ((8.5e-3, 5.5e-3, 3.2e-3), (3.8e-3, 4.6e-3, 1.6e-3), (7.2e-3, 5.2e-3, 2.8e-3), (3.4e-3, 4.1e-3, 2.3e-3))
    valve = PerondiGuenther(Opening.linear(0.25), SUPPLY, rig.atmospheric_pressure, rig.temperature, (-5.0, 5.0),
                            branches=branches)
    friction = LuGre(sigma0=6000.0, sigma1=50.0, sigma2=45.0, Fc=25.0, Fs=33.0, vs=0.015)
    paper = Bundle.paper()
    # the lab's controller knows its geometry and mass, not yet its valve or friction (the paper's nominal ones)
    return SyntheticRig("foreign", paper.replace(rig=rig, valve=valve, friction=friction),
                        SensorModel.typical(rig.stroke), controller_bundle=paper.replace(rig=rig))


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> dict:
    """The foreign rig's ROS 2 logs (no rig record inside: only topics) and the nominal bundle its
    controller ran with."""
    root = tmp_path_factory.mktemp("foreign-rig")
    rig = _foreign_rig()
    runs = {"valve": valve_steps(rig, clamp_positions=(0.3,), amplitudes=(0.8, 2.0, 5.0), margin=0.1,
                                 settle_tolerance=0.02, seed=5),
            "motion": motion_runs(rig, speeds=(0.02, 0.06, 0.2), span=(0.07, 0.63), cruise_time=1.5,
                                  lag_distance=0.03, hold=0.5, lead=0.3, seed=5),
            "tracking": tracking_runs(rig, references=("paper-sine",), compensation=(True,), duration=5.0, seed=5)}
    logs = {kind: [str(write_ros2_log(root / f"{run.name}.mcap", run.frame, seed=k)) for k, run in enumerate(found)]
            for kind, found in runs.items()}
    rig.controller_bundle.save(root / "nominal.json")
    return {"root": root, "rig": rig, "logs": logs, "controller": runs["tracking"][0].experiment["controller"]}


def _rig_file(lab: dict, name: str, **rig: float) -> Path:
    """The lab's rig file: its geometry and mass (and whatever ``rig`` adds), the topics, the controller that
    ran (with the nominal model it compensated with)."""
    values = {**GEOMETRY, **rig}
    text = ("[rig]\n" + "".join(f"{key} = {value!r}\n" for key, value in values.items()) + "\n"
            + ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"),
                            controller={**lab["controller"], "model_bundle": "nominal.json"}))
    path = lab["root"] / name
    path.write_text(text)
    return path


def _workflow(lab: dict, rig: Path, capsys) -> dict:
    """The three commands of the README, one rig file, one bundle; each command's exit status and output."""
    bundle, report = rig.with_suffix(".bundle.json"), rig.with_suffix(".validation")
    logs = lab["logs"]
    out = {}
    for step, args in (("valve", ["valve", *logs["valve"], "--rig", str(rig), "-o", str(bundle)]),
                       ("friction", ["friction", *logs["motion"], "--rig", str(rig), "-o", str(bundle), "--quiet"]),
                       ("validate", ["validate", *logs["tracking"], "--bundle", str(bundle), "--rig", str(rig),
                                     "--out", str(report)])):
        status = main(args)
        printed = capsys.readouterr()
        out[step] = (status, printed.out, printed.err)
        assert status == 0, (step, printed.err)
    return {"out": out, "bundle": Bundle.load(bundle), "metrics": json.loads((report / "metrics.json").read_text())}


def _check_bundle(lab: dict, result: dict) -> None:
    """One bundle of the foreign rig: its geometry, the logged supply in the rig and the valve map, the friction
    truth within issue 9's tolerances, and the replay of the tracking run."""
    truth, bundle = lab["rig"].truth, result["bundle"]
    assert bundle.rig.identity_difference(truth.rig) is None
    assert bundle.rig.supply_pressure == pytest.approx(SUPPLY, rel=1e-3)   # the logged 6.5 bar, never 7
    assert bundle.valve.supply_pressure == pytest.approx(SUPPLY, rel=1e-3)
    for name, tolerance in FRICTION_TOLERANCE.items():
        value, true = getattr(bundle.friction, name), getattr(truth.friction, name)
        assert abs(value / true - 1) < tolerance, (name, value, true)
    conditions = bundle.friction.fit["settings"]["conditions"]
    assert conditions["supply_pressure"] == pytest.approx(SUPPLY, rel=1e-3)
    assert conditions["supply_pressure_source"] == "logged ps (median of 3 logs)"
    (log,) = result["metrics"]["logs"]
    fits = {name: entry["fit_percent"] for name, entry in log["signals"].items()}
    assert fits["y"] > 97.0 and fits["p1"] > 95.0 and fits["p2"] > 95.0, fits


def test_the_workflow_takes_the_logged_supply_when_the_rig_file_states_none(lab, capsys):
    result = _workflow(lab, _rig_file(lab, "no-supply.rig.toml"), capsys)
    _check_bundle(lab, result)
    valve_out = result["out"]["valve"][1]
    assert "supply pressure 6.5" in valve_out
    # the temperature is neither logged nor stated: assumed, and said
    assert "warning: temperature: no T logged and none stated: 293.15 K assumed" in valve_out
    assert result["bundle"].rig.temperature == 293.15


def test_a_nominal_supply_two_percent_off_is_a_warning_naming_both_and_the_workflow_works(lab, capsys):
    nominal = SUPPLY * 1.02
    rig = _rig_file(lab, "nominal.rig.toml", supply_pressure=nominal, temperature=293.15)
    result = _workflow(lab, rig, capsys)
    _check_bundle(lab, result)
    said = re.compile(rf"warning: rig file {re.escape(str(rig))}: \[rig\] supply_pressure = 6\.6300 bar \({nominal:.6g} Pa\) "
                      rf"differs from the logged ps 6\.(4999|5000|5001) bar \(6[45]\d{{4}} Pa\) by 2\.0 %; the logged "
                      rf"value is used$")
    for step in ("valve", "friction"):
        printed = result["out"][step][1]
        assert [line for line in printed.splitlines() if said.search(line)], (step, printed)
    assert not [line for line in result["out"]["valve"][1].splitlines() if "temperature" in line]
    warnings = result["metrics"]["logs"][0]["warnings"]
    assert any("[rig] supply_pressure = 6.6300 bar" in w and "by 2.0 %" in w for w in warnings), warnings
