"""``identify friction`` end to end on ROS 2 logs with a rig file (no workbench metadata), against a
friction truth set in tests/identify/friction/friction_data.py, and its bad-input behaviour.

The full acceptance (three truths, one stick-slipping, both log formats, more data) is
``scripts/friction_acceptance.py``: minutes, too long for the suite.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from friction_data import STIFF, TOLERANCE, stiff_rig, stiff_ros2, stiff_runs  # noqa: F401  (fixtures)

from servopneu.datasets import valve_steps
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.identify.cli import main
from servopneu.identify.friction import identify_friction
from servopneu.identify.friction.diagnostics import passivity_warning
from servopneu.plant import Bundle, LuGre, RigGeometry
from servopneu.plant.errors import InputError

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = pytest.mark.heavy


@pytest.fixture(scope="session")
def cli_run(stiff_ros2: dict, stiff_rig, shared_data) -> dict:
    """One CLI run on all the stiff rig's ROS 2 logs into a bundle that already has a valve section
    (shared by the session's workers and, with SERVOPNEU_TEST_DATA, by the slow tier: the logs are
    seeded, so the same bytes every session)."""
    def build(out: Path) -> None:
        bundle = out / "bundle.json"
        Bundle(stiff_rig.truth.rig, valve=Bundle.paper().valve).save(bundle)
        (out / "before.json").write_bytes(bundle.read_bytes())
        args = ["friction", *map(str, stiff_ros2["logs"]), "--rig", str(stiff_ros2["rig"]), "-o", str(bundle),
                "--plots", str(out / "plots"), "--asymmetric", "--quiet"]
        (out / "status.txt").write_text(str(main(args)))

    inputs = {"logs": [hashlib.sha256(p.read_bytes()).hexdigest() for p in [*stiff_ros2["logs"], stiff_ros2["rig"]]],
              "command": "friction --plots --asymmetric --quiet"}
    out = shared_data.built("friction-cli-stiff", inputs, build)
    return {"status": int((out / "status.txt").read_text()), "bundle": out / "bundle.json",
            "before": json.loads((out / "before.json").read_text()), "plots": out / "plots"}


def test_cli_recovers_the_truth_within_the_issue_tolerances(cli_run: dict, capsys) -> None:
    assert cli_run["status"] == 0
    friction = Bundle.load(cli_run["bundle"]).friction
    for name, tol in TOLERANCE.items():
        value, true, se = getattr(friction, name), getattr(STIFF, name), friction.stderr[name]
        assert abs(value / true - 1) < tol, f"{name} = {value:g}, truth {true:g}"
        assert abs(value - true) < 3 * se, f"{name} = {value:g} +- {se:g}, truth {true:g}"


def test_cli_keeps_the_valve_section_and_records_the_fit(cli_run: dict) -> None:
    after = json.loads(cli_run["bundle"].read_text())
    assert after["valve"] == cli_run["before"]["valve"] and after["rig"] == cli_run["before"]["rig"]
    fit = after["friction"]["fit"]
    assert fit["covariance"]["parameters"] == ["sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs"]
    assert len(fit["data"]) == 9 and all(len(d["sha256"]) == 64 for d in fit["data"])
    assert any(d["segments"] for d in fit["data"])
    assert sorted(p.name for p in cli_run["plots"].iterdir()) == [
        "friction_dynamic.png", "friction_map.png", "friction_presliding.png"]


def test_asymmetric_maps_each_direction(cli_run: dict) -> None:
    static = json.loads(cli_run["bundle"].read_text())["friction"]["fit"]["settings"]["static"]
    for direction in ("positive", "negative"):
        assert static[direction]["Fc"]["value"] == pytest.approx(STIFF.Fc, rel=TOLERANCE["Fc"])
        assert static[direction]["sigma2"]["value"] == pytest.approx(STIFF.sigma2, rel=TOLERANCE["sigma2"])


@pytest.mark.slow
def test_two_processes_give_the_serial_fit(cli_run: dict, stiff_ros2: dict, tmp_path: Path) -> None:
    """The sigma1 starts on 2 local processes (issue 12): the same numbers. A second full identification
    (about 25 s of CPU): the slow tier; the executors themselves are compared on small tasks in
    test_executor.py, test_batch.py and validate/test_montecarlo.py."""
    bundle = tmp_path / "bundle.json"
    args = ["friction", *map(str, stiff_ros2["logs"]), "--rig", str(stiff_ros2["rig"]), "-o", str(bundle),
            "--asymmetric", "--quiet", "--jobs", "2"]
    assert main(args) == 0
    serial = json.loads(cli_run["bundle"].read_text())["friction"]
    parallel = json.loads(bundle.read_text())["friction"]
    assert parallel["parameters"] == serial["parameters"]
    assert parallel["fit"]["covariance"] == serial["fit"]["covariance"]


def test_passivity_is_checked() -> None:
    assert passivity_warning(STIFF) is None
    message = passivity_warning(LuGre.canudas1995())      # the classic 1995 set is not passive (docs/explanation/pitfalls.md#in-the-literature)
    assert message.startswith("not passive: sigma2 = 0.4 N s/m")


def _bad_cli(args: list[str], bundle: Path, capsys) -> str:
    before = bundle.read_bytes() if bundle.exists() else None
    status = main(["friction", *args, "-o", str(bundle), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and err.startswith("identify: error: ")
    assert (bundle.read_bytes() if bundle.exists() else None) == before
    return err


def test_missing_mass_in_the_rig_file_is_an_error(stiff_ros2: dict, tmp_path: Path, capsys) -> None:
    text = "\n".join(line for line in stiff_ros2["rig"].read_text().splitlines()
                     if not line.startswith("moving_mass"))
    rig = tmp_path / "rig.toml"
    rig.write_text(text)
    bundle = tmp_path / "bundle.json"
    Bundle(RigGeometry.paper(), valve=Bundle.paper().valve).save(bundle)
    err = _bad_cli([str(stiff_ros2["logs"][0]), "--rig", str(rig)], bundle, capsys)
    assert "moving_mass" in err and str(rig) in err


def test_implausible_mass_is_an_error(stiff_ros2: dict, tmp_path: Path, capsys) -> None:
    text = stiff_ros2["rig"].read_text()
    rig = tmp_path / "rig.toml"
    rig.write_text("\n".join("moving_mass = 2900.0" if line.startswith("moving_mass") else line
                             for line in text.splitlines()))
    err = _bad_cli([str(stiff_ros2["logs"][0]), "--rig", str(rig)], tmp_path / "new.json", capsys)
    assert "moving_mass" in err and "2900" in err


def test_a_clamped_piston_log_is_refused(stiff_rig, tmp_path: Path, capsys) -> None:
    run = valve_steps(stiff_rig, clamp_positions=(0.5,), amplitudes=(2.0,), seed=2, max_hold=1.0)[0]
    log = write_ros2_log(tmp_path / "valve.mcap", run.frame, seed=1)
    rig = tmp_path / "rig.toml"
    rig.write_text(ros2_rig_toml(tuple(c for c in run.frame.columns if c != "t"), rig=stiff_rig.truth.rig))
    bundle = tmp_path / "bundle.json"
    Bundle(stiff_rig.truth.rig, valve=Bundle.paper().valve).save(bundle)
    err = _bad_cli([str(log), "--rig", str(rig)], bundle, capsys)
    assert "no motion" in err and "clamped" in err


def test_logs_at_rest_are_refused_from_python() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0, 5, 1e-3)
    frame = pd.DataFrame({"t": t, "y": 0.3 + 2e-5 * rng.normal(size=t.size), "p1": 4e5 + 300 * rng.normal(size=t.size),
                          "p2": 4e5 + 300 * rng.normal(size=t.size)})
    with pytest.raises(InputError, match="no motion"):
        identify_friction([frame], RigGeometry.paper())
    with pytest.raises(InputError, match="moving_mass: 0.001 kg is not plausible"):
        identify_friction([frame], RigGeometry.paper().replace(moving_mass=0.001))
