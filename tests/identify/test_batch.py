"""``identify batch``: two synthetic rigs with different truths (one workbench, one ROS 2 with a rig
file) calibrated in one batch; local processes and a Dask cluster give the serial numbers; manifest
errors and a failing rig (issue 12).

The full serial batch (two calibrations, about 75 s of CPU) is an acceptance run: the slow tier. The
executors are compared on a short batch (rig A's valve; rig B's valve and validation, its bundle seeded
with its truth; a third rig that fails): they are tested for running the same tasks and bringing back
the same results, which the full serial batch checks against the truths."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest

from servopneu.datasets import SyntheticRig, paper_rig
from servopneu.identify.batch import ManifestError, load_manifest, run_batch
from servopneu.identify.cli import main
from servopneu.plant import Bundle

# a minute or more of one worker: handed out first (tests/conftest.py)
pytestmark = pytest.mark.heavy

#: rig B's friction against the paper's (rig A's truth): a different rig, told apart by the batch
B_FACTORS = {"Fc": 1.2, "Fs": 1.2, "sigma2": 0.8}
#: issue 9's tolerances on the parameters the quick data set identifies well (relative)
TOLERANCE = {"Fc": 0.03, "Fs": 0.05, "sigma2": 0.05}
#: lines of a bundle or metrics.json that hold the time of the write
CREATED = re.compile(r'"created": "[^"]*"')


def _rig_b() -> SyntheticRig:
    paper = paper_rig()
    f = paper.truth.friction
    truth = paper.truth.replace(friction=replace(f, **{k: getattr(f, k) * x for k, x in B_FACTORS.items()}))
    # the lab's controller was calibrated on this rig (so the logged runs used its true model)
    return SyntheticRig("rig-b", truth, paper.sensors, controller_bundle=truth, description="friction changed")


def write_manifest(root: Path, tag: str) -> Path:
    """A manifest in ``root`` over the two data sets, writing bundles and reports under ``out-<tag>``."""
    text = f"""
[[rig]]
name = "axis-a"
valve = "a/valve-*.mcap"
friction = ["a/motion-*.mcap", "a/presliding-*.mcap"]
validate = "a/tracking-paper-sine-comp.mcap"
bundle = "out-{tag}/a/bundle.json"

[[rig]]
name = "axis-b"
rig = "b/tracking-paper-sine-comp.rig.toml"
valve = "b/valve-*.mcap"
friction = ["b/motion-*.mcap", "b/presliding-*.mcap"]
validate = ["b/tracking-paper-sine-comp.mcap"]
bundle = "out-{tag}/b/bundle.json"
report = "out-{tag}/b/validation"
"""
    path = root / f"rigs-{tag}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def rigs(tmp_path_factory, shared_data):
    """Two data sets (quick settings): rig A the paper's (workbench logs), rig B another (ROS 2 logs), as
    ``a`` and ``b`` in a folder of this module's own (links to the session's shared data sets)."""
    root = tmp_path_factory.mktemp("batch")
    a = shared_data.dataset("paper", seed=1, quick=True)
    b = shared_data.dataset(_rig_b(), seed=2, quick=True, fmt="ros2")
    (root / "a").symlink_to(a.directory, target_is_directory=True)
    (root / "b").symlink_to(b.directory, target_is_directory=True)
    return root, {"axis-a": Bundle.load(a.truth_path), "axis-b": Bundle.load(b.truth_path)}


@pytest.fixture(scope="session")
def serial(rigs):
    """The serial run through the command: (exit status, stdout, manifest, result of batch.json)."""
    root, _ = rigs
    manifest = write_manifest(root, "serial")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["batch", str(manifest), "--jobs", "1", "--quiet"])
    return status, out.getvalue(), manifest, json.loads((root / "batch.json").read_text())


def short_manifest(root: Path, tag: str, truths: dict) -> Path:
    """The short batch: rig A identifies its valve; rig B its valve, then validates (its bundle seeded
    with its truth, for the friction section); bundles and reports under ``out-<tag>``."""
    seeded = root / f"out-{tag}" / "b" / "bundle.json"
    seeded.parent.mkdir(parents=True, exist_ok=True)
    truths["axis-b"].save(seeded)
    # rig B's rig file states a nominal supply 2 % above its regulator's: a warning raised in the worker
    rig_text = (root / "b" / "tracking-paper-sine-comp.rig.toml").read_text()
    assert "supply_pressure = 700000.0" in rig_text
    (root / "rig-b-nominal.toml").write_text(rig_text.replace("supply_pressure = 700000.0", "supply_pressure = 714000.0"))
    path = root / f"rigs-{tag}.toml"
    path.write_text(f"""
