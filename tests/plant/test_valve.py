"""Valve mass-flow models: Perondi-Guenther separable map and ISO 6358.

References
----------
* docs/explanation/models.md#valve-mass-flow: the separable form q_mi = f_pi(p_i, sign u) f_ui(u), its physical ends
  (charging -> 0 as p -> ps, discharging -> 0 as p -> p_atm), the ISO 6358 formulas with
  rho0 = 1.185 kg/m^3 and T0 = 293.15 K (ISO 8778), and the inverse of eq. 38.
* paper, "The Pneumatic Positioning System": Q_N = 7.10e-3 m^3/s (420 L/min), 4 % dead zone
  (|u| <= 0.2 V of +-5 V); eq. 14 (u_hat) and eq. 38 (its inverse).
* docs/reference/rig-file.md#schema: positive u fills chamber 1 (and so empties chamber 2).
* FESTO rates the nominal flow at 6 bar gauge (7 bar abs) upstream with a 1 bar drop.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from servopneu.plant import (
    P_ATM,
    RHO0,
    T0,
    BundleError,
    InputError,
    ISO6358Valve,
    Opening,
    PerondiGuenther,
    RigGeometry,
)
from servopneu.plant.valve import valve_from_dict

ISO = ISO6358Valve.paper()
PG = PerondiGuenther.paper()
VALVES = [pytest.param(PG, id="perondi-guenther"), pytest.param(ISO, id="iso6358")]
PS = 7.0e5  # the paper's assumed supply [Pa abs]
RIG = RigGeometry.paper()
RRT = RIG.heat_capacity_ratio * RIG.gas_constant * RIG.temperature
Q_N = 7.10e-3  # paper's measured nominal flow [m^3/s ANR]


def iso_formula(p_up, p_down, C, b, m, T_up=293.15):
    """ISO 6358 as printed in docs/explanation/models.md#valve-mass-flow (no laminar region), written independently of the package."""
    r = p_down / p_up
    psi = np.where(r <= b, 1.0, np.sqrt(np.clip(1 - ((r - b) / (1 - b)) ** 2, 0, None)) ** (2 * m))
    return C * RHO0 * p_up * np.sqrt(T0 / T_up) * psi


def test_paper_valves_conditions():
    for valve in (PG, ISO):
        assert valve.supply_pressure == PS
        assert valve.atmospheric_pressure == P_ATM == 101_325.0
        assert valve.command_range == (-5.0, 5.0)
        assert valve.opening.u == (-5.0, -0.2, 0.2, 5.0)
    assert RHO0 == 1.185 and T0 == 293.15


# ---------------------------------------------------------------------------------------------
# sign conventions, dead zone, physical ends


@pytest.mark.parametrize("valve", VALVES)
def test_sign_convention(valve):
    """Positive u fills chamber 1 and empties chamber 2; negative u the reverse (docs/explanation/models.md#valve-mass-flow)."""
    p = np.linspace(P_ATM * 1.001, PS * 0.999, 50)
    for u in (0.3, 1.0, 5.0, 7.0):
        assert np.all(valve.mass_flow(1, p, u) > 0)
        assert np.all(valve.mass_flow(2, p, u) < 0)
        assert np.all(valve.mass_flow(1, p, -u) < 0)
        assert np.all(valve.mass_flow(2, p, -u) > 0)
        # a symmetric valve: chamber 2 under -u is chamber 1 under +u
        np.testing.assert_allclose(valve.mass_flow(2, p, -u), valve.mass_flow(1, p, u), rtol=1e-14)
    with pytest.raises(ValueError, match="chamber"):
        valve.mass_flow(3, 3e5, 1.0)


