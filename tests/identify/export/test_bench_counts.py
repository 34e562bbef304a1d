"""scripts/bench_export.py counts the libm calls a step makes: on inputs where the count follows from
the controller's equations, the counting build finds that count.

A piston moving at 50 mm/s while the chamber pressures swing in opposition between 1.8 and 4.2 bar:
each step with friction compensation evaluates m(v) (one atan), g(v) (one exp) and, once v_hat is
not zero, the observer's exact step (one expm1); the ISO 6358 inverse evaluates psi on the two
valve paths of the command's sign, with a pow only where the path is subsonic (pressure ratio above
b = 0.4): for u > 0 supply->1 (p1/ps) and 2->exhaust (p_atm/p2), for u < 0 supply->2 (p2/ps) and
1->exhaust (p_atm/p1).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from servopneu.datasets.rigs import iso_valve_rig
from servopneu.identify.export import build
from servopneu.plant import Bundle

from .conftest import export_with

SCRIPT = Path(__file__).resolve().parents[3] / "scripts" / "bench_export.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_export", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


def _inputs(n: int = 300, dt: float = 1e-3):
    t = np.arange(n) * dt
    y = 0.3 + 0.05 * t
    swing = 1.2e5 * np.sin(2 * np.pi * 3 * t)
    measured = np.array([y, 3.0e5 + swing, 3.0e5 - swing])
    # the reference ahead of, then behind the piston: commands of both signs
    y_d = y + 0.02 * np.sin(2 * np.pi * 5 * t)
    reference = np.array([y_d, np.full(n, 0.05), np.zeros(n), np.zeros(n)])
    return measured, reference


@pytest.mark.parametrize("family,compensation", [("iso6358", True), ("iso6358", False), ("perondi-guenther", True)])
def test_counted_calls_are_the_equations_calls(bench, tmp_path, family, compensation):
    bundle = iso_valve_rig().truth if family == "iso6358" else Bundle.paper()
    export = export_with(tmp_path, bundle, {"friction_compensation": compensation})
    measured, reference = _inputs()
    u = build(export.source_path).commands(measured, reference)
    counts = bench.libm_counts(bench.counting_build(export.source_path, tmp_path), measured, reference)
    assert counts.shape == (measured.shape[1], len(bench.FUNCTIONS))
    assert (u > 0).sum() > 50 and (u < 0).sum() > 50
    col = {name: counts[:, i] for i, name in enumerate(bench.FUNCTIONS)}
    on = 1 if compensation else 0
    assert np.all(col["exp"] == on) and np.all(col["atan"] == on) and np.all(col["sqrt"] == 0)
    assert col["expm1"][0] == 0 and np.all(col["expm1"][1:] == on)       # v_hat = 0 at the first step
    p1, p2 = measured[1], measured[2]
    ps, p_atm, b = bundle.valve.supply_pressure, bundle.valve.atmospheric_pressure, 0.4
    subsonic = np.where(u > 0, (p1 / ps > b).astype(int) + (p_atm / p2 > b), (p2 / ps > b).astype(int) + (p_atm / p1 > b))
    expected_pow = subsonic if family == "iso6358" else np.zeros(u.size)
    if family == "iso6358":
        assert np.all(bundle.valve.kernel.coef[:, 1] == b) and {0, 1} <= set(subsonic.tolist())
    assert np.array_equal(col["pow"], expected_pow)
