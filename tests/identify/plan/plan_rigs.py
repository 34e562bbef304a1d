"""The lab's rig file of the rehearsal tests (no test here: a helper): ROS 2 topics that are not the
writer's defaults, a command in [0, 10] V read as u = v - 5, and the lab's cascade gains."""

from __future__ import annotations

from pathlib import Path

from servopneu.datasets import SyntheticRig
from servopneu.datasets.logformat import ros2_rig_toml

TOPICS = {"y": "/lab/axis/joint_states", "u": "/lab/mpye/command"}  # not the writer's defaults


def rig_file(directory: Path, rig: SyntheticRig) -> Path:
    """``directory/<rig>.rig.toml`` for the synthetic ``rig``'s geometry."""
    path = directory / f"{rig.name}.rig.toml"
    path.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=rig.geometry, topics=TOPICS,
                                  units={"u": (1.0, -5.0)}, controller={"KD": 40.0, "lambda": 20.0}))
    return path