@pytest.mark.parametrize("valve", VALVES)
def test_dead_zone_and_opening(valve):
    """Zero flow for |u| <= 0.2 V (paper's 4 % dead zone), linear opening to 5 V, flat beyond."""
    p = np.linspace(P_ATM, PS, 41)
    for u in (-0.2, -0.1, 0.0, 0.05, 0.2):
        for chamber in (1, 2):
            np.testing.assert_array_equal(valve.mass_flow(chamber, p, u), 0.0)
    full = valve.mass_flow(1, p[:-1], 5.0)
    assert np.all(np.abs(valve.mass_flow(1, p[:-1], 0.21)) > 0)
    # separable: q(p, u) = a(u) q(p, 5 V), a linear from 0.2 V to 5 V (docs/explanation/models.md#valve-mass-flow)
    for u in (0.2 + 0.25 * 4.8, 2.6, 0.2 + 0.9 * 4.8):
        a = (u - 0.2) / 4.8
        np.testing.assert_allclose(valve.mass_flow(1, p[:-1], u), a * full, rtol=1e-12)
    np.testing.assert_array_equal(valve.mass_flow(1, p, 9.0), valve.mass_flow(1, p, 5.0))


@pytest.mark.parametrize("valve", VALVES)
def test_flow_vanishes_at_the_physical_ends(valve):
    """Charging flow -> 0 as p -> ps, discharging flow -> 0 as p -> p_atm (docs/explanation/models.md#valve-mass-flow), continuously:
    |q| at 1 Pa from the end < 1e-3 of the choked flow, exactly 0 at the end."""
    q_choked = ISO.choked_flow()
    assert valve.mass_flow(1, PS, 5.0) == 0.0
    assert valve.mass_flow(2, PS, -5.0) == 0.0
    assert valve.mass_flow(1, P_ATM, -5.0) == 0.0
    assert valve.mass_flow(2, P_ATM, 5.0) == 0.0
    eps = np.array([1e3, 1e2, 10.0, 1.0])
    charging = valve.mass_flow(1, PS - eps, 5.0)
    discharging = valve.mass_flow(1, P_ATM + eps, -5.0)
    assert np.all(charging > 0) and np.all(np.diff(charging) < 0)
    assert np.all(discharging < 0) and np.all(np.diff(-discharging) < 0)
    assert charging[-1] < 1e-3 * q_choked and -discharging[-1] < 1e-3 * q_choked
    # beyond the ends the flow reverses (chamber above supply vents into the supply line)
    assert valve.mass_flow(1, 1.05 * PS, 5.0) < 0
    assert valve.mass_flow(1, 0.9 * P_ATM, -5.0) > 0


# ---------------------------------------------------------------------------------------------
# ISO 6358


def test_iso_choked_flow():
    """q_m = C rho0 ps (T = T0) for p <= b ps, b = 0.3 (docs/explanation/models.md#valve-mass-flow, ISO 6358); rtol 1e-14."""
    path = ISO.paths["supply_to_chamber_1"]
    C, b = path["C"].value, path["b"].value
    assert b == 0.3
    expected = C * RHO0 * PS
    p = np.linspace(P_ATM, b * PS, 20)
    np.testing.assert_allclose(ISO.mass_flow(1, p, 5.0), expected, rtol=1e-14)
    assert ISO.choked_flow() == pytest.approx(expected, rel=1e-15)
    # docs/explanation/models.md#valve-mass-flow: 420 L/min at b = 0.3 gives C ~ 1.65e-8 m^3/(s Pa) and ~14 g/s choked
    assert C == pytest.approx(1.65e-8, rel=0.02)
    assert expected == pytest.approx(14e-3, rel=0.02)
    # above b ps the flow is subsonic and falls
    assert ISO.mass_flow(1, 0.31 * PS, 5.0) < expected


