"""identify friction on a heavy carriage with stiff seals (a truth set here, unlike the synthetic rigs):
M = 8 kg, sigma0 = 4e4 N/m, sigma2/sigma0 = 2.25 ms (below 3 samples at 1 kHz), an 11 Hz bristle mode.
Motion runs, a presliding sine and a train of identify plan's 0.3 mm presliding steps under the lab's loop, as ROS 2
logs with a rig file. The joint fit's slips put sigma0 18 % and sigma1 200 % high here (33 % and 650 % on
the plan's rehearsal of this truth); the step trains' ring-downs (89 samples per bristle period: their
frequency is sqrt(sigma0/M)) give sigma0 and sigma1 (identify/friction/ringdown.py) and the other four are
refitted: sigma0, sigma1, sigma2, Fc within issue 9's tolerances and every value within 3 reported stderr.

An acceptance truth (one identification of 25 s of logs, about 90 s of CPU): the slow tier. The ring-down
fits themselves are tested on their own windows in test_ringdown.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from servopneu.datasets import SensorModel, SyntheticRig, motion_runs, presliding_runs
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.plant import Bundle, LuGre, RigGeometry

HEAVY = LuGre(sigma0=4.0e4, sigma1=40.0, sigma2=90.0, Fc=30.0, Fs=40.0, vs=0.012)
TOLERANCE = {"sigma0": 0.20, "sigma1": 0.40, "sigma2": 0.05, "Fc": 0.03}    # issue 9

pytestmark = [pytest.mark.slow, pytest.mark.heavy]


@pytest.fixture(scope="module")
def heavy_fit(tmp_path_factory):
    from servopneu.identify.friction import identify_friction

    paper = Bundle.paper()
    geometry = RigGeometry(**{**paper.rig.to_dict(), "moving_mass": 8.0})
    rig = SyntheticRig("heavy", paper.replace(rig=geometry, friction=HEAVY), SensorModel.typical(geometry.stroke),
                       controller_bundle=paper.replace(rig=geometry), description="test truth heavy")
    runs = motion_runs(rig, (0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32), 2, cruise_time=2.0, hold=0.5, lead=0.3)
    runs += presliding_runs(rig, amplitudes=(3e-3,), frequencies=(0.25,), cycles=1.0, seed=2, step_amplitudes=(3e-4,))
    directory = tmp_path_factory.mktemp("heavy")
    paths = [write_ros2_log(directory / f"{r.name}.mcap", r.frame, seed=30 + k) for k, r in enumerate(runs)]
    rig_file = directory / "rig.toml"
    rig_file.write_text(ros2_rig_toml(tuple(c for c in runs[0].frame.columns if c != "t"), rig=geometry))
    return identify_friction([Path(p) for p in paths], rig_file)


def test_ring_downs_give_sigma0_and_sigma1_of_stiff_seals_on_a_heavy_carriage(heavy_fit):
    fit = heavy_fit
    ringdown = fit.friction.fit["settings"]["ringdown"]
    assert set(ringdown["stderr"]) == {"sigma0", "sigma1"}
    assert ringdown["joint_sigma1"] > 0    # the joint fit's own value is kept beside the ring-down's
    assert any("the ring's frequency gives sigma0" in w for w in fit.warnings)
    for name, tol in TOLERANCE.items():
        assert abs(getattr(fit.friction, name) / getattr(HEAVY, name) - 1) < tol, (name, getattr(fit.friction, name))
    for name in fit.names:
        assert abs(getattr(fit.friction, name) - getattr(HEAVY, name)) < 3 * fit.stderr[name], (name, fit.stderr[name])
