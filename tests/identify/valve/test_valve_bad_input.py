"""Bad input to ``identify valve``: one line, exit 2, no bundle written, an existing bundle untouched (sha256)."""

from __future__ import annotations

import pytest

from servopneu.datasets import motion_runs
from servopneu.datasets.logformat import write_log
from servopneu.identify.cli import main
from servopneu.plant import Bundle
from servopneu.plant.files import sha256_file


@pytest.fixture(scope="module")
def paper_frame(valve_runs):
    return valve_runs["paper"][0].frame


def _write(tmp_path, name, frame, truths):
    path = tmp_path / f"{name}.mcap"
    write_log(path, frame.reset_index(drop=True), truths["paper"].geometry, {"kind": "valve-step"})
    return path


def _bad(frame, kind, truths, valve_runs):
    f = frame.copy()
    if kind == "moving":
        t = f["t"].to_numpy()
        f["y"] = f["y"] + (t > 5.0) * 1.5e-3              # the clamp slips 1.5 mm at t = 5 s
    elif kind == "saturated":
        f["p1"] = f["p1"].clip(upper=6.0e5)                # a 6 bar sensor on a 7 bar supply
    elif kind == "one-sign":
        steps = valve_runs["paper"][0].experiment["steps"]  # (only to build the bad log)
        a, b = next((s["t_start"], s["t_end"]) for s in steps if s["role"] == "step" and s["u"] > 0)
        f = f[(f["t"] >= a) & (f["t"] < b)]
        f["t"] = f["t"] - f["t"].iloc[0]
    elif kind == "short":
        f = f.iloc[:40]
    return f


CASES = {
    "moving": r"the piston is not clamped: y moves 1\.5\d+ mm from its initial 0\.3\d+ m, first at t = 5\.0\d\d s",
    "saturated": r"p1 is saturated: it stays at its maximum 6\.0000 bar",
    "one-sign": r"steps of one sign only: every usable step has u > 0",
    "short": r"40 samples: too short to differentiate",
}


@pytest.mark.parametrize("kind", list(CASES))
def test_bad_log_exits_2_and_leaves_the_bundle(kind, paper_frame, truths, valve_runs, tmp_path, capsys):
    log = _write(tmp_path, kind, _bad(paper_frame, kind, truths, valve_runs), truths)
    bundle = tmp_path / "bundle.json"
    Bundle.paper().save(bundle)
    digest = sha256_file(bundle)
    assert main(["valve", str(log), "-o", str(bundle)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("identify: error: ")
    assert str(log) in err[0]
    import re
    assert re.search(CASES[kind], err[0]), err[0]
    assert sha256_file(bundle) == digest
    # and no bundle is created where there was none
    fresh = tmp_path / "new.json"
    assert main(["valve", str(log), "-o", str(fresh)]) == 2
    assert not fresh.exists()


def test_motion_log_is_refused_as_such(truths, tmp_path, capsys):
    (run,) = motion_runs("paper", speeds=(0.1,), seed=3, cruise_time=0.5, hold=0.3, lead=0.2)
    log = tmp_path / "motion.mcap"
    write_log(log, run.frame, truths["paper"].geometry, run.experiment)
    assert main(["valve", str(log)]) == 2
    err = capsys.readouterr().err.strip()
    assert "this is a motion log, not a clamped-piston valve-step log" in err and str(log) in err


def test_unknown_model_is_a_usage_error(tmp_path, capsys):
    assert main(["valve", str(tmp_path / "x.mcap"), "--model", "linear"]) == 2
    assert "invalid choice" in capsys.readouterr().err
