"""The valve map built from its paths' openings and branches (plant.valve_record), and rebuilt from its
fit record with a parameter vector in place of the record's own (the Monte Carlo's draw).

Truths are random (seeded) Perondi-Guenther maps of degree 0 (P(x) = c per path, so the charging
branch is (1 - x) c, the discharging one x c: Perondi and Guenther 2003) with openings linear from
the dead zone: the flow at any command and pressure is then known in closed form.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from servopneu.plant import BundleError
from servopneu.plant.valve import PATHS
from servopneu.plant.valve_record import (
    PATH_SIDES,
    bernstein_to_power,
    opening_zero,
    record_parameters,
    valve_from_paths,
    valve_from_record,
)

PS, PA, T = 6.0e5, 1.013e5, 293.15
CONDITIONS = {"supply_pressure": PS, "atmospheric_pressure": PA, "supply_temperature": T}
RANGE = (-5.0, 5.0)


def _truth(seed: int) -> dict[str, dict]:
    """Four paths: dead zone dz [V], openings (u - dz) / (u_max - dz) at three amplitudes, P = c [kg/s]."""
    rng = np.random.default_rng(seed)
    paths = {}
    for name in PATHS:
        dz = float(rng.uniform(0.05, 0.6))
        amps = np.sort(rng.uniform(dz + 0.2, 4.9, 3))
        openings = (amps - dz) / (amps[-1] - dz)
        paths[name] = {"dead_zone_V": dz, "amplitudes_V": amps.tolist(), "openings": openings.tolist(),
                       "bernstein_coefficients": [float(rng.uniform(1e-3, 1e-2))],
                       "nonnegative_bernstein_constraint": True}
    return paths


def _expected(paths: dict, chamber: int, p: np.ndarray, u: float) -> np.ndarray:
    """The closed-form flow into ``chamber`` [kg/s] at pressure p [Pa] and command u [V]."""
    sign = 1 if u > 0 else -1
    name = next(n for n, side in PATH_SIDES.items() if side == (chamber, sign))
    det = paths[name]
    a = np.interp(abs(u), [det["dead_zone_V"], *det["amplitudes_V"]], [0.0, *det["openings"]], left=0.0)
    x = (p - PA) / (PS - PA)
    c = det["bernstein_coefficients"][0]
    return a * (1.0 - x) * c if name.startswith("supply") else -a * x * c


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_valve_from_paths_gives_the_closed_form_flow(seed):
    paths = _truth(seed)
    valve = valve_from_paths("perondi-guenther", paths, CONDITIONS, RANGE)
    p = np.linspace(PA, PS, 9)
    for chamber in (1, 2):
        for det in paths.values():
            for u in (det["amplitudes_V"][0] * 0.5 + det["dead_zone_V"] * 0.5, det["amplitudes_V"][1]):
                for signed in (u, -u):
                    np.testing.assert_allclose(valve.mass_flow(chamber, p, np.full_like(p, signed)),
                                               _expected(paths, chamber, p, signed), rtol=1e-9, atol=1e-15)


def test_bernstein_to_power_is_the_same_polynomial():
    rng = np.random.default_rng(5)
    b = rng.uniform(-1.0, 1.0, 5)
    x = np.linspace(0.0, 1.0, 11)
    direct = sum(bj * math.comb(4, j) * x ** j * (1 - x) ** (4 - j) for j, bj in enumerate(b))
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(x, bernstein_to_power(b)), direct, atol=1e-12)


def _recorded(seed: int):
    paths = _truth(seed)
    valve = valve_from_paths("perondi-guenther", paths, CONDITIONS, RANGE)
    return paths, dataclasses.replace(valve, fit={"settings": {"paths": paths}})


@pytest.mark.parametrize("seed", [3, 4])
def test_record_rebuilds_its_own_map(seed):
    paths, valve = _recorded(seed)
    vector = record_parameters(valve)
    assert len(vector) == 4 * (3 + 1)          # three openings and one coefficient per path
    assert vector[f"{PATHS[0]}.bernstein_0"] == paths[PATHS[0]]["bernstein_coefficients"][0]
    rebuilt = valve_from_record(valve)
    p, u = np.meshgrid(np.linspace(PA, PS, 7), np.linspace(*RANGE, 41))
    for chamber in (1, 2):
        np.testing.assert_allclose(rebuilt.mass_flow(chamber, p, u), valve.mass_flow(chamber, p, u),
                                   rtol=1e-12, atol=1e-15)


def test_a_drawn_opening_moves_the_dead_zone_to_the_line_through_the_two_smallest():
    paths, valve = _recorded(6)
    name = PATHS[0]
    det = paths[name]
    u1, u2 = det["amplitudes_V"][:2]
    a1, a2 = det["openings"][0] * 0.8, det["openings"][1]
    rebuilt = valve_from_record(valve, {f"{name}.opening_at_{u1:g}V": a1})
    dz = u1 - a1 * (u2 - u1) / (a2 - a1)
    assert opening_zero([u1, u2], [a1, a2]) == pytest.approx(dz, rel=1e-12)
    # supply_to_chamber_1 is chamber 1 at u > 0: closed at the new dead zone, open just above it
    p = np.array([PA])
    assert rebuilt.mass_flow(1, p, np.array([dz]))[0] == pytest.approx(0.0, abs=1e-15)
    assert rebuilt.mass_flow(1, p, np.array([0.5 * (dz + u1)]))[0] == pytest.approx(
        0.5 * a1 * det["bernstein_coefficients"][0], rel=1e-9)


@pytest.mark.parametrize("values, message", [
    ({f"{PATHS[1]}.opening_at_{{u}}V": 1.2}, "not increasing within"),
    ({f"{PATHS[2]}.bernstein_0": -1e-3}, "negative Bernstein"),
    ({"supply_to_chamber_3.bernstein_0": 1e-3}, "not a parameter of the fit record"),
])
def test_a_draw_outside_the_physical_bounds_is_refused(values, message):
    paths, valve = _recorded(7)
    u = paths[PATHS[1]]["amplitudes_V"][0]
    values = {k.replace("{u}", f"{u:g}"): v for k, v in values.items()}
    with pytest.raises(BundleError, match=message):
        valve_from_record(valve, values)


def test_a_section_without_path_details_names_what_is_missing():
    _, valve = _recorded(8)
    with pytest.raises(BundleError, match="settings.paths: missing"):
        valve_from_record(dataclasses.replace(valve, fit={}))
    paths = _truth(8)
    del paths[PATHS[3]]
    with pytest.raises(BundleError, match=f"{PATHS[3]}: missing"):
        valve_from_paths("perondi-guenther", paths, CONDITIONS, RANGE)
