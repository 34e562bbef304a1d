"""``identify simulate``: a data set on disk whose tracking logs read back with the paper's numbers.

Reference numbers: issue 3 / tests/controller/test_tracking.py (paper rig, paper's gains:
RMS well under 2 mm with compensation, tens of mm without).
"""

from __future__ import annotations

import json
import re

import pytest

from servopneu.identify import cli


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = cli.main(["simulate", "--out", str(out), "--experiments", "tracking"])
    return status, out, buf.getvalue()


def test_simulate_writes_logs_truth_and_manifest(simulated):
    status, out, _ = simulated
    assert status == 0
    manifest = json.loads((out / "manifest.json").read_text())
    logs = sorted(p.name for p in out.glob("*.mcap"))
    assert len(logs) == 4 and all(name.startswith("tracking-") for name in logs)
    assert {f["path"] for f in manifest["files"]} == set(logs)
    assert (out / "truth.json").exists()


def test_simulate_summary_reports_compensated_tracking_under_2_mm(simulated):
    _, _, text = simulated
    rms = {m.group(1): float(m.group(2)) for m in re.finditer(r"(tracking-\S+)\.mcap: tracking error RMS ([\d.]+) mm", text)}
    assert set(rms) == {"tracking-paper-polynomial-comp", "tracking-paper-polynomial-nocomp",
                        "tracking-paper-sine-comp", "tracking-paper-sine-nocomp"}
    assert rms["tracking-paper-polynomial-comp"] < 2.0
    assert rms["tracking-paper-sine-comp"] < 3.0
    assert rms["tracking-paper-polynomial-nocomp"] > 10 * rms["tracking-paper-polynomial-comp"]


def test_simulate_unknown_rig_is_a_usage_error(capsys, tmp_path):
    assert cli.main(["simulate", "--synthetic-rig", "nosuch", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nosuch" in err and "paper" in err


def test_simulate_ros2_format_reads_back_through_rig_files(tmp_path, capsys):
    """ROS 2 data sets carry a rig file per log; the summary reads them through it."""
    assert cli.main(["simulate", "--out", str(tmp_path), "--experiments", "tracking", "--format", "ros2"]) == 0
    text = capsys.readouterr().out
    assert len(list(tmp_path.glob("*.rig.toml"))) == 4
    line = next(l for l in text.splitlines() if "tracking-paper-polynomial-comp.mcap: tracking error" in l)
    assert "with friction compensation" in line
    assert float(re.search(r"RMS ([\d.]+) mm", line).group(1)) < 2.0


def test_simulate_output_path_that_is_a_file_is_bad_input(capsys, tmp_path):
    """An --out that cannot be a directory is bad input: one line, exit 2, no traceback."""
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert cli.main(["simulate", "--out", str(blocker / "sub"), "--experiments", "tracking"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "afile" in err and "Traceback" not in err


def test_simulate_rig_option_is_synthetic_rig(capsys, tmp_path):
    """--rig is a rig file everywhere else; simulate names its synthetic rig --synthetic-rig."""
    assert cli.main(["simulate", "--rig", "paper", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unrecognized arguments: --rig paper" in err
    assert not any(tmp_path.iterdir())


def test_simulation_as_data_and_text(simulated):
    """The command prints format_simulation(simulate_dataset(...)): the same numbers from Python."""
    from servopneu.datasets.simulate import TrackingResult, tracking_results

    _, out, text = simulated
    paths = sorted(out.glob("tracking-*.mcap"))
    results = tracking_results(paths, [None] * len(paths))
    assert [r.path for r in results] == paths and all(isinstance(r, TrackingResult) for r in results)
    for r in results:
        line = next(l for l in text.splitlines() if f"{r.path.name}: tracking error" in l)
        assert f"RMS {1e3 * r.rms:.2f} mm, max {1e3 * r.max_abs:.2f} mm" in line
        assert r.max_abs >= r.rms > 0
        assert r.friction_compensation == r.path.stem.endswith("-comp")
