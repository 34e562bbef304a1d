"""Wiring and unit mistakes of a lab's clamped-piston logs: one line naming the log and what the data
show, exit 2, no bundle written or changed; never a traceback (the sign inverted, p1/p2 swapped, p2 on
p1's topic gave numpy.linalg.LinAlgError) and never a silent bundle (a +-12 V command written as the
command range, two valves fitted as one, a one-step log).

Each mistake transforms short ROS 2 logs of two truths (the paper's rig and UNSEEN, valve_truths.py)
or their rig file; the checks fire before the fit, so the cases stay fast.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from valve_truths import CLAMPS, frames_of

from servopneu.datasets import SyntheticRig, valve_steps
from servopneu.datasets.logformat import ROS2_SIGNALS, ros2_rig_toml, write_ros2_log
from servopneu.identify.cli import main
from servopneu.identify.valve import ValveDataError, ValveWarning, identify_valve
from servopneu.plant import Bundle
from servopneu.plant.files import sha256_file

SIGNALS = ("y", "p1", "p2", "ps", "u")
TRUTHS = ("paper", "unseen")
CH1, CH2 = ROS2_SIGNALS["p1"].topic, ROS2_SIGNALS["p2"].topic


@pytest.fixture(scope="module")
def short_logs(truths, tmp_path_factory) -> dict:
    """Per truth one short clamped-piston ROS 2 log (two amplitudes, resets at +-5 V) and its rig geometry;
    for the paper's truth also the same run logged in 0-10 V (raw u = u + 5 V)."""
    root = tmp_path_factory.mktemp("valve-wiring")
    out = {}
    for k, name in enumerate(TRUTHS):
        rig = truths[name]
        (run,) = valve_steps(rig, clamp_positions=(0.4 * rig.geometry.stroke,), amplitudes=(0.9, 3.0), seed=5 + k,
                             margin=0.05, max_hold=2.0)
        log = write_ros2_log(root / f"{name}.mcap", run.frame[list(("t", *SIGNALS))], seed=20 + k)
        out[name] = {"log": log, "geometry": rig.geometry, "root": root}
        if name == "paper":
            out["paper"]["raw_0_10"] = write_ros2_log(root / "paper-0-10V.mcap", run.frame[list(("t", *SIGNALS))],
                                                      seed=30, units={"u": (1.0, -5.0)})
    return out


def _rig_file(path, geometry, *, topics=None, units=None, same_topic=False):
    text = ros2_rig_toml(SIGNALS, rig=geometry, topics=topics, units=units)
    if same_topic:  # [signals.p2] on chamber 1's topic (ros2_rig_toml writes distinct topics only)
        text = text.replace(f'[signals.p2]\ntopic = "{CH2}"', f'[signals.p2]\ntopic = "{CH1}"')
    path.write_text(text)
    return path


#: mistake -> (rig file transform, message pattern); {u} is a signed number
MISTAKES = {
    "command sign inverted": ({"units": {"u": (-1.0, 0.0)}},
                              r"positive u empties chamber 1 and fills chamber 2: at u = \+\d\S* V \(t = \S+ s\) p1 "
                              r"falls \S+ bar and p2 rises \S+ bar, and so 100 % of the pressure change in \d+ steps; the "
                              r"command sign or the chamber mapping is inverted"),
    "p1 and p2 swapped": ({"topics": {"p1": CH2, "p2": CH1}},
                          r"positive u empties chamber 1 and fills chamber 2: .* the command sign or the chamber "
                          r"mapping is inverted"),
    "p2 on p1's topic": ({"same_topic": True},
                         r"p1 and p2 are the same signal \(identical values on every row\); the rig file maps both "
                         rf"to {re.escape(CH1)} fluid_pressure"),
    "+-12 V command": ({"units": {"u": (2.4, 0.0)}},
                       r"steps at u = -12, \+12 V about the valve's null; a proportional valve accepts "
                       r"at most \+-10 V about its null"),
    "offset of the wrong sign": ({"units": {"u": (1.0, 5.0)}},
                                 r"the chambers turn at u = 5 V, not at 0 V \(chamber 1 empties at u <= 4\.1 V and "
                                 r"fills at u >= 5\.9 V\): .* set offset = 0 in \[signals\.u\] \(it is 5\)"),
    "p1 gain 30 % high": ({"units": {"p1": (1.3, 0.0)}},
                          r"p1 reads up to \S+ bar, above the supply \S+ bar \(the logged ps\) on \d+ % of the samples"),
}


