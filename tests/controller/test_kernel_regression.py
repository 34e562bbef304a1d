"""The closed loop gives the same numbers as before its kernel took named structures.

Recorded on main (commit 0d004ed, index-read ``ctrl[0..15]`` array and 23 positional kernel
arguments) for four seeded 3 s runs that exercise every branch the controller record selects:
friction compensation on/off, complementary filter, exact inverse (inverse_blend = 0), raw
velocity difference (velocity_filter_tau = 0), quantisation, and a controller model that differs
from the plant (nominal Fc 20 % low, sigma2 30 % high). The kernel's arithmetic is unchanged, so
the numbers agree to rounding (measured: bit-identical); the tolerance 1e-12 relative leaves room
for nothing else.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from servopneu.controller import CascadeController, SensorNoise, closed_loop, tracking_error
from servopneu.plant import Bundle, LuGre

# the bundle as Bundle.paper() made it on main at 0d004ed, stored: its valve is a least-squares fit
# made at import, which another LAPACK build (numpy 2.4.6) moves by ~1e-13, and the raw-difference run
# amplifies that to 1e-5 over 3 s; read from the file the inputs are the recorded ones bit for bit
TRUTH = Bundle.load(Path(__file__).resolve().parents[1] / "plant" / "data" / "bundle_main_0d004ed.json")
_FR = TRUTH.friction
NOMINAL = TRUTH.replace(friction=LuGre(sigma0=_FR.sigma0, sigma1=_FR.sigma1, sigma2=_FR.sigma2 * 1.3, Fc=_FR.Fc * 0.8,
                                       Fs=_FR.Fs, vs=_FR.vs))

# name: (controller bundle, controller settings, run keywords, reference,
#        (final y [m], RMS tracking error [m], sum |u| [V], sum F_hat [N], final p1 [Pa]) on main)
CASES = {
    "defaults_typical_noise": (TRUTH, {}, {"noise": SensorNoise.typical(), "seed": 3}, "paper-polynomial",
                               (0.948336055218131, 0.000628558587931567, 1747.576891377036, 164228.47968128973,
                                508160.76099379413)),
    "complementary_exact_inverse": (TRUTH, {"complementary_tau": 0.02, "inverse_blend": 0.0},
                                    {"noise": SensorNoise.typical(), "seed": 5}, "paper-sine",
                                    (0.3733657550337152, 0.00604080255254591, 3324.314638793084, -16400.74784888437,
                                     605839.946983642)),
    "nominal_model_raw_difference": (NOMINAL, {"Kp": 120.0, "kv": 800.0, "velocity_filter_tau": 0.0},
                                     {"noise": SensorNoise(position_std=1e-5, pressure_lsb=50.0), "seed": 7},
                                     "paper-polynomial",
                                     (0.9419203931893948, 0.011231682517753208, 1737.8029746072182,
                                      158934.07317014868, 506481.445919843)),
    "no_compensation": (NOMINAL, {"friction_compensation": False, "KD": 60.0}, {"seed": 1}, "paper-polynomial",
                        (0.9129830453647153, 0.06843347685443313, 1757.377676926293, 0.0, 504494.57690197596)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_closed_loop_matches_the_numbers_recorded_before_the_named_kernel(name):
    controller_bundle, gains, run, reference, expected = CASES[name]
    controller = CascadeController(controller_bundle, **gains)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # some of these runs break eq. 47 on purpose; the numbers matter here
        frame = closed_loop(TRUTH, controller, reference, 3.0, **run)
    e = tracking_error(frame)
    found = (float(frame["y"].iloc[-1]), float(np.sqrt(np.mean(e**2))), float(frame["u"].abs().sum()),
             float(frame["F_hat"].sum()), float(frame["p1"].iloc[-1]))
    np.testing.assert_allclose(found, expected, rtol=1e-12, atol=0.0)