def test_iso_nominal_flow_is_the_papers_q_n():
    """At 7 bar abs upstream and 6 bar abs downstream, q_m/rho0 = 7.10e-3 m^3/s (paper's Q_N) within
    0.1 %, both through the package and through the printed ISO formula with the package's C, b, m."""
    q = ISO.mass_flow(1, 6.0e5, 5.0)
    assert q / RHO0 == pytest.approx(Q_N, rel=1e-3)
    path = ISO.paths["supply_to_chamber_1"]
    q_formula = iso_formula(PS, 6.0e5, path["C"].value, path["b"].value, path["m"].value)
    assert q_formula / RHO0 == pytest.approx(Q_N, rel=1e-3)
    # the exhaust paths too: chamber at 7 bar venting to 6 bar is not the exhaust case, so check
    # the discharge formula at an arbitrary subsonic point instead
    p = np.array([1.2e5, 1.5e5, 2.5e5, 3.3e5, 5e5, 6.9e5])
    ex = ISO.paths["chamber_1_to_exhaust"]
    np.testing.assert_allclose(-ISO.mass_flow(1, p, -5.0),
                               iso_formula(p, P_ATM, ex["C"].value, ex["b"].value, ex["m"].value), rtol=1e-12)
    sup = ISO.paths["supply_to_chamber_1"]
    p = np.linspace(2.2e5, 6.9e5, 30)  # pressure ratios 0.31 .. 0.986 < 0.999 (laminar region above)
    np.testing.assert_allclose(ISO.mass_flow(1, p, 5.0),
                               iso_formula(PS, p, sup["C"].value, sup["b"].value, sup["m"].value), rtol=1e-12)


def test_perondi_guenther_paper_map_close_to_iso_at_full_opening():
    """PG.paper() is a least-squares fit (P of degree 5) to ISO.paper(), held to the nominal-flow
    point (valve.py docstring).

    Over [p_atm, ps], 401 points, both chambers and directions: RMS deviation < 3 % of the choked
    flow (measured 1.9 % charging, 0.64 % discharging); max deviation < 4 % for x <= 0.9
    (measured 2.8 % / 3.0 %), x = (p - p_atm)/(ps - p_atm). Near supply the polynomial (1 - x) P(x)
    cannot follow ISO's square-root approach to zero flow: up to 8.3 % near x = 0.98 (not asserted
    beyond a 10 % bound).
    """
    q_choked = ISO.choked_flow()
    p = np.linspace(P_ATM, PS, 401)
    x = (p - P_ATM) / (PS - P_ATM)
    for chamber in (1, 2):
        for u in (5.0, -5.0):
            d = (PG.mass_flow(chamber, p, u) - ISO.mass_flow(chamber, p, u)) / q_choked
            assert np.sqrt(np.mean(d**2)) < 0.03, (chamber, u)
            assert np.max(np.abs(d[x <= 0.9])) < 0.04, (chamber, u)
            assert np.max(np.abs(d)) < 0.10, (chamber, u)


def test_perondi_guenther_paper_map_passes_the_nominal_flow():
    """The paper's measured Q_N = 7.10e-3 m^3/s (ANR) at the rating point — 7 bar abs supply into a
    chamber at 6 bar abs, full opening — is reproduced by the PG map within 1 % (paper, "The
    Pneumatic Positioning System"; FESTO rating conditions)."""
    q = PG.mass_flow(1, 6.0e5, 5.0) / RHO0
    assert q == pytest.approx(7.10e-3, rel=0.01)
    assert PG.mass_flow(2, 6.0e5, -5.0) / RHO0 == pytest.approx(7.10e-3, rel=0.01)


# ---------------------------------------------------------------------------------------------
# broadcasting


@pytest.mark.parametrize("valve", VALVES)
def test_broadcasting_shapes(valve):
    p = np.linspace(2e5, 6e5, 5)[:, None]
    u = np.linspace(-5, 5, 3)
    assert valve.mass_flow(1, p, u).shape == (5, 3)
    assert valve.mass_flow(2, p, 1.0).shape == (5, 1)
    assert valve.mass_flow(1, [3e5], 1.0).shape == (1,)
    scalar = valve.mass_flow(1, 3e5, 1.0)
    assert np.ndim(scalar) == 0 and isinstance(float(scalar), float)
    grid = valve.mass_flow(1, p, u)
    for i in range(5):
        for j in range(3):
            assert grid[i, j] == valve.mass_flow(1, float(p[i, 0]), float(u[j]))
    V1, V2 = RIG.volumes(np.array([0.1, 0.5, 0.9]))
    uh = valve.u_hat(p, 4e5, V1, V2, 2.0, RRT)
    assert uh.shape == (5, 3)
    assert valve.inverse(p, 4e5, V1, V2, uh, RRT).shape == (5, 3)
    assert np.ndim(valve.inverse(3e5, 4e5, 1e-4, 2e-4, 1e5, RRT)) == 0


