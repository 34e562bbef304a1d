"""identify valve on three truths (paper PG, ISO 6358, an unseen valve), both log formats, against the
issue's numbers: fit >= 97 % against the TRUE mass flow at the fitted (p, u) of each chamber and
sign, dead zone within 0.05 V of the truth's, the true family chosen; and the controller with the
identified map tracks the paper's polynomial within 20 % of its RMS error with the true map."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from valve_truths import frames_of, true_dead_zone, truth_fit_percent

from servopneu.controller import CascadeController, SensorNoise, closed_loop, tracking_error
from servopneu.identify.cli import main
from servopneu.identify.valve import identify_valve, write_valve_bundle
from servopneu.plant import Bundle, Opening

FIT_LIMIT = 97.0         # % against the true mass flow, per chamber and sign (issue 8)
DEAD_ZONE_TOL = 0.05     # V
TRACKING_TOL = 0.20      # relative RMS increase allowed with the identified map
PATHS = ((1, 1), (1, -1), (2, 1), (2, -1))


@pytest.fixture(scope="module")
def paper_fit(workbench_logs, tmp_path_factory):
    """The paper truth's workbench logs (experiment metadata absent), written into a new bundle."""
    out = tmp_path_factory.mktemp("paper-bundle") / "bundle.json"
    fit = identify_valve(workbench_logs["paper"])
    write_valve_bundle(fit, out)
    return fit, out


@pytest.fixture(scope="module")
def iso_fit(ros2_iso):
    paths, rig_file = ros2_iso
    return identify_valve(paths, rig_file)


@pytest.fixture(scope="module")
def unseen_fit(valve_runs, truths):
    return identify_valve(frames_of(valve_runs["unseen"], truths["unseen"].geometry))


def _check_truth(fit, truth_valve, family):
    points = fit.to_pandas()
    for chamber, sign in PATHS:
        assert truth_fit_percent(truth_valve, points, chamber, sign) >= FIT_LIMIT, (chamber, sign)
    for name, dz in fit.dead_zones.items():
        chamber, sign = {"supply_to_chamber_1": (1, 1), "chamber_1_to_exhaust": (1, -1),
                         "supply_to_chamber_2": (2, -1), "chamber_2_to_exhaust": (2, 1)}[name]
        assert dz == pytest.approx(true_dead_zone(truth_valve.opening, chamber, sign), abs=DEAD_ZONE_TOL), name
    assert fit.family == family


def test_paper_truth_workbench_logs(paper_fit, truths):
    fit, _ = paper_fit
    _check_truth(fit, truths["paper"].truth.valve, "perondi-guenther")
    assert set(fit.record["families"]) == {"perondi-guenther", "iso6358"}
    assert fit.record["families"]["perondi-guenther"]["bic"] < fit.record["families"]["iso6358"]["bic"]


def test_iso_truth_ros2_logs_with_rig_file(iso_fit, truths):
    _check_truth(iso_fit, truths["iso"].truth.valve, "iso6358")
    # b = 0.4 on every path, conductances +-10 % (datasets.rigs.iso_valve_rig)
    for name, path in iso_fit.model.paths.items():
        assert path["b"].value == pytest.approx(0.4, abs=0.03), name
        assert path["C"].value == pytest.approx(truths["iso"].truth.valve.paths[name]["C"].value, rel=0.03), name
        assert path["C"].stderr is not None and path["C"].stderr > 0


def test_unseen_valve(unseen_fit, truths):
    _check_truth(unseen_fit, truths["unseen"].truth.valve, "perondi-guenther")
    assert unseen_fit.model.supply_pressure == 6.0e5


def test_bundle_written_by_the_cli_loads_and_records_the_fit(paper_fit, workbench_logs):
    fit, path = paper_fit
    bundle = Bundle.load(path)
    assert bundle.friction is None and bundle.valve.model == "perondi-guenther"
    rec = bundle.valve.fit
    assert rec["statistics"]["fit_percent"] > 97.0 and rec["covariance"] is not None
    assert [d["path"] for d in rec["data"]] == [str(p) for p in workbench_logs["paper"]]
    assert all(len(d["sha256"]) == 64 and d["segments"] for d in rec["data"])
    assert rec["settings"]["differentiator"]["window_samples"] == 21
    np.testing.assert_allclose(bundle.valve.mass_flow(1, [2e5, 5e5], 5.0), fit.model.mass_flow(1, [2e5, 5e5], 5.0))


