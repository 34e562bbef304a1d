"""Why a replay differs: the verdict per log and the warnings that name what disagrees.

- A rig file whose [controller] gains are not the ones the runs were recorded with: the true
  bundle predicts the plant open loop (50 ms pressure fit >= 97 %) but not the closed loop, and
  validation says the controller that ran differs (not the plant).
- One rig file with ``friction_compensation = true`` for runs recorded without it (and the reverse):
  the uncompensated runs replay at a few percent of their logged error; validation says which
  setting fits, and the runs recorded as the rig file says get no such warning.
- A rig file naming a ``model_bundle`` for runs whose controller ran on the calibrated bundle.
- A run whose tracking error is at the position noise: the RMS ratio is noise, not a test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from servopneu.controller import CascadeController, closed_loop
from servopneu.controller.references import PaperSine
from servopneu.datasets import get_rig, tracking_runs
from servopneu.datasets.logformat import write_log
from servopneu.identify.validate import validate_bundle
from servopneu.identify.validate.verdict import NOT_REPRODUCED, REPRODUCED
from servopneu.plant import Bundle, LuGre

CONTROLLER_DIFFERS = "the controller that ran may differ from the one replayed"


def _rig_file(path, text, changes):
    for old, new in changes.items():
        assert old in text, old
        text = text.replace(old, new)
    path.write_text(text)
    return path


def _by_name(validation):
    return {log.name: log for log in validation.logs}


def _measure(log, name):
    return next(m for m in log.metrics["verdict"]["measures"] if m["name"] == name)


@pytest.fixture(scope="module")
def gains_differ(paper_ros2, tmp_path_factory):
    """Each log with its own rig file (the compensation it ran with) but other gains: doubled KD and
    lambda on one, three times Kp on the other."""
    base = tmp_path_factory.mktemp("gains")
    runs = {"tracking-paper-polynomial-comp": {"KD = 40.0": "KD = 80.0", "lambda = 20.0": "lambda = 40.0"},
            "tracking-paper-sine-nocomp": {"Kp = 150.0": "Kp = 450.0"}}
    results = {}
    for name, changes in runs.items():
        log = paper_ros2.directory / f"{name}.mcap"
        rig = _rig_file(base / f"{name}.toml", log.with_suffix(".rig.toml").read_text(), changes)
        results[name] = (rig, validate_bundle([log], Bundle.load(paper_ros2.truth_path), rig))
    return results


@pytest.mark.parametrize("name", ["tracking-paper-polynomial-comp", "tracking-paper-sine-nocomp"])
def test_other_gains_are_named_as_the_controller_not_the_plant(gains_differ, name):
    rig, validation = gains_differ[name]
    log = validation.logs[0]
    verdict = log.metrics["verdict"]
    assert verdict["status"] == NOT_REPRODUCED
    # the plant is right: the open-loop pressure predictions fit
    for signal in ("p1", "p2"):
        assert _measure(log, f"{signal} 50 ms open-loop fit")["passed"] is True
    failed = [m["name"] for m in verdict["measures"] if m["passed"] is False]
    assert failed and not any("open-loop" in n for n in failed)
    said = [w for w in validation.warnings if CONTROLLER_DIFFERS in w]
    assert len(said) == 1, validation.warnings
    assert said[0].startswith(f"log {log.path}: the bundle predicts the plant open loop")
    assert f"rig file {rig}" in said[0] and "[controller]" in said[0] and "discretisation" in said[0]
    if name.endswith("sine-nocomp"):
        # three times the pressure-loop gain: the replayed loop passes more sensor noise to the command
        assert "x the logged command's noise" in said[0]
    assert not any("looks recorded with" in w for w in validation.warnings)


def test_the_gains_the_runs_ran_with_reproduce_them(paper_ros2):
    logs = [paper_ros2.directory / f"{n}.mcap" for n in ("tracking-paper-polynomial-comp", "tracking-paper-sine-nocomp")]
    validation = validate_bundle(logs, Bundle.load(paper_ros2.truth_path))
    assert [log.metrics["verdict"]["status"] for log in validation.logs] == [REPRODUCED, REPRODUCED]
    assert not any(CONTROLLER_DIFFERS in w or "looks recorded with" in w for w in validation.warnings)
    assert all(line.endswith("(8 measures in their bands)") for line in validation.summary_lines() if "verdict" in line)


@pytest.mark.parametrize("setting", [True, False])
def test_one_rig_file_for_every_log_names_the_setting_that_fits(paper_ros2, tmp_path, setting):
    """``--rig rig.toml`` for all four tracking logs replays every one with that file's setting."""
    text = (paper_ros2.directory / "tracking-paper-sine-nocomp.rig.toml").read_text()
    rig = _rig_file(tmp_path / "rig.toml", text, {} if not setting else
                    {"friction_compensation = false": "friction_compensation = true"})
    ran = "comp" if setting else "nocomp"
    other = "nocomp" if setting else "comp"
    logs = [paper_ros2.directory / f"tracking-paper-{ref}-{c}.mcap" for ref in ("polynomial", "sine") for c in (ran, other)]
    validation = validate_bundle(logs, Bundle.load(paper_ros2.truth_path), rig)
    logs = _by_name(validation)
    fits = f"friction_compensation = {str(not setting).lower()}"
    for ref in ("polynomial", "sine"):
        right, wrong = logs[f"tracking-paper-{ref}-{ran}"], logs[f"tracking-paper-{ref}-{other}"]
        assert right.metrics["verdict"]["status"] == REPRODUCED
        assert not any("looks recorded with" in w for w in right.warnings)
        assert wrong.metrics["verdict"]["status"] == NOT_REPRODUCED
        said = [w for w in wrong.warnings if "looks recorded with" in w]
        assert len(said) == 1 and said[0].startswith(f"log {wrong.path}: ") and f"looks recorded with {fits}" in said[0]
        assert not any(CONTROLLER_DIFFERS in w for w in wrong.warnings)
        # with compensation on, the uncompensated run replays at a few percent of its logged error
        ratio = wrong.metrics["tracking"]["rms_ratio"]
        assert ratio < 0.1 if setting else ratio > 10


