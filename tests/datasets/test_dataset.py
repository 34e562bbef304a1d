"""Writing data sets (datasets/dataset.py) and the ``python -m servopneu.datasets`` command."""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from servopneu.datasets import dataset as gen
from servopneu.datasets.dataset import (
    QUICK_SETTINGS,
    DatasetManifest,
    default_dataset,
    generate,
    main,
    sha256_file,
)
from servopneu.datasets.experiments import presliding_runs, stream_seed, tracking_runs, valve_steps
from servopneu.datasets.rigs import get_rig
from servopneu.plant import Bundle
from servopneu.plant.errors import InputError


@pytest.fixture(scope="module")
def default_copy(tmp_path_factory):
    """The default data set generated once into a fresh directory, with its wall time."""
    directory = tmp_path_factory.mktemp("default-a")
    started = time.perf_counter()
    manifest = default_dataset(directory)
    return manifest, time.perf_counter() - started


def test_generate_writes_logs_truth_and_manifest(tmp_path):
    m = generate("sticky", tmp_path, experiments="valve,tracking", seed=3, quick=True)
    assert m.rig == "sticky" and m.seed == 3 and m.experiments == ("valve", "tracking")
    assert {f.kind for f in m.files} == {"valve-step", "tracking"}
    assert len(m.paths("valve-step")) == 2 and len(m.paths("tracking")) == 4
    for f, path in zip(m.files, m.paths()):
        assert path.is_file() and path.stat().st_size == f.bytes
        assert sha256_file(path) == f.sha256
        assert f.samples == round(f.duration / 1e-3)
    truth = Bundle.load(tmp_path / "truth.json")
    assert truth == get_rig("sticky").truth
    assert truth.friction.vs == 0.01 and truth.rig.moving_mass == 4.4
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert on_disk == m.to_dict()
    assert on_disk["truth"]["sha256"] == sha256_file(tmp_path / "truth.json")
    assert DatasetManifest.load(tmp_path) == m
    assert m.verify() == []


def test_logs_match_the_experiment_functions(tmp_path):
    """generate() writes what the experiment functions return when called with the master seed."""
    from servopneu.identify import read_logs
    m = generate("paper", tmp_path, experiments=("valve",), seed=4, quick=True)
    runs = valve_steps("paper", seed=4, **QUICK_SETTINGS["valve"])
    assert [f.path for f in m.files] == [f"{r.name}.mcap" for r in runs]
    assert [f.duration for f in m.files] == pytest.approx([r.duration for r in runs])
    for run, path in zip(runs, m.paths()):
        np.testing.assert_array_equal(read_logs(path)["p1"].to_numpy(), run.frame["p1"].to_numpy())


def test_stream_seed_follows_its_documented_rule():
    """SeedSequence([seed, first 8 bytes of BLAKE2b(name), little-endian]): same seed and name, same
    stream, in this process and any other (the data set's bytes depend on it)."""
    digest = hashlib.blake2b(b"motion-0050p00mm_s", digest_size=8).digest()
    expected = np.random.SeedSequence([7, int.from_bytes(digest, "little")]).generate_state(4)
    np.testing.assert_array_equal(stream_seed(7, "motion-0050p00mm_s").generate_state(4), expected)
    a = np.random.default_rng(stream_seed(7, "motion-0050p00mm_s")).normal(size=5)
    np.testing.assert_array_equal(a, np.random.default_rng(stream_seed(7, "motion-0050p00mm_s")).normal(size=5))


def test_distinct_stream_names_give_distinct_streams(default_copy):
    """Every log of the default data set and every ROS 2 jitter stream draws from its own stream."""
    first, _ = default_copy
    names = [f.path.removesuffix(".mcap") for f in first.files]
    names += [f"{f.path} jitter" for f in first.files]
    states = {tuple(stream_seed(0, n).generate_state(4)) for n in names}
    assert len(names) == 22 and len(states) == len(names)
    assert tuple(stream_seed(1, names[0]).generate_state(4)) not in states  # the master seed matters too


def test_adding_runs_or_experiments_shifts_no_other_run(default_copy, tmp_path):
    """A run's noise depends on the seed and its name only: the default data set's presliding log is
    the same bytes when presliding is generated alone, and the same frame when another amplitude
    runs beside it."""
    first, _ = default_copy
    alone = generate("paper", tmp_path, experiments="presliding", seed=0, quick=True)
    (entry,) = alone.files
    assert entry.sha256 == next(f.sha256 for f in first.files if f.path == entry.path)
    settings = dict(QUICK_SETTINGS["presliding"])
    (one,) = presliding_runs("paper", seed=0, **settings)
    two = presliding_runs("paper", seed=0, **{**settings, "amplitudes": (1e-3, *settings["amplitudes"])})
    assert [r.name for r in two] == ["presliding-1000um-0500mHz", one.name]
    pd.testing.assert_frame_equal(two[1].frame, one.frame)


def test_ros2_format_writes_a_rig_file_per_log(tmp_path):
    m = generate("paper", tmp_path, experiments=("presliding",), fmt="ros2", quick=True)
    (f,) = m.files
    rig_text = (tmp_path / f.rig_file).read_text()
    assert "[signals.y_ref]" in rig_text and "[controller]" in rig_text and "friction_compensation = false" in rig_text
    assert sha256_file(tmp_path / f.rig_file) == f.rig_file_sha256
    record = json.loads((tmp_path / f.experiment_file).read_text())
    assert record["kind"] == "presliding" and record["controller"]["friction_compensation"] is False
    assert sha256_file(tmp_path / f.experiment_file) == f.experiment_file_sha256
    assert m.verify() == []
    assert DatasetManifest.load(tmp_path) == m


