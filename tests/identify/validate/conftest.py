"""Shared data sets for the validation tests: 8 s tracking runs (the quick settings) on three
synthetic rigs, one in ROS 2 format with its rig files; generated once per session."""

from __future__ import annotations

import pytest

from servopneu.datasets import generate


def _dataset(tmp_path_factory, rig: str, fmt: str):
    out = tmp_path_factory.mktemp(f"{rig}-{fmt}")
    return generate(rig, out, ["tracking"], seed=0, fmt=fmt, quick=True)


@pytest.fixture(scope="session")
def paper_ros2(tmp_path_factory):
    """The paper's rig as ROS 2 logs, each with its ``<run>.rig.toml`` (controller included)."""
    return _dataset(tmp_path_factory, "paper", "ros2")


@pytest.fixture(scope="session")
def iso_valve(tmp_path_factory):
    """The ISO 6358 valve rig (not the paper's valve) as workbench logs."""
    return _dataset(tmp_path_factory, "iso-valve", "workbench")


@pytest.fixture(scope="session")
def sticky(tmp_path_factory):
    """The heavier, stickier rig as workbench logs."""
    return _dataset(tmp_path_factory, "sticky", "workbench")
