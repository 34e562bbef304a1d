"""Truths and helpers of the valve identification tests (every RNG seeded).

Three truths: the paper's rig (Perondi-Guenther, ``Bundle.paper()``), the ``iso-valve`` rig (ISO 6358,
b = 0.4, +-10 % asymmetric conductances), and UNSEEN: a valve built here that no fitting code
has seen (6 bar absolute supply, a smaller cylinder, degree-2 pressure polynomials of their own
shape per path, dead zones 0.30-0.42 V different per chamber and sign, a convex piecewise-linear
opening, chambers 15 % apart).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from servopneu.datasets import SensorModel, SyntheticRig
from servopneu.plant import Bundle, Opening, PerondiGuenther, RigGeometry

#: command amplitudes of the test experiments [V]: the two smallest lie on every truth's first
#: (linear) opening segment, which the dead-zone estimate extrapolates
AMPLITUDES = (0.6, 0.9, 1.5, 2.5, 5.0)
CLAMPS = (0.3, 0.7)
SEED = 11


def _opening_curve(dz: float, knots: np.ndarray, exponent: float) -> np.ndarray:
    """A convex opening: linear from the dead zone dz [V] to 0.9 V, then through a power law
    ((|u| - dz)/(5 - dz))^exponent at 0.9, 1.6, 3.0 and 5.0 V, evaluated at |u| = knots."""
    xs = np.array([dz, 0.9, 1.6, 3.0, 5.0])
    ys = np.concatenate([[0.0], ((xs[1:] - dz) / (5.0 - dz)) ** exponent])
    return np.interp(knots, xs, ys, left=0.0)


def unseen_rig() -> SyntheticRig:
    """A rig and valve the fitting code never saw (values set here only)."""
    paper = Bundle.paper()
    rig = RigGeometry(piston_area=3.14e-4, stroke=0.8, dead_volume_1=3.0e-6, dead_volume_2=2.5e-6, moving_mass=2.0,
                      supply_pressure=6.0e5, temperature=293.15)
    dz = {(1, 1): 0.30, (1, -1): 0.42, (2, 1): 0.38, (2, -1): 0.33}
    mags = (0.30, 0.33, 0.38, 0.42, 0.9, 1.6, 3.0, 5.0)
    u = tuple(sorted({0.0, *mags, *(-m for m in mags)}))
    op = {}
    for chamber, exponent in ((1, 1.35), (2, 1.2)):
        values = np.zeros(len(u))
        for sign in (1, -1):
            side = np.array(u) * sign > 0
            values[side] = _opening_curve(dz[(chamber, sign)], np.abs(np.array(u)[side]), exponent)
        op[chamber] = tuple(values)
    opening = Opening(u, op[1], op[2])
    # P(x) of degree 2 per path [kg/s]: charging (1 - x) P(x), discharging x P(x)
    branches = ((9.0e-3, 6.0e-3, 4.0e-3),     # supply -> chamber 1
                (4.0e-3, 5.0e-3, 1.5e-3),     # chamber 1 -> exhaust
                (7.6e-3, 5.4e-3, 3.0e-3),     # supply -> chamber 2
                (3.5e-3, 4.0e-3, 2.5e-3))     # chamber 2 -> exhaust
    valve = PerondiGuenther(opening, rig.supply_pressure, rig.atmospheric_pressure, rig.temperature, (-5.0, 5.0),
                            branches=branches)
    truth = paper.replace(rig=rig, valve=valve)
    return SyntheticRig("unseen", truth, SensorModel.typical(rig.stroke), controller_bundle=truth,
                        description="test-only valve: 6 bar supply, degree-2 branches, dead zones 0.30-0.42 V")


def frames_of(runs, rig: RigGeometry) -> list[pd.DataFrame]:
    """Run frames as read_log returns them (attrs rig and source), without the experiment metadata."""
    out = []
    for r in runs:
        f = r.frame.copy()
        f.attrs.update(rig=rig.to_dict(), source=r.name)
        out.append(f)
    return out


def truth_fit_percent(truth_valve, points: pd.DataFrame, chamber: int, sign: int) -> float:
    """Fit [%] of the identified map against the TRUE mass flow at the fitted points of one path."""
    from servopneu.identify.metrics import fit_percent

    sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
    q_true = truth_valve.mass_flow(chamber, sel["p"].to_numpy(), sel["u"].to_numpy())
    return fit_percent(q_true, sel["q_fit"].to_numpy())


def true_dead_zone(opening: Opening, chamber: int, sign: int) -> float:
    """The largest |u| [V] on one side at which the true opening is still 0."""
    u = np.array(opening.u)
    a = np.array(opening.chamber_1 if chamber == 1 else opening.chamber_2)
    side = (u * sign) >= 0
    return float(np.max(np.abs(u[side & (a == 0.0)])))
