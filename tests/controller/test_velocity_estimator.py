"""The complementary velocity estimator (``complementary_tau``), an option beyond the paper.

The paper's estimate is a filtered backward difference of y. Sensor noise on y then reaches the
friction observer, where m(v_hat) >= 0 rectifies it and drains z_hat during holds: with
SensorNoise.typical() the holding error of a long hold settles near -3 mm. The complementary
filter integrates the model's acceleration (A p_Delta - F_hat)/M at high frequency and uses the
differenced position only below 1/(2 pi tau_c); with a calibrated model it removes that drain.
With a wrong model it biases v_hat by about tau_c times the acceleration error.
Measured (paper rig, 20 s hold): hold mean -2.97 mm (paper filter) vs -0.21 mm (tau_c = 50 ms).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from servopneu.controller import CascadeController, PaperPolynomial, SensorNoise, closed_loop
from servopneu.datasets import RIGS
from servopneu.plant import Bundle


def _run(plant, controller, reference, t_end, seed=0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return closed_loop(plant, controller, reference, t_end, noise=SensorNoise.typical(), seed=seed,
                           check_stability=False)


@pytest.fixture(scope="module")
def long_holds():
    bundle = Bundle.paper()
    reference = PaperPolynomial(hold=20.0)
    return {tau: _run(bundle, CascadeController(bundle, complementary_tau=tau), reference, 24.0)
            for tau in (0.0, 0.05)}


def _hold_error(run, t0, t1):
    """Mean of y - y_ref over [t0, t1) [m]."""
    sel = (run["t"] >= t0) & (run["t"] < t1)
    return float((run["y"] - run["y_ref"])[sel].mean())


def test_paper_filter_drains_the_observer_on_a_long_noisy_hold(long_holds):
    """With the paper's estimator the error at the end of a 20 s hold exceeds 2 mm (the drain)."""
    assert _hold_error(long_holds[0.0], 19.0, 22.0) < -2e-3  # m


def test_complementary_filter_holds_within_half_a_millimetre(long_holds):
    """With the complementary estimator and the exact model the same hold stays within 0.5 mm,
    and the velocity estimate's error is several times smaller."""
    run = long_holds[0.05]
    assert abs(_hold_error(run, 19.0, 22.0)) < 0.5e-3  # m
    hold = (run["t"] > 10) & (run["t"] < 20)
    paper = long_holds[0.0]
    assert (run["v_hat"] - run["v"])[hold].std() < 0.25 * (paper["v_hat"] - paper["v"])[hold].std()


def test_complementary_filter_biases_velocity_when_the_model_is_wrong():
    """On the sticky rig (friction 30 % above the controller's nominal model) the complementary
    estimate is biased — the price of trusting the model: mean |v_hat - v| grows with tau_c."""
    rig = RIGS["sticky"]()
    errors = []
    for tau in (0.0, 0.05):
        run = _run(rig.truth, CascadeController(rig.controller_bundle, complementary_tau=tau), "paper-polynomial", 8.0)
        errors.append(float(np.mean(np.abs(run["v_hat"] - run["v"]))))
    assert errors[1] > 5 * errors[0]


def test_complementary_tau_survives_the_settings_round_trip():
    c = CascadeController(Bundle.paper(), complementary_tau=0.02)
    assert CascadeController.from_settings(c.bundle, c.settings()) == c
    with pytest.raises(ValueError, match="complementary_tau"):
        CascadeController(Bundle.paper(), complementary_tau=-1.0)