def test_default_dataset_is_fast_and_deterministic(default_copy, tmp_path):
    first, seconds = default_copy
    print(f"\ndefault data set: {len(first.files)} logs, {first.total_duration:.1f} s of data, "
          f"{first.total_bytes / 1e6:.1f} MB, generated in {seconds:.2f} s")
    assert seconds < 60.0  # a few seconds on a laptop; loose for shared CI machines
    assert first.rig == "paper" and first.quick and first.log_format == "workbench"
    assert {f.kind for f in first.files} == {"valve-step", "motion", "presliding", "tracking"}
    second = default_dataset(tmp_path)
    assert [f.sha256 for f in second.files] == [f.sha256 for f in first.files]
    assert second.truth_sha256 == first.truth_sha256
    assert (tmp_path / "manifest.json").read_bytes() == (first.directory / "manifest.json").read_bytes()


def test_default_dataset_is_reused_when_its_manifest_matches(default_copy):
    first, _ = default_copy
    started = time.perf_counter()
    again = default_dataset(first.directory)
    assert again.elapsed is None  # loaded, not generated
    assert time.perf_counter() - started < 2.0
    assert again == first


def _flip_a_byte(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def test_default_dataset_is_regenerated_when_damaged(default_copy, tmp_path):
    """A cached copy with one flipped byte in a log is regenerated, and then verifies."""
    first, _ = default_copy
    copy = tmp_path / "copy"
    shutil.copytree(first.directory, copy)
    victim = copy / first.files[-1].path
    _flip_a_byte(victim)
    again = default_dataset(copy)
    assert again.elapsed is not None  # generated, not loaded
    assert again.verify() == []
    assert sha256_file(victim) == first.files[-1].sha256
    assert again == replace(first, directory=copy)


def test_damaged_copy_fails_verification(default_copy, tmp_path):
    first, _ = default_copy
    copy = tmp_path / "copy"
    shutil.copytree(first.directory, copy)
    _flip_a_byte(copy / first.files[0].path)
    (copy / "truth.json").unlink()
    problems = DatasetManifest.load(copy).verify()
    assert problems == [f"{copy / first.files[0].path}: sha256 differs from the manifest",
                        f"{copy / 'truth.json'}: missing"]


def test_default_location_follows_xdg_cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert gen.cache_dir() == tmp_path / "servopneu"


def test_generate_rejects_bad_input(tmp_path):
    with pytest.raises(InputError, match="unknown rig 'nope'; known rigs: paper, iso-valve, sticky"):
        generate("nope", tmp_path)
    with pytest.raises(InputError, match="unknown experiment 'friction'"):
        generate("paper", tmp_path, experiments="valve,friction")
    with pytest.raises(InputError, match="format"):
        generate("paper", tmp_path, fmt="csv")


def test_command_line(tmp_path, capsys):
    assert main(["--rig", "paper", "--out", str(tmp_path), "--experiments", "presliding", "--quick", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "presliding-10000um-0500mHz.mcap" in out and "1 logs" in out
    assert DatasetManifest.load(tmp_path).seed == 2


@pytest.mark.parametrize("argv, message", [
    (["--rig", "nope", "--out", "x"], "unknown rig 'nope'; known rigs: paper, iso-valve, sticky"),
    (["--rig", "paper", "--out", "x", "--experiments", "valve,nope"], "unknown experiment 'nope'"),
    (["--rig", "paper", "--out", "x", "--format", "csv"], "format: expected one of workbench, ros2"),
    (["--rig", "paper"], "the following arguments are required: --out"),
    (["--out", "x", "--seed", "many"], "argument --seed: invalid int value"),
])
def test_command_line_errors_are_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err
    assert not (tmp_path / "x" / "manifest.json").exists()


def test_a_generated_log_reads_back(tmp_path):
    """Round trip through the identify log reader."""
    from servopneu.identify import read_logs
    (run,) = tracking_runs("paper", references=("paper-sine",), compensation=(True,), duration=2.0, seed=1)
    path = gen._write_run(run, tmp_path, "workbench", 0, get_rig("paper").truth.rig)
    frame = read_logs(tmp_path / path.path)
    assert list(frame.columns) == ["t", "y", "p1", "p2", "ps", "u", "y_ref"]
    assert len(frame) == len(run.frame)
    for name in frame.columns:
        np.testing.assert_allclose(frame[name].to_numpy(), run.frame[name].to_numpy(), rtol=1e-9, atol=1e-12,
                                   err_msg=name)
    assert frame.attrs["experiment"] == json.loads(json.dumps(run.experiment))
    assert frame.attrs["rig"] == get_rig("paper").truth.rig.to_dict()


def test_a_ros2_log_reads_back_with_its_rig_file(tmp_path):
    """The ROS 2 variant through the identify reader and the written rig file."""
    from servopneu.identify import read_logs
    m = generate("paper", tmp_path, experiments=("presliding",), fmt="ros2", quick=True)
    (f,) = m.files
    frame = read_logs(tmp_path / f.path, tmp_path / f.rig_file)
    assert list(frame.columns) == ["t", "y", "p1", "p2", "ps", "u", "y_ref"]
    assert len(frame) >= 0.99 * f.samples
    assert frame.attrs["rig"] == get_rig("paper").truth.rig.to_dict()
    # values are the logged ones, on the reader's time base (a held value is at most one sample old)
    (run,) = gen.EXPERIMENTS["presliding"]("paper", seed=0, **QUICK_SETTINGS["presliding"])
    assert set(np.round(frame["y_ref"].to_numpy(), 12)) <= set(np.round(run.frame["y_ref"].to_numpy(), 12))
