"""Shared data sets for the validation tests: 8 s tracking runs (the quick settings) on three
synthetic rigs, one in ROS 2 format with its rig files; generated once per session for all workers
(tests/datacache.py). Read-only: a test copies a log before changing it."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def paper_ros2(shared_data):
    """The paper's rig as ROS 2 logs, each with its ``<run>.rig.toml`` (controller included)."""
    return shared_data.dataset("paper", experiments=["tracking"], seed=0, fmt="ros2", quick=True)


@pytest.fixture(scope="session")
def iso_valve(shared_data):
    """The ISO 6358 valve rig (not the paper's valve) as workbench logs: its whole quick data set (the
    one test_montecarlo.py identifies)."""
    return shared_data.dataset("iso-valve", seed=0, quick=True)


@pytest.fixture(scope="session")
def sticky(shared_data):
    """The heavier, stickier rig as workbench logs."""
    return shared_data.dataset("sticky", experiments=["tracking"], seed=0, quick=True)