def test_a_run_on_the_calibrated_model_is_told_from_its_model_bundle(tmp_path):
    """The rig file names the nominal parameter set (model_bundle) for a run whose controller already
    ran on the calibrated bundle: the replay with the bundle as the model fits, and validation says so."""
    sticky = get_rig("sticky")
    calibrated = dataclasses.replace(sticky, controller_bundle=sticky.truth)
    run = tracking_runs(calibrated, references=("paper-sine",), compensation=(True,), seed=4, duration=8.0)[0]
    experiment = {k: v for k, v in run.experiment.items() if k != "controller_model"}
    log = write_log(tmp_path / f"{run.name}.mcap", run.frame, sticky.truth.rig, experiment)
    Bundle.paper().replace(rig=sticky.truth.rig).save(tmp_path / "nominal.json")
    rig = tmp_path / "rig.toml"
    rig.write_text('[controller]\nfriction_compensation = true\nmodel_bundle = "nominal.json"\n')
    validation = validate_bundle([log], sticky.truth, rig)
    said = [w for w in validation.warnings if "looks recorded with" in w]
    assert len(said) == 1, validation.warnings
    assert "looks recorded with the bundle under validation as the controller's model" in said[0]
    assert said[0].startswith(f"log {log}: ")


def test_a_command_logged_with_the_other_sign_is_named(paper_ros2, tmp_path):
    """``scale = -1`` on u: tracking and closed-loop pressures still fit (the replay never reads u), the
    replayed command fits about -100 %; the verdict lists the command and the warning names its mapping."""
    log = paper_ros2.directory / "tracking-paper-sine-comp.mcap"
    text = log.with_suffix(".rig.toml").read_text()
    rig = _rig_file(tmp_path / "rig.toml", text, {'[signals.u]\ntopic = "/rig/valve/command"\nfield = "data"\n':
                                                  '[signals.u]\ntopic = "/rig/valve/command"\nfield = "data"\n'
                                                  'scale = -1.0\n'})
    validation = validate_bundle([log], Bundle.load(paper_ros2.truth_path), rig)
    result = validation.logs[0]
    assert abs(result.metrics["tracking"]["rms_ratio"] - 1) <= 0.15      # what passed before, with u only in metrics.json
    command = _measure(result, "u fit")
    assert command["passed"] is False and command["value"] < -90
    assert result.metrics["verdict"]["status"] == NOT_REPRODUCED
    assert any(line.startswith("verdict tracking-paper-sine-comp: not reproduced: u fit -1") for line in validation.summary_lines())
    said = [w for w in validation.warnings if "the logged u is the replayed one x -1" in w]
    assert len(said) == 1 and said[0].startswith(f"log {log}: the command:") and "[signals.u]" in said[0]
    assert any(w.startswith(f"log {log}: the replayed command u fits -1") for w in validation.warnings)