# ---------------------------------------------------------------------------------------------
# u_hat (eq. 14) and its inverse (eq. 38)


@pytest.mark.parametrize("valve", VALVES)
def test_u_hat_is_eq14(valve):
    rng = np.random.default_rng(14)
    p1, p2 = rng.uniform(P_ATM, PS, (2, 200))
    V1, V2 = RIG.volumes(rng.uniform(0, 1, 200))
    u = rng.uniform(-5, 5, 200)
    expected = RRT * (valve.mass_flow(1, p1, u) / V1 - valve.mass_flow(2, p2, u) / V2)
    np.testing.assert_allclose(valve.u_hat(p1, p2, V1, V2, u, RRT), expected, rtol=1e-14)
    # positive command raises p_Delta, negative lowers it (inside the pressure range)
    assert np.all(valve.u_hat(p1, p2, V1, V2, np.abs(u) + 0.3, RRT) > 0)
    assert np.all(valve.u_hat(p1, p2, V1, V2, -np.abs(u) - 0.3, RRT) < 0)


# an asymmetric valve: different openings per chamber, uneven dead band, command range inside the knots
_ASYM_OPENING = Opening((-5, -2, -0.3, 0.25, 1, 5), (1, 0.6, 0, 0, 0.3, 1), (0.9, 0.5, 0, 0, 0.4, 1))
_ASYM_ISO = ISO6358Valve(_ASYM_OPENING, PS, P_ATM, 293.15, (-4.0, 3.0), paths=ISO.paths)
INVERSE_CASES = VALVES + [
    pytest.param(_ASYM_ISO, id="asymmetric-iso"),
    pytest.param(PerondiGuenther.from_iso6358(_ASYM_ISO), id="asymmetric-pg"),
]


@pytest.mark.parametrize("valve", INVERSE_CASES)
def test_inverse_is_exact_where_reachable_and_saturates_elsewhere(valve):
    """u_hat(inverse(target)) == target, rtol 1e-9 (measured 1.2e-13), seeded batch (seed 38) of 2000
    states with targets up to 1.2x the reachable u_hat; unreachable targets give exactly the end of
    the command range (+-5 V; -4 / +3 V for the asymmetric valve); target 0 gives 0 V; reachable
    nonzero targets never land in the dead zone."""
    rng = np.random.default_rng(38)
    n = 2000
    u_min, u_max = valve.command_range
    p1, p2 = rng.uniform(P_ATM, PS, (2, n))
    V1, V2 = RIG.volumes(rng.uniform(0, 1, n))
    up = valve.u_hat(p1, p2, V1, V2, u_max, RRT)
    down = valve.u_hat(p1, p2, V1, V2, u_min, RRT)
    frac = rng.uniform(-1.2, 1.2, n)
    target = np.where(frac > 0, frac * up, -frac * down)
    u = valve.inverse(p1, p2, V1, V2, target, RRT)
    reach = (target <= up) & (target >= down) & (target != 0)
    assert 0.7 * n < reach.sum() < 0.9 * n
    np.testing.assert_allclose(valve.u_hat(p1, p2, V1, V2, u, RRT)[reach], target[reach], rtol=1e-9)
    assert np.all((u[reach] > 0.2) | (u[reach] < -0.2)) and np.all((u >= u_min) & (u <= u_max))
    np.testing.assert_array_equal(u[~reach & (target > 0)], u_max)
    np.testing.assert_array_equal(u[~reach & (target < 0)], u_min)
    np.testing.assert_array_equal(valve.inverse(p1, p2, V1, V2, 0.0, RRT), 0.0)
    # monotone: a larger target needs a larger command
    i = np.flatnonzero(reach)[:50]
    u_more = valve.inverse(p1[i], p2[i], V1[i], V2[i], target[i] * 0.9, RRT)
    assert np.all(np.abs(u_more) < np.abs(u[i]))


