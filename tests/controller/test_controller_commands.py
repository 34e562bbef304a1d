"""The controller alone (controller_commands) and the closed loop around a callable controller step.

controller_commands fed a closed-loop run's readings and reference is that run's controller: the
same commands, velocity estimates and observer states bit for bit. closed_loop with a callable step
runs the same sensors and plant as the compiled loop: a step that holds a constant command gives
the open-loop simulation of that command.
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import CascadeController, SensorNoise, closed_loop, controller_commands
from servopneu.controller.references import make_reference, sample_reference
from servopneu.plant import Bundle, LuGre, simulate
from servopneu.plant.errors import InputError


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


@pytest.mark.parametrize("gains", [{}, {"complementary_tau": 0.02, "KD": 55.0},
                                   {"friction_compensation": False, "velocity_filter_tau": 0.0}])
def test_controller_commands_are_the_closed_loops(bundle, gains):
    model = bundle.replace(friction=LuGre(sigma0=6000.0, sigma1=80.0, sigma2=95.0, Fc=30.0, Fs=36.0, vs=0.025))
    controller = CascadeController(model, **gains)
    run = closed_loop(bundle, controller, "paper-sine", 3.0, noise=SensorNoise.typical(), seed=6, check_stability=False)
    measured = run[["y_meas", "p1_meas", "p2_meas"]].to_numpy().T
    reference = sample_reference(make_reference("paper-sine", 1.0), run["t"].to_numpy(), 1.0)
    alone = controller_commands(controller, measured, reference, 1e-3)
    for column in ("u", "v_hat", "z_hat", "F_hat", "p_delta_d"):
        assert np.array_equal(alone[column].to_numpy(), run[column].to_numpy()), column
    assert np.ptp(alone["u"].to_numpy()) > 1.0


def test_a_callable_step_drives_the_same_plant_and_sensors(bundle):
    calls = []

    def hold(y, p1, p2, y_d, v_d, a_d, j_d):
        calls.append((y, p1, p2, y_d))
        return 0.7

    noise = SensorNoise(position_std=1e-5, position_lsb=2e-5, pressure_std=200.0, pressure_lsb=20.0)
    run = closed_loop(bundle, hold, "paper-polynomial", 0.5, noise=noise, seed=2, y0=0.3, p0=(3e5, 3.5e5))
    ref = simulate(bundle, np.full(500, 0.7), 1e-3, y0=0.3, p0=(3e5, 3.5e5))
    for column in ("y", "v", "p1", "p2", "z"):
        assert np.allclose(run[column].to_numpy(), ref[column].to_numpy(), rtol=1e-12, atol=0.0), column
    assert run["y"].iloc[-1] > 0.35                          # the command moved the piston
    # the step saw the quantised noisy readings of the run, and the reference in order
    assert np.array_equal(np.array(calls)[:, 0], run["y_meas"].to_numpy())
    assert np.allclose(np.array(calls)[:, 0] / 2e-5, np.round(np.array(calls)[:, 0] / 2e-5), atol=1e-6)
    assert np.array_equal(np.array(calls)[:, 3], run["y_ref"].to_numpy())
    assert run["z_hat"].isna().all() and run.attrs["friction_compensation"] is None


def test_bad_controllers_and_inputs_are_named(bundle):
    ticks = []

    def fails_at_tick_3(*readings):
        ticks.append(readings)
        return float("nan") if len(ticks) == 4 else 0.0

    with pytest.raises(InputError, match="controller: the callable step returned u = nan at t = 0.003 s"):
        closed_loop(bundle, fails_at_tick_3, "paper-sine", 0.01)
    with pytest.raises(InputError, match="controller: expected a CascadeController or a callable step"):
        closed_loop(bundle, 3.0, "paper-sine", 0.01)
    controller = CascadeController(bundle)
    with pytest.raises(InputError, match=r"measured: expected finite readings y, p1, p2 of shape \(3, N\)"):
        controller_commands(controller, np.zeros((2, 5)), np.zeros((4, 5)), 1e-3)
    with pytest.raises(InputError, match=r"reference: expected a finite y_d and 3 derivatives of shape \(4, 5\)"):
        controller_commands(controller, np.ones((3, 5)), np.zeros((4, 4)), 1e-3)
    with pytest.raises(InputError, match="dt"):
        controller_commands(controller, np.ones((3, 5)), np.zeros((4, 5)), 0.0)