[[rig]]
name = "axis-a"
valve = "a/valve-*.mcap"
bundle = "out-{tag}/a/bundle.json"

[[rig]]
name = "axis-b"
rig = "rig-b-nominal.toml"
valve = "b/valve-*.mcap"
validate = ["b/tracking-paper-sine-comp.mcap"]
bundle = "out-{tag}/b/bundle.json"
report = "out-{tag}/b/validation"
""")
    return path


@pytest.fixture(scope="session")
def short_serial(rigs):
    """The short batch run in this process: (exit status, stdout, manifest, result of batch.json)."""
    root, truths = rigs
    manifest = short_manifest(root, "short", truths)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["batch", str(manifest), "--jobs", "1", "--out", str(root / "out-short"), "--quiet"])
    return status, out.getvalue(), manifest, json.loads((root / "out-short" / "batch.json").read_text())


def normalised(path: str | Path, tag: str) -> str:
    """A file's text with the write times and the run's output folder taken out."""
    return CREATED.sub('"created": "-"', Path(path).read_text()).replace(f"out-{tag}", "out-*")


def assert_same_document(got, want, where: str = "") -> None:
    """Two JSON documents equal in structure and text, their floats to 1e-7 relative: the same seeds give
    the same fit, but a BLAS reduction's last bits depend on its thread count (Dask workers run one thread)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), (where, sorted(got), sorted(want))
        for key in want:
            assert_same_document(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for k, (g, w) in enumerate(zip(got, want)):
            assert_same_document(g, w, f"{where}[{k}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, int | float) and math.isclose(got, want, rel_tol=1e-7, abs_tol=1e-15), (where, got, want)
    else:
        assert got == want, (where, got, want)


def same_as_serial(rows, tag, serial, serial_tag="short") -> None:
    """Rows (batch.json entries) of the run ``tag`` equal the serial run's."""
    _, _, _, expected = serial
    for got, want in zip(rows, expected["rigs"], strict=True):
        assert got["status"] == want["status"] == "ok", got["error"]
        assert got["steps"] == want["steps"]
        assert_same_document(got["values"], want["values"], got["name"])
        assert got["warnings"] == want["warnings"], got["name"]
        # bundles the same apart from the creation times and the output folder; reports' metrics likewise
        assert_same_document(json.loads(normalised(got["bundle"], tag)), json.loads(normalised(want["bundle"], serial_tag)),
                             got["name"])
        if "validate" in want["steps"]:
            assert_same_document(json.loads(normalised(Path(got["report"]) / "metrics.json", tag)),
                                 json.loads(normalised(Path(want["report"]) / "metrics.json", serial_tag)), got["name"])
    # rig B's nominal supply against its logged one, raised where the rig was resolved (a worker's)
    assert any("714000" in w or "7.14" in w for w in rows[1]["warnings"]), rows[1]["warnings"]


def test_short_serial_batch_runs_the_steps_given_logs(rigs, short_serial):
    _, truths = rigs
    status, stdout, _, document = short_serial
    assert status == 0, stdout
    a, b = document["rigs"]
    assert a["steps"] == ["valve"] and b["steps"] == ["valve", "validate"], (a["error"], b["error"])
    for row in (a, b):
        assert row["status"] == "ok" and row["values"]["valve_fit_percent"] > 95 and row["values"]["Fc"] is None
    assert Bundle.load(a["bundle"]).friction is None       # a new bundle: the valve section only
    assert Bundle.load(b["bundle"]).friction == truths["axis-b"].friction  # the seeded section stays
    assert b["values"]["validated_logs"] == 1 and (Path(b["report"]) / "report.html").exists()


@pytest.mark.slow
def test_serial_batch_recovers_each_rigs_own_truth(rigs, serial):
    _, truths = rigs
    status, stdout, _, document = serial
    assert status == 0, stdout
    assert document["format"] == "servopneu.batch/1"
    for row in document["rigs"]:
        assert row["status"] == "ok" and row["steps"] == ["valve", "friction", "validate"], row["error"]
        truth = truths[row["name"]].friction
        bundle = Bundle.load(row["bundle"]).friction
        for name, tol in TOLERANCE.items():
            assert abs(row["values"][name] / getattr(truth, name) - 1) < tol, (row["name"], name)
            assert row["values"][name] == getattr(bundle, name)  # the row is what the bundle holds
        assert row["values"]["valve_fit_percent"] > 95
        # the replay with the identified bundle tracks as the rig did (issue 10's 15 %)
        assert abs(row["values"]["tracking_rms_sim"] / row["values"]["tracking_rms_log"] - 1) < 0.15
        assert row["values"]["validated_logs"] == 1
        assert (Path(row["report"]) / "report.html").exists()
    a, b = (r["values"] for r in document["rigs"])
    assert b["Fc"] / a["Fc"] == pytest.approx(B_FACTORS["Fc"], rel=0.04)  # the two rigs told apart
    # the terminal table: one line per rig, status last; worker warnings printed per rig
    assert re.search(r"^axis-a\s+valve,friction,validate\s.*\sok$", stdout, flags=re.M)
    assert re.search(r"^axis-b: warning: static map: ", stdout, flags=re.M)  # raised in the worker


@pytest.mark.parametrize("run", ["short", pytest.param("serial", marks=pytest.mark.slow)])
def test_batch_csv_matches_the_json(rigs, request, run):
    import pandas as pd

    root, _ = rigs
    document = request.getfixturevalue(f"{run}_serial" if run == "short" else "serial")[3]
    table = pd.read_csv(root / ("out-short" if run == "short" else ".") / "batch.csv", index_col="rig")
    assert list(table.index) == ["axis-a", "axis-b"]
    for row in document["rigs"]:
        for name in ("valve_fit_percent", "Fc"):
            if row["values"][name] is None:
                assert pd.isna(table.loc[row["name"], name])
            else:
                assert table.loc[row["name"], name] == pytest.approx(row["values"][name], rel=1e-12)
        assert table.loc[row["name"], "status"] == "ok"


def test_two_processes_give_the_serial_results_and_a_failing_rig_stops_only_itself(rigs, short_serial, capsys):
    root, truths = rigs
    # a third rig: its valve fit succeeds, then its friction logs are clamped-piston logs (no motion),
    # so it fails after a section went into its bundle's copy; its existing bundle must stay as it was
    out = root / "out-jobs2"
    (out / "bad").mkdir(parents=True)
    truths["axis-a"].save(out / "bad" / "bundle.json")
    before = (out / "bad" / "bundle.json").read_bytes()
    manifest = short_manifest(root, "jobs2", truths)
    manifest.write_text(manifest.read_text() + """
[[rig]]
name = "bad"
valve = "a/valve-*.mcap"
friction = "a/valve-*.mcap"
bundle = "out-jobs2/bad/bundle.json"
""")
    status = main(["batch", str(manifest), "--jobs", "2", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert status == 2, captured.err
    rows = json.loads((out / "batch.json").read_text())["rigs"]
    same_as_serial(rows[:2], "jobs2", short_serial)
    bad = rows[2]
    assert bad["status"] == "failed" and bad["steps"] == ["valve"] and bad["error"].startswith("friction: ")
    assert "\n" not in bad["error"]
    assert (out / "bad" / "bundle.json").read_bytes() == before
    assert not list((out / "bad").glob(".*partial"))  # no copy left behind
    assert f"bad: failed: {bad['error']}" in captured.out
    assert captured.err.strip().endswith("identify: error: 1 of 3 rigs failed: bad")


def test_a_dask_cluster_gives_the_serial_results(rigs, short_serial):
    distributed = pytest.importorskip("distributed")
    root, truths = rigs
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        address = cluster.scheduler_address  # tcp://HOST:PORT
        result = run_batch(short_manifest(root, "dask", truths), executor=f"dask://{address.removeprefix('tcp://')}")
    same_as_serial([r.to_dict() for r in result.rigs], "dask", short_serial)
    assert result.settings["where"].startswith("dask://") and result.exit_status == 0
    table = result.to_pandas()  # the Python API's table: one row per rig
    assert list(table.index) == ["axis-a", "axis-b"]
    assert table.loc["axis-b", "valve_fit_percent"] == pytest.approx(short_serial[3]["rigs"][1]["values"]["valve_fit_percent"],
                                                                     rel=1e-7)


@pytest.mark.parametrize("change, message", [
    ('bundel = "x.json"', "rig 'axis-a': unknown key 'bundel'; did you mean 'bundle'?"),
    ('friction = "a/nothing-*.mcap"', "rig 'axis-a': friction: 'a/nothing-*.mcap' matches no file"),
    ('name = "axis-b"', "rig name 'axis-b' appears twice"),
])
def test_manifest_errors_name_the_rig_and_key(rigs, tmp_path, capsys, change, message):
    root, _ = rigs
    text = write_manifest(root, "bad").read_text()
    key = change.split(" = ")[0]
    lines = text.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith(f"{key} =") or (key == "bundel" and
                                                                                   line.startswith("bundle =")))
    if key == "bundel":
        lines.insert(first, change)
    else:
        lines[first] = change
    path = root / "rigs-bad.toml"
    path.write_text("\n".join(lines))
    with pytest.raises(ManifestError, match=re.escape(message)):
        load_manifest(path)
    assert main(["batch", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("identify: error: manifest ") and message in err[0]


@pytest.mark.parametrize("old, new, message", [
    ("out-bad/b/bundle.json", "out-bad/a/../a/bundle.json", "rigs 'axis-a' and 'axis-b' both write the bundle"),
    ("out-bad/b/validation", "out-bad/a/report", "rigs 'axis-a' and 'axis-b' both write the report"),
])
def test_two_rigs_writing_one_file_is_an_error(rigs, old, new, message):
    root, _ = rigs
    text = write_manifest(root, "bad").read_text().replace(old, new)
    assert text != write_manifest(root, "bad").read_text()
    (root / "rigs-bad.toml").write_text(text)
    with pytest.raises(ManifestError, match=message):
        load_manifest(root / "rigs-bad.toml")


def test_a_manifest_file_that_cannot_be_read_is_named(tmp_path):
    """The file-level errors of a manifest, as a rig file's: missing, not UTF-8, not TOML (line and column)."""
    with pytest.raises(ManifestError, match=r"^manifest .*nothing\.toml: no such file$"):
        load_manifest(tmp_path / "nothing.toml")
    (tmp_path / "latin.toml").write_bytes("name = 'b\xe9'\n".encode("latin-1"))
    with pytest.raises(ManifestError, match=r"latin\.toml: not UTF-8 text \(byte 9\)"):
        load_manifest(tmp_path / "latin.toml")
    (tmp_path / "bad.toml").write_text("[[rig]\nname = 'a'\n")
    with pytest.raises(ManifestError, match=r"bad\.toml: not valid TOML: .*line 1"):
        load_manifest(tmp_path / "bad.toml")