def test_inverse_with_a_chamber_at_its_end():
    """G -> 0 guard (docs/explanation/models.md#valve-mass-flow): chamber 1 at supply and chamber 2 at atmosphere, a positive
    target is unreachable (no flow possible) and saturates at +5 V, it does not return NaN."""
    V1, V2 = RIG.volumes(0.5)
    for valve in (PG, ISO):
        u = valve.inverse(PS, P_ATM, V1, V2, 1e5, RRT)
        assert u == 5.0
        assert np.isfinite(valve.inverse(PS, P_ATM, V1, V2, -1e5, RRT))


# ---------------------------------------------------------------------------------------------
# bad openings and valve sections


@pytest.mark.parametrize(
    "kwargs, key",
    [
        (dict(u=(-5, 0.2, -0.2, 5)), "valve.opening.u"),  # not ascending
        (dict(u=(-5, -0.2, 0.2, math.nan)), "valve.opening.u"),
        (dict(u=()), "valve.opening.u"),
        (dict(chamber_1=(1, 0, 0)), "valve.opening.chamber_1"),  # one value per knot
        (dict(chamber_2=(1, 0, -0.1, 1)), "valve.opening.chamber_2"),  # negative
        (dict(chamber_1=(1, 0.1, 0.1, 1), u=(-5, -1, 1, 5)), "valve.opening.chamber_1"),  # open at u = 0
        (dict(chamber_2=(0.5, 0, 0, 1, 0.5), u=(-5, -0.2, 0.2, 4, 5)), "valve.opening.chamber_2"),  # not monotone
        (dict(chamber_1=("a", 0, 0, 1)), "valve.opening.chamber_1"),
    ],
)
def test_bad_opening_is_rejected_naming_the_key(kwargs, key):
    good = dict(u=(-5.0, -0.2, 0.2, 5.0), chamber_1=(1.0, 0.0, 0.0, 1.0), chamber_2=(1.0, 0.0, 0.0, 1.0))
    if "u" in kwargs and len(kwargs["u"]) == 5:
        good["chamber_1"] = good["chamber_2"] = (1.0, 0.0, 0.0, 0.5, 1.0)
    with pytest.raises(BundleError, match=key.replace(".", r"\.")):
        Opening(**{**good, **kwargs})


