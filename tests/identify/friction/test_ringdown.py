"""sigma0 and sigma1 from presliding ring-downs (identify/friction/ringdown.py) on stiff bristles.

Truths set here (none of them the code's defaults), each simulated under the lab's cascade loop
(datasets.presliding_runs, typical sensors: 15 um position noise at 1 kHz): a train of 0.3 mm position
steps makes the bristle mode ring; sigma0 and sigma1 fitted on those windows, the other four at the truth,
started 30 % high and 2.5 times too high (where the joint fit put sigma1 on the sticky rig), must come back
within 5 % and 20 % (issue 9 asks 20 % and 40 %) with the truth inside 3 reported stderr (cluster-robust
and RINGDOWN_UNCERTAINTY in quadrature, as identify friction reports them). Slow presliding sines do not excite the mode: no ring-down fit from them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from servopneu.datasets import SensorModel, SyntheticRig, presliding_runs, sticky_rig
from servopneu.identify.friction.dynamic import find_windows, fixed_substeps
from servopneu.identify.friction.ringdown import EXCITED_FRICTION, excited_windows, fit_ringdown
from servopneu.identify.friction.segments import signals_from_frame
from servopneu.identify.friction.uncertainty_policy import RINGDOWN_UNCERTAINTY
from servopneu.plant import Bundle, LuGre, RigGeometry


def _rig(name: str, friction: LuGre, mass: float) -> SyntheticRig:
    paper = Bundle.paper()
    rig = RigGeometry(**{**paper.rig.to_dict(), "moving_mass": mass})
    return SyntheticRig(name, paper.replace(rig=rig, friction=friction), SensorModel.typical(rig.stroke),
                        controller_bundle=paper.replace(rig=rig), description=f"test truth {name}")


TRUTHS = {
    # sigma2/sigma0 = 1.4 ms and 0.6 ms: below 3 samples at 1 kHz, where the joint fit cannot place sigma1
    "stick-slip seals": lambda: _rig("seals", LuGre(8.0e4, 80.0, 110.0, 40.0, 48.0, 0.008), 4.4),
    "very stiff, damped": lambda: _rig("damped", LuGre(1.6e5, 240.0, 90.0, 30.0, 37.0, 0.012), 2.9),
    "sticky": sticky_rig,
}


def _windows(rig: SyntheticRig, seed: int, **runs):
    out = []
    for run in presliding_runs(rig, seed=seed, **runs):
        sig = signals_from_frame(run.frame, rig.truth.rig, run.name)
        out += find_windows(sig, v_slow=2 * rig.truth.friction.vs)
    return out


@pytest.mark.parametrize("name, seed", [("stick-slip seals", 4), ("very stiff, damped", 5), ("sticky", 6)])
def test_ringdown_recovers_sigma1_on_stiff_bristles(name, seed):
    rig = TRUTHS[name]()
    truth, mass = rig.truth.friction, rig.truth.rig.moving_mass
    windows = _windows(rig, seed, amplitudes=(), frequencies=(), step_amplitudes=(3e-4,))
    start = dataclasses.replace(truth, sigma0=1.3 * truth.sigma0, sigma1=2.5 * truth.sigma1)
    fit = fit_ringdown(windows, start, mass, fixed_substeps(truth, mass, windows[0].dt))
    assert fit is not None and len(fit.windows) >= 8
    assert fit.sigma0 == pytest.approx(truth.sigma0, rel=0.05), (name, fit.sigma0, truth.sigma0)
    assert fit.sigma1 == pytest.approx(truth.sigma1, rel=0.2), (name, fit.sigma1, truth.sigma1)
    for n in ("sigma0", "sigma1"):  # the stderr the pipeline reports: cluster-robust and Type B in quadrature
        reported = math.hypot(fit.stderr[n], RINGDOWN_UNCERTAINTY[n] * getattr(fit, n))
        assert abs(getattr(fit, n) - getattr(truth, n)) < 3 * reported, (name, n)
    assert 0 < fit.stderr["sigma1"] < 0.2 * fit.sigma1 and 0 < fit.stderr["sigma0"] < 0.05 * fit.sigma0
    # sigma1 alone, sigma0 held (where the joint fit's sigma0 stands): sigma0 untouched, sigma1 as well found
    held = fit_ringdown(windows, dataclasses.replace(truth, sigma1=2.5 * truth.sigma1), mass,
                        fixed_substeps(truth, mass, windows[0].dt), vary_sigma0=False)
    assert held.sigma0 == pytest.approx(truth.sigma0, rel=1e-12) and set(held.stderr) == {"sigma1"}
    assert held.sigma1 == pytest.approx(truth.sigma1, rel=0.2), (name, held.sigma1, truth.sigma1)
    # every window used stays below break-away
    assert all(abs(w.friction).max() < EXCITED_FRICTION * truth.Fs * 1.2 for w in fit.windows)


def test_slow_presliding_sines_give_no_ringdown():
    rig = TRUTHS["sticky"]()
    truth, mass = rig.truth.friction, rig.truth.rig.moving_mass
    windows = _windows(rig, 3, amplitudes=(5e-4, 3e-3), frequencies=(0.25,), cycles=1.0)
    nsub = fixed_substeps(truth, mass, windows[0].dt)
    assert excited_windows(windows, truth, mass) == []
    assert fit_ringdown(windows, truth, mass, nsub) is None


@pytest.mark.parametrize("name, seed", [("stick-slip seals", 4), ("sticky", 6)])
def test_ringdown_curves_explain_the_windows_to_the_noise(name, seed):
    """With the ring-down's sigma1 the simulated positions differ from the measured ones by about the position
    noise (RMS within 1.2 x its standard deviation) and by less than with a sigma1 2.5 times too large (the
    joint fit's on the sticky rig)."""
    from servopneu.identify.friction.ringdown import ringdown_curves

    rig = TRUTHS[name]()
    truth, mass = rig.truth.friction, rig.truth.rig.moving_mass
    windows = _windows(rig, seed, amplitudes=(), frequencies=(), step_amplitudes=(3e-4,))
    nsub = fixed_substeps(truth, mass, windows[0].dt)
    wrong = dataclasses.replace(truth, sigma1=2.5 * truth.sigma1)
    fit = fit_ringdown(windows, wrong, mass, nsub)
    curves = ringdown_curves(fit, dataclasses.replace(truth, sigma0=fit.sigma0, sigma1=fit.sigma1), wrong, mass, nsub)
    assert curves["window"].nunique() == len(fit.windows)
    rms = {c: float(np.sqrt(np.mean((curves[c] - curves["y_measured"]) ** 2))) for c in ("y_simulated", "y_joint")}
    assert rms["y_simulated"] < 1.2 * windows[0].y_std and rms["y_simulated"] < rms["y_joint"]
