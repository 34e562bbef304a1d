"""The exported C drives the simulator: the paper's experiment with the C controller in the loop
tracks as the workbench's closed loop does, within 1e-6 mm RMS of the tracking-error difference.

The paper's experiment is scripts/paper_experiment.py's: Bundle.paper() as plant and controller
model, the paper's gains, SensorNoise.typical() (seeded), 16 s of the polynomial and of the sine,
each with and without friction compensation; its statistics over the script's evaluation windows.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from servopneu.controller import CascadeController, SensorNoise, closed_loop, tracking_error
from servopneu.identify.export import build
from servopneu.plant import Bundle

from .conftest import export_with, varied_iso

SCRIPT = Path(__file__).resolve().parents[3] / "scripts" / "paper_experiment.py"
DURATION = 16.0
SEED = 4
#: RMS of e_C - e_workbench [m]: 1e-6 mm
RMS_TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def paper_experiment():
    spec = importlib.util.spec_from_file_location("paper_experiment", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


def test_the_paper_experiment_with_the_exported_controller_in_the_loop(paper_experiment, tmp_path):
    bundle, runs = paper_experiment.run(DURATION, SEED, noisy=True)
    assert len(runs) == 4
    rms_c = {}
    for (reference, compensation), frame in runs.items():
        export = export_with(tmp_path / f"{reference}-{compensation}", bundle,
                             {"friction_compensation": compensation})
        c_controller = build(export.source_path)           # fresh: reset state
        c_frame = closed_loop(bundle, c_controller, reference, DURATION, noise=SensorNoise.typical(bundle.rig.stroke),
                              seed=SEED)
        e_py, e_c = tracking_error(frame), tracking_error(c_frame)
        assert np.sqrt(np.mean((e_c - e_py) ** 2)) <= RMS_TOLERANCE, (reference, compensation)
        m_py = paper_experiment.metrics(frame, reference, compensation, DURATION)
        m_c = paper_experiment.metrics(c_frame, reference, compensation, DURATION)
        assert abs(m_c.rms_mm - m_py.rms_mm) <= 1e-6
        rms_c[reference, compensation] = m_c.rms_mm
    # the experiment is the paper's: with the C observer, compensation cuts the error more than 10x
    for reference in ("paper-polynomial", "paper-sine"):
        assert rms_c[reference, False] > 10 * rms_c[reference, True]


def test_a_short_closed_loop_with_own_gains_on_each_compiler(tmp_path, compiler):
    """The ISO 6358 family, the complementary filter and the exact inverse, 2 s of the sine on a plant
    that is not the controller's model (the paper's), quantised noisy sensors."""
    model = varied_iso(21)
    gains = {"KD": 50.0, "lambda": 22.0, "Kp": 140.0, "K": 2.0e-6, "kv": 900.0, "velocity_filter_tau": 0.004,
             "friction_compensation": True, "inverse_blend": 0.0, "complementary_tau": 0.015}
    export = export_with(tmp_path, model, gains)
    plant = Bundle.paper()
    noise = SensorNoise.typical()
    py = closed_loop(plant, CascadeController.from_settings(model, gains), "paper-sine", 2.0, noise=noise, seed=8,
                     check_stability=False)
    c = closed_loop(plant, build(export.source_path, compiler), "paper-sine", 2.0, noise=noise, seed=8)
    diff = tracking_error(c) - tracking_error(py)
    assert np.sqrt(np.mean(diff**2)) <= RMS_TOLERANCE
    assert np.max(np.abs(c["u"].to_numpy() - py["u"].to_numpy())) <= 1e-9
    assert np.ptp(py["y"].to_numpy()) > 0.5                 # it moved across the stroke