def _set(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = value


_DELETE = object()

PG_DICT = PG.to_dict()
ISO_DICT = ISO.to_dict()


@pytest.mark.parametrize(
    "base, path, value, key",
    [
        (PG_DICT, ("model",), "bernoulli", "valve.model"),
        (PG_DICT, ("pressure_branches",), _DELETE, "valve.pressure_branches"),
        (PG_DICT, ("pressure_branches", "supply_to_chamber_2"), _DELETE, "valve.pressure_branches.supply_to_chamber_2"),
        (PG_DICT, ("pressure_branches", "chamber_1_to_exhaust"), [0.01, math.nan],
         "valve.pressure_branches.chamber_1_to_exhaust"),
        (PG_DICT, ("pressure_branches", "chamber_2_to_exhaust"), [-0.01], "valve.pressure_branches.chamber_2_to_exhaust"),
        (PG_DICT, ("pressure_branches", "supply_to_chamber_1"), [], "valve.pressure_branches.supply_to_chamber_1"),
        (PG_DICT, ("conditions",), _DELETE, "valve.conditions"),
        (PG_DICT, ("conditions", "supply_pressure"), _DELETE, "valve.conditions.supply_pressure"),
        (PG_DICT, ("conditions", "supply_pressure"), 0.9e5, "valve.conditions.supply_pressure"),
        (PG_DICT, ("conditions", "supply_temperature"), -10.0, "valve.conditions.supply_temperature"),
        (PG_DICT, ("command_range",), [1.0, 5.0], "valve.command_range"),
        (PG_DICT, ("command_range",), [-5.0, 0.0, 5.0], "valve.command_range"),
        (PG_DICT, ("opening",), _DELETE, "valve.opening"),
        (PG_DICT, ("opening", "chamber_1"), _DELETE, "valve.opening.chamber_1"),
        (PG_DICT, ("opening", "u"), [-5.0, -0.2, 0.2, 0.1], "valve.opening.u"),
        (ISO_DICT, ("paths",), _DELETE, "valve.paths"),
        (ISO_DICT, ("paths", "chamber_2_to_exhaust"), _DELETE, "valve.paths.chamber_2_to_exhaust"),
        (ISO_DICT, ("paths", "supply_to_chamber_3"), {"C": 1e-8, "b": 0.3, "m": 0.5}, "supply_to_chamber_3"),
        (ISO_DICT, ("paths", "supply_to_chamber_1", "b"), {"value": 1.2}, "valve.paths.supply_to_chamber_1.b"),
        (ISO_DICT, ("paths", "supply_to_chamber_1", "C"), {"value": -1e-8}, "valve.paths.supply_to_chamber_1.C"),
        (ISO_DICT, ("paths", "chamber_1_to_exhaust", "m"), _DELETE, "valve.paths.chamber_1_to_exhaust.m"),
        (ISO_DICT, ("paths", "chamber_1_to_exhaust", "C"), {"value": 1e-8, "unit": "m^3/s"},
         "valve.paths.chamber_1_to_exhaust.C"),
    ],
)
def test_bad_valve_section_is_rejected_naming_the_key(base, path, value, key):
    data = copy.deepcopy(base)
    _set(data, path, value)
    with pytest.raises(InputError, match=key.replace(".", r"\.")) as info:
        valve_from_dict(data)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("valve", VALVES)
def test_valve_dict_round_trip(valve):
    again = valve_from_dict(copy.deepcopy(valve.to_dict()))
    assert type(again) is type(valve)
    assert again.to_dict() == valve.to_dict()
    p = np.linspace(P_ATM, PS, 17)
    np.testing.assert_array_equal(again.mass_flow(1, p, 3.0), valve.mass_flow(1, p, 3.0))


def test_the_paper_map_is_stored_and_is_still_the_least_squares_fit_to_the_iso_valve():
    """PerondiGuenther.paper() is stored, not fitted at import: computed, the fit moved in its last bits
    with the BLAS kernel (OPENBLAS_CORETYPE) and numpy's SIMD level (AVX-512 vs AVX2), and with it the
    paper rig's truth.json and every log simulated with it. It is the same numbers on every machine (the
    bundle stored from main at 0d004ed) and still the fit that from_iso6358 computes, to 1e-9 of the
    choked flow over the whole map."""
    import json
    from pathlib import Path

    stored = json.loads((Path(__file__).parent / "data" / "bundle_main_0d004ed.json").read_text(encoding="utf-8"))
    assert PerondiGuenther.paper().to_dict() == stored["valve"]
    iso = ISO6358Valve.paper()
    fresh = PerondiGuenther.from_iso6358(iso, order=5, anchor_pressure=iso.supply_pressure - 1.0e5)
    p = np.linspace(iso.atmospheric_pressure, iso.supply_pressure, 61)[:, None]
    u = np.linspace(-5.0, 5.0, 41)[None, :]
    choked = float(np.abs(iso.mass_flow(1, np.array([iso.atmospheric_pressure]), 5.0)).max())
    for chamber in (1, 2):
        np.testing.assert_allclose(PerondiGuenther.paper().mass_flow(chamber, p, u), fresh.mass_flow(chamber, p, u),
                                   rtol=0, atol=1e-9 * choked)
    for key, value in fresh.fit["rms_deviation_fraction_of_choked_flow"].items():
        assert PerondiGuenther.paper().fit["rms_deviation_fraction_of_choked_flow"][key] == pytest.approx(value, rel=1e-6)
