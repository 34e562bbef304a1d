"""Smoke test of scripts/paper_experiment.py (the paper's Experimental Results, Figs 4-11)."""

from __future__ import annotations

import csv
import importlib.util
import math
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "paper_experiment.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("paper_experiment", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


def test_main_writes_the_eight_figures_and_the_table(script, tmp_path, capsys):
    """A 2.5 s run of all four closed loops: eight non-empty PNGs (Figs 4-11), metrics.csv with four rows,
    and the printed table."""
    out = tmp_path / "figs"
    result = script.main(["--out", str(out), "--duration", "2.5", "--seed", "1"])
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == sorted(script.FIGURES.values())
    assert len(names) == 8
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > 5000
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [(r["reference"], r["friction_compensation"]) for r in rows] == [
        ("paper-polynomial", "True"), ("paper-polynomial", "False"), ("paper-sine", "True"), ("paper-sine", "False")]
    m = {(x.reference, x.compensation): x for x in result["metrics"]}
    assert m["paper-polynomial", True].rms_mm < m["paper-polynomial", False].rms_mm
    assert math.isnan(m["paper-sine", True].hold_high_mm)
    printed = capsys.readouterr().out
    assert "RMS [mm]" in printed and "paper-sine" in printed and "(47) fails" in printed


def test_windows_of_the_full_experiment(script):
    """16 s: polynomial statistics over the second cycle 8-16 s, holds 10-12 s (0.95 m) and 14-16 s (0.05 m);
    sine after the first 2 s."""
    assert script.evaluation_window("paper-polynomial", 16.0) == (8.0, 16.0)
    assert script.evaluation_window("paper-sine", 16.0) == (2.0, 16.0)
    assert script.last_hold(16.0, 2.0) == (10.0, 12.0)
    assert script.last_hold(16.0, 6.0) == (14.0, 16.0)
    assert script.last_hold(3.0, 2.0) is None


def test_bad_duration_is_a_usage_error(script, tmp_path):
    with pytest.raises(SystemExit) as info:
        script.main(["--out", str(tmp_path), "--duration", "-1"])
    assert info.value.code == 2