def _still_run(rig, amplitude, seed, path):
    """The rig holding 0.4 m against a reference sine of ``amplitude`` [m] inside the bristles' reach:
    the piston does not slide, and the logged tracking error is mostly the position sensor's noise."""
    controller = CascadeController(rig.controller_bundle, friction_compensation=True)
    result = closed_loop(rig.truth, controller, PaperSine(amplitude=amplitude, omega=2.0, centre=0.4), 6.0, 1e-3,
                         rig.sensors.closed_loop_noise(), seed, y0=0.4, check_stability=False)
    frame = rig.sensors.log_closed_loop(result, rig.truth.rig.supply_pressure, np.random.default_rng(seed + 1))
    model = rig.controller_bundle.to_dict()
    model.pop("provenance", None)
    return write_log(path, frame, rig.truth.rig, {"kind": "tracking", "controller": controller.settings(),
                                                  "controller_model": model})


@pytest.mark.parametrize("rig_name, amplitude", [("sticky", 5e-6), ("sticky", 2e-5), ("paper", 5e-6)])
def test_a_tracking_error_at_the_noise_level_is_no_ratio_test(tmp_path, rig_name, amplitude):
    rig = get_rig(rig_name)
    log = _still_run(rig, amplitude, 3, tmp_path / "still.mcap")
    validation = validate_bundle([log], rig.truth)
    result = validation.logs[0]
    tracking, noise = result.metrics["tracking"], result.metrics["noise"]["position_m"]
    assert tracking["logged"]["rms_m"] <= 3 * noise
    assert not any("off the logged one" in w for w in validation.warnings)
    said = [w for w in validation.warnings if "is noise, not a test" in w]
    assert len(said) == 1 and said[0].startswith(f"log {log}: the logged tracking error")
    measure = _measure(result, "simulated tracking RMS")
    assert measure["passed"] is True and "noise" in measure["band"]
    assert result.metrics["verdict"]["status"] != NOT_REPRODUCED
    if rig_name == "sticky":
        # the failure this replaces: the true bundle's ratio is far outside 0.85-1.15 on noise alone
        assert not 0.85 <= tracking["rms_ratio"] <= 1.15


def test_a_replay_that_leaves_the_noise_level_is_not_reproduced(tmp_path):
    """The same still run on the paper rig, validated with half its friction: the replayed piston slides
    away (mm) while the logged one stayed within its noise."""
    rig = get_rig("paper")
    log = _still_run(rig, 5e-6, 3, tmp_path / "still.mcap")
    fr = rig.truth.friction
    weak = rig.truth.replace(friction=LuGre(sigma0=fr.sigma0 / 2, sigma1=fr.sigma1, sigma2=fr.sigma2, Fc=fr.Fc / 2,
                                            Fs=fr.Fs / 2, vs=fr.vs))
    result = validate_bundle([log], weak).logs[0]
    assert result.metrics["verdict"]["status"] == NOT_REPRODUCED
    measure = _measure(result, "simulated tracking RMS")
    assert measure["passed"] is False and measure["value"] > 10 * 3 * result.metrics["noise"]["position_m"]
