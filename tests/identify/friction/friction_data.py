"""Synthetic friction data for the identify-friction tests (fixtures imported by the test module;
not a conftest.py, whose module name the identify tests already use): friction truths the code has never
seen, set here, simulated on the datasets' rigs with realistic sensors (every RNG seeded).

Kept short so that the suite stays fast; the full acceptance run (three truths, more speeds,
stick-slip, ROS 2 and workbench logs) is ``scripts/friction_acceptance.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from servopneu.datasets import SensorModel, SyntheticRig, motion_runs, presliding_runs
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.plant import Bundle, LuGre
from servopneu.plant.files import atomic_write_text

#: a truth unlike the paper's: bristles 3.3 times stiffer, lower Coulomb force, slower Stribeck drop
STIFF = LuGre(sigma0=15000.0, sigma1=120.0, sigma2=70.0, Fc=25.0, Fs=31.0, vs=0.015)
#: the issue's tolerances, relative
TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}
SPEEDS = (0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32)


def synthetic_rig(name: str, friction: LuGre) -> SyntheticRig:
    """The paper's rig with ``friction`` as the truth and the typical sensors."""
    truth = Bundle.paper().replace(friction=friction)
    return SyntheticRig(name, truth, SensorModel.typical(truth.rig.stroke), description=f"test truth {name}")


def short_runs(rig: SyntheticRig, seed: int) -> list:
    """About two minutes of motion and presliding logs at 1 kHz."""
    runs = motion_runs(rig, SPEEDS, seed, cruise_time=2.0, hold=0.5, lead=0.3)
    runs += presliding_runs(rig, amplitudes=(0.01, 0.03), frequencies=(0.25,), seed=seed, cycles=1.5)
    return runs


@pytest.fixture(scope="session")
def stiff_rig() -> SyntheticRig:
    return synthetic_rig("stiff", STIFF)


@pytest.fixture(scope="session")
def stiff_runs(stiff_rig: SyntheticRig) -> list:
    return short_runs(stiff_rig, seed=11)


@pytest.fixture(scope="session")
def stiff_ros2(tmp_path_factory: pytest.TempPathFactory, stiff_rig: SyntheticRig, stiff_runs: list) -> dict:
    """The stiff rig's runs as ROS 2 logs (no workbench metadata) with one rig file for all of them."""
    directory = tmp_path_factory.mktemp("friction-ros2")
    paths = []
    for k, run in enumerate(stiff_runs):
        paths.append(write_ros2_log(directory / f"{run.name}.mcap", run.frame, seed=100 + k))
    signals = tuple(c for c in stiff_runs[0].frame.columns if c != "t")
    rig_file = atomic_write_text(directory / "rig.toml", ros2_rig_toml(signals, rig=stiff_rig.truth.rig))
    return {"dir": directory, "logs": [Path(p) for p in paths], "rig": Path(rig_file)}