def test_cli_replaces_only_the_valve_section(workbench_logs, tmp_path, capsys):
    path = tmp_path / "paper.json"
    Bundle.paper().save(path)
    before = json.loads(path.read_text())
    assert main(["valve", *map(str, workbench_logs["paper"]), "-o", str(path), "--model", "iso6358",
                 "--plots", str(tmp_path / "plots")]) == 0
    out = capsys.readouterr().out
    assert "iso6358" in out and "<- chosen" in out and "valve section written" in out
    after = json.loads(path.read_text())
    assert after["friction"] == before["friction"] and after["rig"] == before["rig"]
    assert after["valve"]["model"] == "iso6358"
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["flow.png", "opening.png", "residuals.png"]


def test_summary_and_points(paper_fit):
    fit, _ = paper_fit
    text = fit.summary()
    assert "perondi-guenther" in text and "dead zone" in text and len(text.splitlines()) < 40
    pts = fit.to_pandas()
    assert {"t", "log", "chamber", "p", "u", "q_measured", "q_fit"} <= set(pts.columns)
    used = [s for s in fit.segments if s["used"]]
    assert used and all({"t0", "t1", "u", "used", "reason"} <= set(s) for s in fit.segments)


def test_tracking_with_the_identified_map(paper_fit, truths):
    truth = truths["paper"].truth
    fit, path = paper_fit
    identified = truth.replace(valve=Bundle.load(path).valve)
    # negative control: a map whose dead zone is 0.3 V off (0.5 V) must fail the same criterion
    wrong = truth.replace(valve=dataclasses.replace(truth.valve, opening=Opening.linear(0.5)))
    errors = []
    for bundle in (truth, identified, wrong):
        res = closed_loop(truth, CascadeController(bundle), "paper-polynomial", t_end=16.0,
                          noise=SensorNoise.typical(), seed=2024, check_stability=False)
        e = tracking_error(res)[res["t"].to_numpy() >= 8.0]
        errors.append(float(np.sqrt(np.mean(e**2))))
    true_rms, identified_rms, wrong_rms = errors
    assert 0 < identified_rms <= (1 + TRACKING_TOL) * true_rms, errors
    assert wrong_rms > (1 + TRACKING_TOL) * true_rms, errors


def test_experiment_record_is_only_a_cross_check(valve_runs, truths):
    # a record that contradicts the signals changes nothing but a warning: the signals decide
    frames = frames_of(valve_runs["unseen"][:1] + valve_runs["unseen"][1:], truths["unseen"].geometry)
    frames[0].attrs["experiment"] = {"kind": "valve-step", "clamp_position": 0.5}
    with pytest.warns(UserWarning, match=r"experiment record says clamped at 0\.5000 m, the position signal 0\.2400 m"):
        fit = identify_valve(frames)
    assert fit.record["settings"]["logs"][0]["clamp_position_m"] == pytest.approx(0.24, abs=1e-4)


def test_supply_pressure_as_logged(valve_runs, truths):
    # the rig file says 7 bar, the logged ps 6 bar (the unseen truth): the map and the bundle's rig use 6 bar
    geo = truths["unseen"].geometry
    wrong = dataclasses.replace(geo, supply_pressure=7.0e5)
    frames = frames_of(valve_runs["unseen"], wrong)
    with pytest.warns(UserWarning, match=r"rig supply_pressure = 7\.0000 bar \(700000 Pa\) differs from the logged ps "
                                         r"6\.000\d bar .* the logged value is used"):
        fit = identify_valve(frames)
    assert fit.model.supply_pressure == pytest.approx(6.0e5, abs=100.0)
    assert fit.rig.supply_pressure == fit.model.supply_pressure
    # without a ps signal the rig's supply is the fallback
    bare = [f.drop(columns="ps") for f in frames_of(valve_runs["unseen"], geo)]
    for f in bare:
        f.attrs.update(rig=geo.to_dict())
    fit = identify_valve(bare)
    assert fit.model.supply_pressure == 6.0e5
    assert "no ps logged" in fit.record["settings"]["supply_pressure"]["source"]
