"""``identify validate --monte-carlo N`` (issue 12): plants drawn from an IDENTIFIED bundle's fit
covariances predict a tracking-error band that holds the rig's own logged tracking error; with the
covariance scaled by 0 all runs agree; the numbers are the same on 1 process, 2 processes and a
Dask cluster; bad input is one line and exit 2.

The bundles are identified (``identify valve`` + ``identify friction``, as the demo does) from the
quick data sets of two synthetic rigs: the paper's (the embedded default, Perondi-Guenther valve
map: the demo's own bundle) and the iso-valve truth (another valve; its map identified as ISO 6358).
The executors are compared on two runs per log: they are tested for giving the same numbers, not
for the band.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from servopneu.identify import cli
from servopneu.identify.validate import validate_bundle, write_outputs
from servopneu.identify.validate.montecarlo import MonteCarloError, draw_plants
from servopneu.plant import Bundle, FitRecord

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = pytest.mark.heavy

RUNS = 12
#: runs per log of the executor comparisons (serial, 2 processes, Dask): 4 tasks over 2 workers
FEW_RUNS = 2


@pytest.fixture(scope="module")
def rigs(shared_data):
    """rig name -> (its two compensated tracking logs, the bundle identified from its logs)."""
    iso = shared_data.dataset("iso-valve", seed=0, quick=True)
    bundles = {"iso-valve": shared_data.identified(iso)}
    # asked for second: a worker running test_demo.py meanwhile has it ready
    bundles["paper"] = shared_data.demo() / "bundle.json"
    paper = shared_data.default_dataset()
    out = {}
    for name, manifest in (("paper", paper), ("iso-valve", iso)):
        logs = [p for p in manifest.paths("tracking") if p.stem.endswith("-comp")]
        out[name] = (logs, bundles[name])
    return out


@pytest.fixture(scope="module")
def paper_mc(rigs):
    logs, bundle = rigs["paper"]
    return validate_bundle(logs, bundle, monte_carlo=RUNS)


@pytest.mark.parametrize("rig", ["paper", "iso-valve"])
def test_band_contains_the_logged_tracking_error(rigs, paper_mc, rig):
    logs, bundle = rigs[rig]
    validation = paper_mc if rig == "paper" else validate_bundle(logs, bundle, monte_carlo=RUNS)
    draws = validation.settings["monte_carlo"]
    assert draws["sections"]["valve"]["drawn"], draws["sections"]["valve"]   # the record rebuilds the map
    assert draws["rejected"] == 0      # small covariances: no draw leaves the bounds
    for log in validation.logs:
        m = log.metrics["monte_carlo"]
        assert m["runs"] == RUNS and len(m["runs_rms_m"]) == RUNS
        for key in ("rms", "max_abs"):
            dist, logged = m[f"{key}_m"], m["logged"][f"{key}_m"]
            assert dist["p05"] <= logged <= dist["p95"], (log.name, key, dist, logged)
            assert m["inside_band"][key]
            assert dist["p95"] > dist["p05"]        # the draws do spread the prediction
        # the spread is the calibration's: a few % of the tracking error, not a different rig
        assert m["rms_m"]["p95"] / m["rms_m"]["p05"] < 1.3


def test_covariance_scaled_by_zero_gives_the_nominal_replay_every_run(rigs):
    logs, bundle = rigs["paper"]
    validation = validate_bundle(logs[:1], bundle, monte_carlo=8, covariance_scale=0.0)
    log = validation.logs[0]
    runs = np.array(log.metrics["monte_carlo"]["runs_rms_m"])
    assert np.ptp(runs) <= 1e-12
    # scale 0 draws nothing, noise included: each run is the ordinary replay (same seed)
    assert abs(runs[0] - log.metrics["tracking"]["simulated"]["rms_m"]) <= 1e-12
    assert validation.settings["monte_carlo"]["noise"].startswith("the nominal replay's")


@pytest.fixture(scope="module")
def few_serial(rigs):
    logs, bundle = rigs["paper"]
    return validate_bundle(logs, bundle, monte_carlo=FEW_RUNS)


def test_two_processes_give_the_same_numbers(rigs, few_serial):
    logs, bundle = rigs["paper"]
    parallel = validate_bundle(logs, bundle, monte_carlo=FEW_RUNS, jobs=2)
    assert len(parallel.logs) == len(few_serial.logs) == 2
    for a, b in zip(few_serial.logs, parallel.logs):
        assert a.metrics["monte_carlo"]["runs"] == FEW_RUNS
        assert a.metrics["monte_carlo"] == b.metrics["monte_carlo"]     # bit for bit


def test_dask_cluster_gives_the_same_numbers(rigs, few_serial):
    distributed = pytest.importorskip("distributed")
    logs, bundle = rigs["paper"]
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        remote = validate_bundle(logs, bundle, monte_carlo=FEW_RUNS, executor=f"dask://{cluster.scheduler_address}")
    assert len(remote.logs) == 2
    for a, b in zip(few_serial.logs, remote.logs):
        assert a.metrics["monte_carlo"] == b.metrics["monte_carlo"]


def test_outputs_carry_the_distribution(paper_mc, tmp_path):
    written = write_outputs(paper_mc, tmp_path)
    doc = json.loads(written["metrics"].read_text())
    assert doc["settings"]["monte_carlo"]["runs"] == RUNS
    for log in doc["logs"]:
        m = log["monte_carlo"]
        assert set(m) >= {"runs", "draws", "rms_m", "max_abs_m", "logged", "inside_band", "runs_rms_m"}
        assert set(m["rms_m"]) == {"median", "p05", "p95", "min", "max"}
        assert m["draws"]["covariance_scale"] == 1.0 and m["draws"]["rejected"] == 0
    page = written["report"].read_text()
    assert "Monte Carlo: the calibration" in page and "logged inside 5-95 %" in page
    lines = paper_mc.summary_lines()
    assert sum("Monte Carlo 12 runs" in line for line in lines) == len(paper_mc.logs)
    frame = paper_mc.to_pandas()
    assert frame["mc_rms_inside"].all() and (frame["mc_runs"] == RUNS).all()


def _wide_friction_bundle(stderr_fc: float) -> Bundle:
    """The paper's bundle with a friction record whose covariance is diagonal (Fc's stderr given)."""
    paper = Bundle.paper()
    fr = paper.friction
    se = {"sigma0": 45.0, "sigma1": 4.0, "sigma2": 0.5, "Fc": stderr_fc, "Fs": 0.3, "vs": 0.001}
    names = list(se)
    record = FitRecord("test", {}, {n: {"value": getattr(fr, n), "stderr": se[n], "unit": ""} for n in names},
                       {"parameters": names, "matrix": np.diag([se[n] ** 2 for n in names]).tolist()},
                       {"points": 100, "residual_rms": 1.0, "residual_unit": "N"})
    return paper.replace(friction=fr.__class__(**{n: getattr(fr, n) for n in names}, fit=record.to_dict()))


def test_draws_follow_the_covariance():
    bundle = _wide_friction_bundle(0.2)          # Fs - Fc = 5.6 N: 28 stderr, no rejection
    draws = draw_plants(bundle, 3000, 1.0, seed=4)
    assert draws.rejected == 0
    assert not draws.info["sections"]["valve"]["drawn"]     # the paper's valve has no covariance
    x = np.array([[p.friction.sigma0, p.friction.Fc] for p in draws.plants])
    # sample mean within 4 standard errors of the mean, sample stderr within 5 %
    assert abs(x[:, 0].mean() - 4500.0) < 4 * 45.0 / np.sqrt(3000)
    assert abs(x[:, 1].std(ddof=1) / 0.2 - 1) < 0.05
    half = draw_plants(bundle, 3000, 0.25, seed=4)       # scale 1/4: half the stderr
    assert abs(np.std([p.friction.Fc for p in half.plants], ddof=1) / 0.1 - 1) < 0.05


def test_draws_outside_the_bounds_are_rejected_and_counted_not_clipped():
    bundle = _wide_friction_bundle(5.0)          # Fs - Fc = 5.6 N, about 1.1 stderr: ~14 % rejected
    draws = draw_plants(bundle, 400, 1.0, seed=1)
    fc = np.array([p.friction.Fc for p in draws.plants])
    fs = np.array([p.friction.Fs for p in draws.plants])
    assert np.all(fs >= fc)
    assert not np.any(np.isclose(fc, fs, rtol=0, atol=1e-12))   # no draw put on the bound Fs = Fc
    share = draws.rejected / (draws.rejected + 400)
    assert 0.08 < share < 0.22, share        # P(Fs < Fc) = Phi(-5.6 / sqrt(25 + 0.09)) = 13 %
    assert draws.info["rejected"] == draws.rejected
    again = draw_plants(bundle, 400, 1.0, seed=1)
    assert [p.friction for p in again.plants] == [p.friction for p in draws.plants]   # seeded


def _cli(args, capsys):
    status = cli.main(["validate", *map(str, args)])
    return status, capsys.readouterr().err


@pytest.mark.parametrize("extra, message", [
    (["--monte-carlo", "-1"], "--monte-carlo: expected a whole number of runs >= 0, found -1"),
    (["--monte-carlo", "2.5"], "--monte-carlo: invalid int value: '2.5'"),
    (["--monte-carlo", "2", "--covariance-scale", "-0.5"], "--covariance-scale: expected a non-negative"),
    (["--monte-carlo", "2", "--jobs", "0"], "--jobs: expected a whole number of processes >= 1, found 0"),
    (["--monte-carlo", "2", "--executor", "localhost:8786"], "--executor: expected 'dask://HOST:PORT'"),
    (["--monte-carlo", "2", "--jobs", "2", "--executor", "dask://localhost:8786"], "not allowed with argument"),
])
def test_bad_settings_exit_2_with_one_line(rigs, tmp_path, capsys, extra, message):
    logs, bundle = rigs["paper"]
    status, err = _cli([logs[0], "--bundle", bundle, "--out", tmp_path / "v", *extra], capsys)
    assert status == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "v").exists()


def test_bundle_without_covariance_names_the_section(rigs, shared_data, tmp_path, capsys):
    logs, _ = rigs["paper"]
    truth = shared_data.default_dataset().truth_path          # the data set's truth: no fit records
    status, err = _cli([logs[0], "--bundle", truth, "--out", tmp_path / "v", "--monte-carlo", "4"], capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert ("bundle's friction section has no covariance (needed for --monte-carlo); re-identify with identify "
            "friction") in err
    # without --monte-carlo the same bundle validates
    assert cli.main(["validate", str(logs[0]), "--bundle", str(truth), "--out", str(tmp_path / "ok")]) == 0


@pytest.mark.parametrize("runs", [True, 1.5, "4"])
def test_runs_must_be_a_whole_number_from_python(rigs, runs):
    logs, bundle = rigs["paper"]
    with pytest.raises(MonteCarloError, match="--monte-carlo: expected a whole number"):
        validate_bundle(logs[:1], bundle, monte_carlo=runs)


def test_command_prints_the_monte_carlo_line(rigs, tmp_path, capsys):
    logs, bundle = rigs["paper"]
    status, out = cli.main(["validate", str(logs[0]), "--bundle", str(bundle), "--out", str(tmp_path / "v"),
                            "--monte-carlo", "4", "--covariance-scale", "0.5"]), capsys.readouterr().out
    assert status == 0
    line = next(x for x in out.splitlines() if "Monte Carlo" in x)
    assert line.startswith(f"{logs[0].stem}: Monte Carlo 4 runs (covariance x0.5, 0 draws rejected): tracking RMS median")
    doc = json.loads((tmp_path / "v" / "metrics.json").read_text())
    assert doc["logs"][0]["monte_carlo"]["draws"]["covariance_scale"] == 0.5
