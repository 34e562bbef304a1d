"""The run tells the user where they stand: bad --jobs, --executor, -o, --out refused before the work;
what simulate, demo and plan replace (said, or refused without --force); the ``servopneu`` name."""

from __future__ import annotations

import json
import socket
import sys
import tomllib
from pathlib import Path

import pytest

from servopneu.datasets import DatasetFile, DatasetManifest
from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.datasets.simulate import dataset_replacement
from servopneu.identify.cli import main
from servopneu.identify.outputs import (
    OutputError,
    demo_replacement,
    interrupted_state,
    plan_replacement,
    snapshot,
)
from servopneu.plant import Bundle, RigGeometry

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_servopneu_is_installed_beside_identify_and_messages_use_the_name_typed(monkeypatch, capsys):
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert scripts["servopneu"] == scripts["identify"] == "servopneu.identify.cli:main"
    for name in ("servopneu", "identify"):
        monkeypatch.setattr(sys, "argv", [f"/usr/local/bin/{name}"])
        assert main(["friction", "missing.mcap", "--jobs", "0"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"{name}: error: argument --jobs:") and f"see '{name} friction --help'" in err
    monkeypatch.setattr(sys, "argv", ["/x/__main__.py"])   # python -m servopneu.identify
    assert main(["friction", "missing.mcap", "--jobs", "x"]) == 2
    assert capsys.readouterr().err.startswith("identify: error:")


@pytest.mark.parametrize("make_args, expected", [
    (lambda d: ["friction", "missing.mcap", "--jobs", "0"], "argument --jobs: expected a whole number of processes >= 1, found 0"),
    (lambda d: ["validate", "missing.mcap", "--bundle", "b.json", "--out", str(d), "--jobs", "-3"], "argument --jobs"),
    (lambda d: ["friction", "missing.mcap", "--executor", "tcp://host:1"], "argument --executor: expected 'dask://HOST:PORT'"),
    (lambda d: ["friction", "missing.mcap", "--executor", f"dask://127.0.0.1:{_free_port()}"], "no Dask scheduler answers at tcp://127.0.0.1:"),
    (lambda d: ["friction", "missing.mcap", "-o", str(d)], "is a folder, expected a bundle file"),
    (lambda d: ["valve", "missing.mcap", "-o", str(d / "not-a-bundle.json")], "format: missing"),
    (lambda d: ["validate", "missing.mcap", "--bundle", "b.json", "--out", str(d / "a-file")], "is a file, expected a folder"),
    (lambda d: ["plan", "--rig", "missing.toml", "--out", str(d / "a-file" / "sub")], "is a file, not a folder"),
    (lambda d: ["simulate", "--out", str(d / "a-file")], "is a file, expected a folder"),
])
def test_bad_outputs_and_executors_are_refused_before_the_work(tmp_path, capsys, make_args, expected):
    """The log does not exist: a command that started its work would fail on it; these fail on the
    option, in one line, exit 2."""
    (tmp_path / "not-a-bundle.json").write_text("{}", encoding="utf-8")
    (tmp_path / "a-file").write_text("x", encoding="utf-8")
    assert main(make_args(tmp_path)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "missing.mcap" not in err and "Traceback" not in err


def test_an_existing_bundle_is_checked_to_load_before_the_work(tmp_path, capsys):
    path = Bundle.paper().save(tmp_path / "b.json")
    assert main(["valve", "missing.mcap", "-o", str(path)]) == 2
    assert "missing.mcap" in capsys.readouterr().err     # the bundle passed; the work then stops on the log


# ---------------------------------------------------------------------------------------------
# simulate: another data set's truth and manifest


def _dataset(directory: Path, rig: str = "paper", seed: int = 0) -> DatasetManifest:
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "run-1.mcap").write_bytes(b"log")
    (directory / "run-1.rig.toml").write_text("[rig]\n", encoding="utf-8")
    (directory / "truth.json").write_text("{}", encoding="utf-8")
    files = (DatasetFile("run-1.mcap", "valve-step", "0" * 64, 3, 1.0, 10, "run-1.rig.toml", "1" * 64),)
    manifest = DatasetManifest(directory, rig, seed, ("valve-step",), "ros2", True, {}, files, "truth.json", "2" * 64)
    manifest.save()
    return manifest


def test_simulate_refuses_another_data_set_and_replaces_it_with_force(tmp_path):
    _dataset(tmp_path / "d", seed=4)
    same = dict(rig="paper", seed=4, experiments=("valve-step",), fmt="ros2", quick=True)
    assert dataset_replacement(tmp_path / "d", **same, force=False) == (
        [f"replacing the data set in {tmp_path / 'd'} (same rig, seed and settings)"], [])
    with pytest.raises(OutputError, match=r"holds another data set \(synthetic rig 'paper', seed 4, ros2, quick "
                                          r"settings, 1 logs\); its truth.json and manifest.json would be replaced.*--force"):
        dataset_replacement(tmp_path / "d", **{**same, "seed": 5}, force=False)
    lines, remove = dataset_replacement(tmp_path / "d", **{**same, "rig": "sticky"}, force=True)
    assert sorted(p.name for p in remove) == ["run-1.mcap", "run-1.rig.toml"]
    assert lines == [f"replacing another data set (synthetic rig 'paper', seed 4, ros2, quick settings, 1 logs) in "
                     f"{tmp_path / 'd'}: its 2 files removed"]
    (tmp_path / "e").mkdir()
    (tmp_path / "e" / "truth.json").write_text("{}", encoding="utf-8")
    with pytest.raises(OutputError, match="a truth.json that no manifest describes"):
        dataset_replacement(tmp_path / "e", **same, force=False)
    assert dataset_replacement(tmp_path / "new", **same, force=False) == ([], [])


def test_simulate_command_refuses_before_simulating(tmp_path, capsys):
    _dataset(tmp_path / "d", seed=4)
    before = {p.name: p.read_bytes() for p in (tmp_path / "d").iterdir()}
    assert main(["simulate", "--out", str(tmp_path / "d"), "--seed", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds another data set" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in (tmp_path / "d").iterdir()} == before


# ---------------------------------------------------------------------------------------------
# demo: another rig's bundle


def test_demo_refuses_another_rigs_bundle_before_the_work(tmp_path, capsys):
    other = Bundle(RigGeometry.paper().replace(moving_mass=7.5, stroke=0.5))
    path = other.save(tmp_path / "bundle.json")
    before = path.read_bytes()
    assert main(["demo", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: is another rig's bundle; the demo would replace it" in err and err.count("\n") == 1
    assert path.read_bytes() == before
    assert demo_replacement(tmp_path, RigGeometry.paper().replace(moving_mass=7.5, stroke=0.5), force=False) == [
        f"replacing {path} (the previous demo's bundle)"]
    assert demo_replacement(tmp_path, RigGeometry.paper(), force=True) == [f"replacing {path} (another rig's bundle)"]
    path.write_text("[]", encoding="utf-8")
    with pytest.raises(OutputError, match="is a file that is not a valid bundle"):
        demo_replacement(tmp_path, RigGeometry.paper(), force=False)


# ---------------------------------------------------------------------------------------------
# plan: an older plan's runs


def _old_plan(directory: Path, runs: list[str]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name in runs:
        (directory / f"{name}.csv").write_text("t\n", encoding="utf-8")
        (directory / f"{name}.mcap").write_bytes(b"x")
    (directory / "plan.json").write_text(json.dumps({"runs": [{"name": n} for n in runs]}), encoding="utf-8")
    (directory / "plan.md").write_text("# old plan\n", encoding="utf-8")
    (directory / "my-notes.txt").write_text("mine\n", encoding="utf-8")


def test_plan_refuses_to_leave_an_older_plans_runs_and_removes_only_them_with_force(tmp_path):
    _old_plan(tmp_path, ["valve-1", "motion-1", "motion-2"])
    with pytest.raises(OutputError, match=r"an older plan with 2 runs that the new plan does not have "
                                          r"\(motion-1, motion-2\); they would stay beside the new plan.md"):
        plan_replacement(tmp_path, ["valve-1", "valve-2"], force=False)
    assert plan_replacement(tmp_path, ["motion-2", "valve-1", "motion-1"], force=False) == (
        [f"replacing the plan in {tmp_path} (3 runs, the same names)"], [])
    lines, remove = plan_replacement(tmp_path, ["valve-1"], force=True)
    assert sorted(p.name for p in remove) == ["motion-1.csv", "motion-1.mcap", "motion-2.csv", "motion-2.mcap"]
    assert lines == [f"replacing the older plan in {tmp_path}: 2 of its runs removed (4 files)"]


def test_plan_command_with_force_leaves_one_plan_and_the_users_files(tmp_path, capsys):
    text = ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=RigGeometry.paper(), units={"u": (1.0, -5.0)},
                         controller={"KD": 40.0, "lambda": 20.0})
    rig = tmp_path / "rig.toml"
    rig.write_text(text, encoding="utf-8")
    out = tmp_path / "plan"
    _old_plan(out, ["zz-old-run"])
    assert main(["plan", "--rig", str(rig), "--out", str(out), "--only", "valve"]) == 2
    assert "zz-old-run" in capsys.readouterr().err and (out / "zz-old-run.mcap").exists()
    assert main(["plan", "--rig", str(rig), "--out", str(out), "--only", "valve", "--force"]) == 0
    printed = capsys.readouterr().out
    assert "1 of its runs removed (2 files)" in printed
    assert not (out / "zz-old-run.mcap").exists() and (out / "my-notes.txt").exists()
    names = {r["name"] for r in json.loads((out / "plan.json").read_text(encoding="utf-8"))["runs"]}
    on_disk = {p.stem for p in out.glob("*.mcap")}
    assert on_disk == names


# ---------------------------------------------------------------------------------------------
# what an interrupted run left


def test_interrupted_state_names_what_changed(tmp_path):
    bundle = Bundle.paper().save(tmp_path / "bundle.json")
    folder = tmp_path / "out"
    folder.mkdir()
    before = {str(bundle): snapshot(bundle), str(folder): snapshot(folder), str(tmp_path / "new.json"): None}
    assert interrupted_state(before) == f"{bundle} unchanged, {folder} unchanged, {tmp_path / 'new.json'} not written"
    (folder / "report.html").write_text("x", encoding="utf-8")
    Bundle.paper().save(bundle)
    assert interrupted_state(before) == (f"{bundle} written before the interrupt, {folder} partly written, "
                                         f"{tmp_path / 'new.json'} not written")
    assert interrupted_state({}) == "nothing written"
