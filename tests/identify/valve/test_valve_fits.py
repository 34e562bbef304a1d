"""Per-path fits (perondi.py, iso.py), dead zone, opening and separability on data with a known answer."""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.identify.valve import iso, perondi
from servopneu.identify.valve.paths import PathData, build_opening, dead_zone_from_openings, opening_curvature
from servopneu.identify.valve.separability import doubtful, rank_one_share

PS, PA, T = 7e5, 101325.0, 293.15


def _path(q_of, charging: bool, amps=(0.8, 1.6, 5.0), openings=(0.125, 0.291667, 1.0), noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    p, g = [], []
    for k in range(len(amps)):
        pk = np.linspace(PA + 2e4, PS - 2e4, 150)
        p.append(pk)
        g.append(np.full(pk.size, k))
    p, g = np.concatenate(p), np.concatenate(g)
    x = (p - PA) / (PS - PA)
    q = np.asarray(openings)[g] * q_of(x, p)
    q = q + rng.normal(0.0, noise, q.size) if noise else q
    sigma = np.full(q.size, max(noise, 1e-5))
    return PathData(1 if charging else 2, 1, p, q, sigma, g, np.asarray(amps, float), PS, PA, T)


def test_perondi_recovers_a_known_branch_and_openings_exactly():
    coef = (1.2e-2, -3e-3, 4e-3)
    data = _path(lambda x, p: (1 - x) * np.polynomial.polynomial.polyval(x, coef), charging=True)
    fit = perondi.fit_path(data, degrees=(1, 2, 3))
    assert fit.degree == 2
    np.testing.assert_allclose(fit.power, coef, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(fit.openings, (0.125, 0.291667, 1.0), rtol=1e-6)


def test_bernstein_to_power_is_exact():
    b = np.array([0.3, -0.1, 0.7, 0.2])
    x = np.linspace(0, 1, 11)
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(x, perondi.bernstein_to_power(b)),
                               perondi.bernstein(x, 3) @ b, atol=1e-14)


def test_iso_recovers_b_and_conductance_on_its_own_curve():
    C, b = 1.6e-8, 0.35
    base = _path(lambda x, p: np.zeros_like(x), charging=True)
    unit = iso.unit_flow(base, b, 0.5)
    q = np.array((0.125, 0.291667, 1.0))[base.group] * C * unit
    data = PathData(1, 1, base.p, q, np.full(q.size, 1e-5), base.group, base.amplitudes, PS, PA, T)
    fit = iso.fit_path(data)
    assert fit.b == pytest.approx(b, abs=1e-4)
    assert fit.C == pytest.approx(C, rel=1e-4)


def test_dead_zone_is_the_zero_of_the_line_through_the_two_smallest_openings():
    # opening (u - 0.35) / 4.65 sampled at 0.8 and 1.6 V: the line meets zero at 0.35 V
    amps = np.array([0.8, 1.6, 5.0])
    assert dead_zone_from_openings(amps, (amps - 0.35) / 4.65) == pytest.approx(0.35, abs=1e-12)
    assert opening_curvature(amps, (amps - 0.35) / 4.65) == pytest.approx(0.0, abs=1e-9)
    assert opening_curvature(amps, ((amps - 0.35) / 4.65) ** 1.5) > 20.0
    op = build_opening({(1, 1): (0.35, amps, (amps - 0.35) / 4.65), (1, -1): (0.2, amps, (amps - 0.2) / 4.8),
                        (2, 1): (0.3, amps, (amps - 0.3) / 4.7), (2, -1): (0.25, amps, (amps - 0.25) / 4.75)})
    assert op(1, 0.35) == 0.0 and op(1, 0.36) > 0.0 and op(1, -0.2) == 0.0
    assert op(2, 5.0) == 1.0 and op(2, -0.25) == 0.0 and op(2, 1.6) == pytest.approx(1.3 / 4.7)


def test_separability_flags_a_map_that_is_not_a_product():
    product = _path(lambda x, p: 1e-2 * (1 - x) * (1 + x), charging=True, noise=5e-5, seed=5)
    s = rank_one_share(product)
    assert s["share_percent"] > 99.0 and not doubtful(s, 98.0)
    # the opening acts differently at low and high pressure: q = 1e-2 a (1 - x) + 3e-2 sqrt(a) x (1 - x)
    g = product.group
    a = np.array((0.125, 0.291667, 1.0))[g]
    x = product.x
    q = 1e-2 * a * (1 - x) + 3e-2 * np.sqrt(a) * x * (1 - x) + np.random.default_rng(6).normal(0, 5e-5, x.size)
    mixed = PathData(1, 1, product.p, q, product.sigma, g, product.amplitudes, PS, PA, T)
    s = rank_one_share(mixed)
    assert s["share_percent"] < 98.0 and doubtful(s, 98.0)
