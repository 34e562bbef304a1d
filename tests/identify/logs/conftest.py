"""Fixtures of the log tests (small: 3 s at 1 kHz; every RNG seeded); the helpers and constants
they use live in :mod:`log_fixtures` (import them from there, never from conftest)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from log_fixtures import DURATION, RATE, SIGNALS

from servopneu.datasets.logformat import example_frame, ros2_rig_toml, write_log, write_ros2_log
from servopneu.plant.rig import RigGeometry


@pytest.fixture(scope="session")
def frame() -> pd.DataFrame:
    return example_frame(DURATION, RATE, seed=0)


@pytest.fixture(scope="session")
def rig() -> RigGeometry:
    return RigGeometry.paper().replace(moving_mass=3.1)


@pytest.fixture(scope="session")
def workbench_log(tmp_path_factory: pytest.TempPathFactory, frame: pd.DataFrame, rig: RigGeometry) -> Path:
    path = tmp_path_factory.mktemp("wb") / "tracking.mcap"
    return write_log(path, frame, rig, {"kind": "tracking", "truth": {"Fc": 20.5}}, chunk_size=256 * 1024)


@pytest.fixture(scope="session")
def ros2_log(tmp_path_factory: pytest.TempPathFactory, frame: pd.DataFrame) -> tuple[Path, Path]:
    """A ROS 2 rig log (CDR, six topics, jittered stamps, several chunks) and its rig file."""
    d = tmp_path_factory.mktemp("ros2")
    log = write_ros2_log(d / "rig.mcap", frame, seed=0, chunk_size=256 * 1024)
    rig_file = d / "rig.toml"
    rig_file.write_text(ros2_rig_toml(SIGNALS))
    return log, rig_file