def _refused(args, log, geometry, tmp_path, capsys) -> str:
    bundle = tmp_path / "bundle.json"
    Bundle.paper().replace(rig=geometry).save(bundle)  # an earlier bundle of this rig: kept as it was
    digest = sha256_file(bundle)
    assert main([*args, "-o", str(bundle)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("identify: error: log "), err
    assert str(log) in err[0]
    assert sha256_file(bundle) == digest
    return err[0]


@pytest.mark.parametrize("truth", TRUTHS)
@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_a_wiring_mistake_is_one_line_naming_the_log(mistake, truth, short_logs, tmp_path, capsys):
    transform, pattern = MISTAKES[mistake]
    data = short_logs[truth]
    rig = _rig_file(tmp_path / "rig.toml", data["geometry"], **transform)
    line = _refused(["valve", str(data["log"]), "--rig", str(rig)], data["log"], data["geometry"], tmp_path, capsys)
    assert re.search(pattern, line), line


def test_the_right_mapping_passes_the_checks(short_logs, tmp_path):
    # the same logs and rig files without the mistake: fitted (the checks do not refuse a sound log)
    for truth in TRUTHS:
        data = short_logs[truth]
        rig = _rig_file(tmp_path / f"{truth}.toml", data["geometry"])
        fit = identify_valve([data["log"]], rig, model="perondi-guenther")
        assert fit.model.command_range == pytest.approx((-5.0, 5.0), abs=0.01)


def test_a_0_10_V_command_without_its_offset_names_the_null(short_logs, tmp_path, capsys):
    data = short_logs["paper"]
    rig = _rig_file(tmp_path / "rig.toml", data["geometry"])
    line = _refused(["valve", str(data["raw_0_10"]), "--rig", str(rig)], data["raw_0_10"], data["geometry"], tmp_path, capsys)
    assert re.search(r"the chambers turn at u = 5 V, not at 0 V .* set offset = -5 in \[signals\.u\] \(it is 0\); "
                     r"a 0-10 V valve has its null at 5 V", line), line


@pytest.mark.parametrize("truth", TRUTHS)
def test_a_one_step_log_names_what_the_map_needs(truth, truths, tmp_path):
    rig = truths[truth]
    (run,) = valve_steps(rig, clamp_positions=(0.5 * rig.geometry.stroke,), amplitudes=(5.0,), seed=3, max_hold=2.0)
    (frame,) = frames_of([run], rig.geometry)
    with pytest.raises(ValveDataError) as info:
        identify_valve([frame])
    msg = str(info.value)
    assert msg.startswith(f"logs {run.name}: supply_to_chamber_1 (u > 0) has steps at 5 V only; ")
    for side in ("chamber_1_to_exhaust (u < 0)", "supply_to_chamber_2 (u < 0)", "chamber_2_to_exhaust (u > 0)"):
        assert f"{side} has steps at 5 V only" in msg
    assert "steps at two or more amplitudes (the opening a(u) and its dead zone)" in msg


def test_a_numerical_failure_of_the_fit_is_an_error_naming_the_data(valve_runs, truths, monkeypatch):
    from servopneu.identify.valve import perondi

    def singular(*_):
        raise np.linalg.LinAlgError("Matrix is not positive definite")

    monkeypatch.setattr(perondi, "_solve_branch", singular)
    frames = frames_of(valve_runs["unseen"][:1], truths["unseen"].geometry)
    with pytest.raises(ValveDataError) as info:
        identify_valve(frames, model="perondi-guenther")
    assert re.match(rf"logs {valve_runs['unseen'][0].name}: the valve map cannot be fitted to these data "
                    r"\(LinAlgError: Matrix is not positive definite\); the paths hold supply_to_chamber_1: \d+ points "
                    r"at 0\.6, 0\.9, 1\.5, 2\.5, 5 V", str(info.value)), str(info.value)


def _scaled(rig: SyntheticRig, factor: float) -> SyntheticRig:
    """The same rig with a valve whose flows are all ``factor`` times the truth's (a larger valve of one type)."""
    valve = rig.truth.valve
    bigger = dataclasses.replace(valve, branches=tuple(tuple(factor * c for c in b) for b in valve.branches))
    truth = rig.truth.replace(valve=bigger)
    return SyntheticRig(f"{rig.name}-x{factor:g}", truth, rig.sensors, controller_bundle=truth)


def _disagreement(fit) -> list[float]:
    (warning,) = [w for w in fit.warnings if w.startswith("the logs disagree about the valve")]
    return [float(x) for x in re.findall(r"\((\d+) % apart", warning)]


def test_two_valves_fitted_as_one_are_named(valve_runs, truths):
    # one log of the paper's valve and one of the ISO 6358 valve (same cylinder), fitted together
    geometry = truths["paper"].geometry
    assert truths["iso"].geometry == geometry
    frames = frames_of([valve_runs["paper"][0], valve_runs["iso"][1]], geometry)
    frames[1].attrs["source"] = "iso-" + frames[1].attrs["source"]
    with pytest.warns(ValveWarning, match="the logs disagree about the valve"):
        fit = identify_valve(frames, model="perondi-guenther")
    (warning,) = [w for w in fit.warnings if w.startswith("the logs disagree")]
    assert frames[0].attrs["source"] in warning and frames[1].attrs["source"] in warning
    assert "two different valves" in warning and max(_disagreement(fit)) >= 10
    # a valve with 12 % more flow on every path than UNSEEN's: the logs disagree by that much on each
    unseen, big = truths["unseen"], _scaled(truths["unseen"], 1.12)
    runs = [valve_steps(r, clamp_positions=(c * r.geometry.stroke,), amplitudes=(0.6, 0.9, 1.5, 2.5, 5.0), seed=4,
                        margin=0.1)[0] for r, c in ((unseen, CLAMPS[0]), (big, CLAMPS[1]))]
    with pytest.warns(ValveWarning, match="the logs disagree about the valve"):
        fit = identify_valve(frames_of(runs, unseen.geometry), model="perondi-guenther")
    apart = _disagreement(fit)
    assert len(apart) == 4 and all(9 <= a <= 15 for a in apart), apart


def test_one_valve_at_two_clamps_agrees(valve_runs, truths):
    fit = identify_valve(frames_of(valve_runs["paper"], truths["paper"].geometry), model="perondi-guenther")
    assert not [w for w in fit.warnings if "disagree" in w], fit.warnings


def test_a_sensor_offset_or_a_wrong_supply_shows_where_the_chambers_settle(short_logs, tmp_path):
    # paper: p1 reads 0.15 bar high (inside the 5 % margin of the range check, so the map is fitted)
    data = short_logs["paper"]
    rig = _rig_file(tmp_path / "offset.toml", data["geometry"], units={"p1": (1.0, 0.15e5)})
    with pytest.warns(ValveWarning, match="settles away from"):
        fit = identify_valve([data["log"]], rig, model="perondi-guenther")
    settle = [w for w in fit.warnings if "settles away from" in w]
    assert len(settle) == 2 and all("chamber 1" in w for w in settle), settle
    for w in settle:
        offset = float(re.search(r"a p1 sensor offset of about ([+-]\S+) bar", w).group(1))
        assert offset == pytest.approx(0.15, abs=0.01)
    # unseen: no ps logged and the rig file's supply 0.4 bar above the 6 bar the chambers reach
    data = short_logs["unseen"]
    geometry = dataclasses.replace(data["geometry"], supply_pressure=data["geometry"].supply_pressure + 0.4e5)
    path = tmp_path / "supply.toml"
    path.write_text(ros2_rig_toml(("y", "p1", "p2", "u"), rig=geometry))
    with pytest.warns(ValveWarning, match="settles away from"):
        fit = identify_valve([data["log"]], path, model="perondi-guenther")
    settle = [w for w in fit.warnings if "settles away from the supply 6.4 bar (the rig's supply_pressure)" in w]
    assert {w.split()[1] for w in settle} == {"1", "2"}, fit.warnings
    for w in settle:
        assert float(re.search(r"sensor offset of about ([+-]\S+) bar", w).group(1)) == pytest.approx(-0.4, abs=0.01)


@pytest.mark.parametrize("truth", ("paper", "unseen"))
def test_logs_far_apart_are_refused(truth, valve_runs, truths):
    # y inverted (an encoder counting from the other end, y' = L - y): the clamps at 0.3 L and 0.7 L swap, so
    # each log's chamber volumes, and its flows, are off by a factor V1(0.7 L) / V1(0.3 L) ~ 2.3, the other way
    # in each log: no pooled map of one valve, and no warning, but an error naming both logs
    geometry = truths[truth].geometry
    frames = frames_of(valve_runs[truth], geometry)
    for f in frames:
        f["y"] = geometry.stroke - f["y"]
    with pytest.raises(ValveDataError) as info:
        identify_valve(frames, model="perondi-guenther")
    msg = str(info.value)
    names = [r.name for r in valve_runs[truth]]
    assert msg.startswith(f"logs {names[0]}, {names[1]}: they disagree about the valve by up to ")
    assert float(re.search(r"by up to (\d+) %", msg).group(1)) > 200
    assert "check y in each log (its sign and unit: the clamp position)" in msg
