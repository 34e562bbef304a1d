"""The rigs and the lab's rig file of the rehearsal tests (no test here: a helper): the synthetic rigs and one
made here (RIGS: name -> (factory, dead-zone guess [V])); the rig file has ROS 2 topics that are not the
writer's defaults, a command in [0, 10] V read as u = v - 5, and the lab's cascade gains. Also the motion
plan the friction rehearsals run and the check of a friction fit against its truth."""

from __future__ import annotations

from pathlib import Path

from servopneu.datasets import SensorModel, SyntheticRig, get_rig
from servopneu.datasets.logformat import ros2_rig_toml
from servopneu.identify.plan import make_plan, rehearse
from servopneu.plant import Bundle, LuGre, Opening, PerondiGuenther, RigGeometry

TOPICS = {"y": "/lab/axis/joint_states", "u": "/lab/mpye/command"}  # not the writer's defaults


def rig_file(directory: Path, rig: SyntheticRig) -> Path:
    """``directory/<rig>.rig.toml`` for the synthetic ``rig``'s geometry."""
    path = directory / f"{rig.name}.rig.toml"
    path.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=rig.geometry, topics=TOPICS,
                                  units={"u": (1.0, -5.0)}, controller={"KD": 40.0, "lambda": 20.0}))
    return path


def made_here() -> SyntheticRig:
    """A rig no plan code saw: 0.6 m stroke, smaller piston, 5.5 bar supply, 0.3 V dead zone, own flows and
    friction (stiffer bristles, lower Coulomb force, slower Stribeck drop than the paper's)."""
    rig = RigGeometry(piston_area=3.0e-4, stroke=0.6, dead_volume_1=2.5e-6, dead_volume_2=3.5e-6, moving_mass=2.0,
                      supply_pressure=5.5e5, temperature=293.15)
    branches = ((8.0e-3, 5.0e-3, 3.0e-3), (3.6e-3, 4.4e-3, 1.8e-3), (7.0e-3, 5.0e-3, 2.6e-3), (3.2e-3, 4.2e-3, 2.2e-3))
    valve = PerondiGuenther(Opening.linear(0.3), rig.supply_pressure, rig.atmospheric_pressure, rig.temperature,
                            (-5.0, 5.0), branches=branches)
    friction = LuGre(sigma0=9000.0, sigma1=60.0, sigma2=55.0, Fc=21.0, Fs=27.0, vs=0.012)
    return SyntheticRig("made-here", Bundle.paper().replace(rig=rig, valve=valve, friction=friction),
                        SensorModel.typical(rig.stroke))


RIGS = {"paper": (lambda: get_rig("paper"), 0.2), "iso-valve": (lambda: get_rig("iso-valve"), 0.2),
        "sticky": (lambda: get_rig("sticky"), 0.2), "made-here": (made_here, 0.25)}


def rehearse_motion(root, rig: SyntheticRig) -> tuple:
    """The rig's motion and presliding plan (7 speeds 5 mm/s - 0.32 m/s, 2 s cruise, one train of 0.3 mm
    presliding steps: a lab's short session), rehearsed as ROS 2 logs under the lab's cascade controller with
    its nominal compensation."""
    rig_file_path = rig_file(root, rig)
    plan = make_plan(rig_file_path, only="motion,presliding", motion_speeds=7, min_speed=0.005, max_ramp_speed=0.32,
                     cruise_time=2.0, presliding_amplitudes=(5e-4, 3e-3), presliding_frequencies=(0.25,),
                     presliding_step_amplitudes=(3e-4,))
    return rig, rig_file_path, plan, rehearse(plan, rig, root / "logs", seed=3)


FRICTION_TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03, "Fs": 0.05, "vs": 0.15}  # issue 9


def check_friction(rig: SyntheticRig, fit, names=tuple(FRICTION_TOLERANCE)) -> None:
    truth = rig.truth.friction
    for name in names:
        value, true = getattr(fit.friction, name), getattr(truth, name)
        assert abs(value / true - 1) < FRICTION_TOLERANCE[name], f"{rig.name}: {name} = {value:g}, truth {true:g}"
