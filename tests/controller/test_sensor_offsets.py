"""Sensor drift the controller sees: ``closed_loop(sensor_offsets=...)``.

A drifting pressure sensor is inside the loop on a real rig; the synthetic sticky rig uses this so
that its logged pressures are exactly what its controller read.
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import CascadeController, closed_loop
from servopneu.plant import Bundle, InputError


def test_offsets_reach_the_controller_readings():
    bundle = Bundle.paper()
    n = 1000
    offsets = np.zeros((3, n))
    offsets[1] = 1000.0                                   # p1 reads 1 kPa high
    run = closed_loop(bundle, CascadeController(bundle), "paper-polynomial", 1.0, check_stability=False,
                      sensor_offsets=offsets)
    np.testing.assert_allclose(run["p1_meas"] - run["p1"], 1000.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run["p2_meas"] - run["p2"], 0.0, atol=1e-9)
    clean = closed_loop(bundle, CascadeController(bundle), "paper-polynomial", 1.0, check_stability=False)
    # the controller acts on the biased reading: the true pressure difference ends lower
    assert not np.allclose(run["u"], clean["u"])


def test_offsets_of_the_wrong_shape_are_rejected():
    bundle = Bundle.paper()
    with pytest.raises(InputError, match=r"sensor_offsets: expected finite offsets of shape \(3, 1000\)"):
        closed_loop(bundle, CascadeController(bundle), "paper-polynomial", 1.0, check_stability=False,
                    sensor_offsets=np.zeros((2, 1000)))
