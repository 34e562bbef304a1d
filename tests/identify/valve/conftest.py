"""Valve-step data sets for the valve identification tests, built once per session (valve_truths.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from valve_truths import AMPLITUDES, CLAMPS, SEED, unseen_rig

from servopneu.datasets import SyntheticRig, generate, get_rig, valve_steps
from servopneu.datasets.logformat import write_log


@pytest.fixture(scope="session")
def truths() -> dict[str, SyntheticRig]:
    return {"paper": get_rig("paper"), "iso": get_rig("iso-valve"), "unseen": unseen_rig()}


@pytest.fixture(scope="session")
def valve_runs(truths) -> dict[str, list]:
    """name -> the valve-step runs on each truth (Run objects: frame, truth, experiment)."""
    out = {}
    for name, rig in truths.items():
        clamps = tuple(c * rig.geometry.stroke for c in CLAMPS)
        out[name] = valve_steps(rig, clamp_positions=clamps, amplitudes=AMPLITUDES, seed=SEED, margin=0.1)
    return out


@pytest.fixture(scope="session")
def workbench_logs(valve_runs, truths, tmp_path_factory) -> dict[str, list[Path]]:
    """Paper and iso truths as workbench MCAP logs (experiment metadata replaced by a bare kind)."""
    root = tmp_path_factory.mktemp("valve-wb")
    out = {}
    for name in ("paper", "iso"):
        paths = []
        for r in valve_runs[name]:
            path = root / f"{name}-{r.name}.mcap"
            write_log(path, r.frame, truths[name].geometry, {"kind": "unknown"})
            paths.append(path)
        out[name] = paths
    return out


@pytest.fixture(scope="session")
def ros2_iso(tmp_path_factory) -> tuple[list[Path], Path]:
    """The ISO 6358 truth as ROS 2 logs with their rig file (``generate(fmt="ros2")``, the default
    data set's quick settings); the ``<run>.experiment.json`` files are deleted: nothing may need them."""
    root = tmp_path_factory.mktemp("valve-ros2")
    manifest = generate("iso-valve", root, ["valve"], seed=SEED, fmt="ros2", quick=True)
    for f in root.glob("*.experiment.json"):
        f.unlink()
    return manifest.paths("valve-step"), root / manifest.files[0].rig_file


