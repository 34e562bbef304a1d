"""Wiring and unit mistakes of a lab's motion logs: refused before the friction fit with one line naming
the log and what the data show, exit 2, an existing bundle untouched. p1/p2 swapped gave exit 0 with
sigma0 = 3e8 N/m and advice to record more speeds.

Each mistake transforms the rig file of short ROS 2 motion logs of two truths: the paper's rig, and a
smaller, heavier cylinder with friction of its own (set here); the checks fire before the fit.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from servopneu.datasets import SensorModel, SyntheticRig, get_rig, motion_runs
from servopneu.datasets.logformat import ROS2_SIGNALS, ros2_rig_toml, write_ros2_log
from servopneu.identify.cli import main
from servopneu.identify.friction import identify_friction
from servopneu.identify.friction.checks import check_force_direction, check_motion_logs
from servopneu.identify.friction.segments import signals_from_frame
from servopneu.plant import Bundle, LuGre, RigGeometry
from servopneu.plant.errors import InputError
from servopneu.plant.files import sha256_file

SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")
SPEED = 0.08
CH1, CH2 = ROS2_SIGNALS["p1"].topic, ROS2_SIGNALS["p2"].topic


def _other_rig() -> SyntheticRig:
    """A 25 mm bore-class cylinder (3.14 cm^2, 0.8 m stroke) carrying 4 kg, with softer, lower friction."""
    rig = RigGeometry(piston_area=3.14e-4, stroke=0.8, dead_volume_1=3.0e-6, dead_volume_2=2.5e-6, moving_mass=4.0,
                      supply_pressure=7.0e5, temperature=293.15)
    truth = Bundle.paper().replace(rig=rig, friction=LuGre(sigma0=8000.0, sigma1=60.0, sigma2=40.0, Fc=20.0,
                                                            Fs=28.0, vs=0.01))
    return SyntheticRig("other", truth, SensorModel.typical(rig.stroke), description="test truth: other cylinder")


@pytest.fixture(scope="module")
def motion_logs(tmp_path_factory) -> dict:
    """Per truth one out-and-back run at 80 mm/s as a ROS 2 log, its run (frame, truth) and rig."""
    root = tmp_path_factory.mktemp("friction-wiring")
    out = {}
    for k, rig in enumerate((get_rig("paper"), _other_rig())):
        span = (0.1, rig.geometry.stroke - 0.1)
        (run,) = motion_runs(rig, speeds=(SPEED,), seed=7 + k, cruise_time=0.5, hold=0.3, lead=0.2, span=span)
        log = write_ros2_log(root / f"{rig.name}.mcap", run.frame[list(("t", *SIGNALS))], seed=40 + k)
        out[rig.name] = {"log": log, "run": run, "rig": rig}
    return out


def _rig_file(path, geometry, *, topics=None, units=None, same_topic=False):
    text = ros2_rig_toml(SIGNALS, rig=geometry, topics=topics, units=units)
    if same_topic:  # [signals.p2] on chamber 1's topic (ros2_rig_toml writes distinct topics only)
        text = text.replace(f'[signals.p2]\ntopic = "{CH2}"', f'[signals.p2]\ntopic = "{CH1}"')
    path.write_text(text)
    return path


AGAINST = (r"the pneumatic force A \(p1 - p2\) - M y'' pushes against the motion: (\d\S*) \+- \S+ N against the "
           r"velocity on average at steady speed \(1 of 1 moving logs\); .* p1 and p2 are swapped, or y is inverted")
#: mistake -> (rig file transform given the stroke, message pattern)
MISTAKES = {
    "p1 and p2 swapped": (lambda L: {"topics": {"p1": CH2, "p2": CH1}}, AGAINST),
    "y inverted": (lambda L: {"units": {"y": (-1.0, L), "y_ref": (-1.0, L)}}, AGAINST),
    "p2 on p1's topic": (lambda L: {"same_topic": True},
                         r"p1 and p2 are the same signal \(identical values on every row\); the rig file maps both to "
                         + re.escape(CH1)),
    "y scale 10x small": (lambda L: {"units": {"y": (0.1, 0.0)}},
                          r"y spans \S+ mm about \S+ m while its reference y_ref spans \S+ mm about \S+ m "
                          r"\(0\.0\d+ x\): expected the position near its reference; one of them has the wrong scale"),
    "pressure scale 2x": (lambda L: {"units": {"p1": (2.0, 0.0), "p2": (2.0, 0.0)}},
                          r"p1 reads up to \S+ bar, above the supply \S+ bar \(the logged ps\) on \d+ % of the samples"),
    "y in mm read as m": (lambda L: {"units": {"y": (1e3, 0.0), "y_ref": (1e3, 0.0)}},
                          r"y on /rig/cylinder/joint_states: values from \S+ to \S+ m lie outside the stroke"),
}


@pytest.mark.parametrize("truth", ("paper", "other"))
@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_a_wiring_mistake_is_refused_before_the_fit(mistake, truth, motion_logs, tmp_path, capsys):
    transform, pattern = MISTAKES[mistake]
    data = motion_logs[truth]
    geometry = data["rig"].geometry
    rig = _rig_file(tmp_path / "rig.toml", geometry, **transform(geometry.stroke))
    bundle = tmp_path / "bundle.json"
    Bundle(geometry, valve=data["rig"].truth.valve).save(bundle)
    digest = sha256_file(bundle)
    assert main(["friction", str(data["log"]), "--rig", str(rig), "-o", str(bundle), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"identify: error: log {data['log']}"), err
    match = re.search(pattern, err[0])
    assert match, err[0]
    if pattern is AGAINST:
        # the force against the motion is the friction itself: the truth's steady-state friction at the
        # cruise speed within 5 % (samples down to half that speed pull it a little below)
        assert float(match.group(1)) == pytest.approx(data["rig"].truth.friction.steady_state(SPEED), rel=0.05)
    assert sha256_file(bundle) == digest


@pytest.mark.parametrize("truth", ("paper", "other"))
def test_the_right_mapping_passes_and_the_force_opposes_friction(truth, motion_logs, tmp_path):
    from servopneu.identify.friction.pipeline import _load

    data = motion_logs[truth]
    rig = _rig_file(tmp_path / "rig.toml", data["rig"].geometry)
    loaded, _ = _load([data["log"]], str(rig), False, None)
    signals = [signals_from_frame(frame, geo, name) for name, frame, geo, _ in loaded]
    check_motion_logs(loaded, signals)   # no error on the sound log
    # and the same signals with the force reversed are refused
    flipped = [dataclasses.replace(s, force=-s.force, friction=-s.friction - 2 * s.mass * s.a) for s in signals]
    with pytest.raises(InputError, match="pushes against the motion"):
        check_force_direction(flipped)


def test_a_frame_in_mm_is_refused_through_the_python_api(motion_logs):
    data = motion_logs["paper"]
    frame = data["run"].frame.copy()
    frame["y"] = frame["y"] * 1e3
    frame.attrs["source"] = "run-in-mm"
    with pytest.raises(InputError, match=r"log run-in-mm: y: values from \S+ to \S+ m lie outside the stroke "
                                         r".*is it in mm\? set scale = 1e-3"):
        identify_friction([frame], data["rig"].geometry)


def test_the_force_balance_offset_does_not_decide_the_direction(motion_logs):
    # a pressure-sensor offset larger than the friction (1 bar on p1 of the other rig: 31 N against 23 N)
    # shifts the force of both directions alike: the moves towards y = 0 then seem pushed by friction, yet
    # the two directions together still show friction opposing the motion
    data = motion_logs["other"]
    frame = data["run"].frame.copy()
    frame["p1"] = frame["p1"] + 1.0e5
    sig = signals_from_frame(frame, data["rig"].geometry, "offset")
    backwards = sig.v < -SPEED / 2
    assert np.mean(-sig.friction[backwards]) < 0
    check_force_direction([sig])
