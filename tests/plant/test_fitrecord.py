"""Fit records in a bundle section's ``fit`` (issue 7, item 3; docs/reference/bundle.md).

A record carries value/stderr/unit per parameter, the covariance with its parameter order, fit
statistics (points, residual RMS with unit, fit % = 100 (1 - NRMSE), AIC/BIC), the data used,
method and settings. Older free-form ``fit`` notes still load.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from servopneu.plant import Bundle, BundleError, FitRecord, LuGre, write_bundle_section

NAMES = ["sigma0", "Fc", "Fs"]
COV = [[1.44e4, 3.0, 2.0], [3.0, 0.04, 0.03], [2.0, 0.03, 0.09]]


def _record_dict() -> dict:
    return {
        "method": "least squares (lmfit, leastsq) on steady-state friction",
        "settings": {"velocity_window": [0.005, 0.2], "max_nfev": 2000, "weights": None},
        "parameters": {"sigma0": {"value": 4500.0, "stderr": 120.0, "unit": "N/m"},
                       "Fc": {"value": 32.9, "stderr": 0.2, "unit": "N"},
                       "Fs": {"value": 38.5, "stderr": 0.3, "unit": "N"},
                       "vs": {"value": 0.02, "stderr": None, "unit": "m/s"}},
        "covariance": {"parameters": NAMES, "matrix": COV},
        "statistics": {"points": 12000, "residual_rms": 0.81, "residual_unit": "N", "fit_percent": 93.4,
                       "aic": -1234.5, "bic": -1200.25},
        "data": [{"path": "logs/sweep.mcap", "sha256": "0123456789abcdef" * 4,
                  "segments": [{"start": 1.0, "end": 4.5, "label": "v = 0.05 m/s"}]}],
        "families": {"lugre": {"points": 12000, "residual_rms": 0.81, "residual_unit": "N", "fit_percent": 93.4,
                               "aic": -1234.5, "bic": -1200.25},
                     "coulomb-viscous": {"points": 12000, "residual_rms": 1.9, "residual_unit": "N",
                                         "fit_percent": 84.0, "aic": -800.0, "bic": -780.0}},
        "warnings": ["sigma1 not identifiable from these logs; held at its prior"],
    }


def test_round_trip_and_json():
    d = _record_dict()
    rec = FitRecord.from_dict(d)
    assert rec.to_dict() == d
    assert FitRecord.from_dict(json.loads(json.dumps(rec.to_dict()))) == rec
    assert rec.statistics["points"] == 12000 and rec.covariance["parameters"] == NAMES
    built = FitRecord(method=d["method"], settings=d["settings"], parameters=d["parameters"],
                      covariance=d["covariance"], statistics=d["statistics"], data=d["data"],
                      families=d["families"], warnings=d["warnings"])
    assert built == rec
    # to_dict is a copy: changing it does not change the record
    out = rec.to_dict()
    out["parameters"]["sigma0"]["value"] = 1.0
    assert rec.parameters["sigma0"]["value"] == 4500.0


def test_optional_parts_default():
    rec = FitRecord.from_dict({"method": "m", "parameters": {}, "statistics":
                               {"points": 3, "residual_rms": 0.0, "residual_unit": "N"}})
    assert rec.covariance is None and rec.correlation() is None
    assert rec.data == () and rec.families == {} and rec.warnings == ()
    assert rec.statistics == {"points": 3, "residual_rms": 0.0, "residual_unit": "N",
                              "fit_percent": None, "aic": None, "bic": None}


def test_correlation_from_covariance():
    rho = FitRecord.from_dict(_record_dict()).correlation()
    c = np.array(COV)
    expected = c / np.sqrt(np.outer(np.diag(c), np.diag(c)))
    assert rho["parameters"] == NAMES
    np.testing.assert_allclose(rho["matrix"], expected, rtol=1e-15)
    np.testing.assert_allclose(np.diag(rho["matrix"]), 1.0, rtol=1e-15)
    assert rho["matrix"][1][2] == pytest.approx(0.03 / math.sqrt(0.04 * 0.09), rel=1e-15)  # 0.5


def _set(d, path, value):
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


_DELETE = object()


@pytest.mark.parametrize("path, value, expected", [
    (("covariance", "matrix"), [[1.0, 0.0], [0.0, 1.0]], r"fit\.covariance\.matrix: expected 3 rows"),
    (("covariance", "matrix"), [[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]],
     r"fit\.covariance\.matrix\[1\]: expected 3 values \(a square matrix\)"),
    (("covariance", "matrix"), [[1.0, 0.5, 0.0], [0.4, 1.0, 0.0], [0.0, 0.0, 1.0]],
     r"fit\.covariance\.matrix: expected a symmetric matrix"),
    (("covariance", "matrix"), [[1.0, 0.0, 0.0], [0.0, math.nan, 0.0], [0.0, 0.0, 1.0]],
     r"fit\.covariance\.matrix\[1\]\[1\]: expected a finite number"),
    (("covariance", "matrix"), [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
     r"fit\.covariance\.matrix\[0\]\[0\]: expected a non-negative variance"),
    (("covariance", "parameters"), ["sigma0", "Fc", "sigma9"], r"fit\.covariance\.parameters\[2\]: expected one of"),
    (("covariance", "parameters"), ["sigma0", "Fc", "Fc"], r"fit\.covariance\.parameters: expected distinct"),
    (("statistics", "points"), 0, r"fit\.statistics\.points: expected a positive integer, found 0"),
    (("statistics", "points"), 12.5, r"fit\.statistics\.points: expected a positive integer"),
    (("statistics", "points"), True, r"fit\.statistics\.points: expected a positive integer"),
    (("statistics", "fit_percent"), 100.5, r"fit\.statistics\.fit_percent: expected a finite number in \(-inf, 100\]"),
    (("statistics", "residual_rms"), -0.1, r"fit\.statistics\.residual_rms: expected a non-negative finite number \[N\]"),
    (("statistics", "aic"), math.inf, r"fit\.statistics\.aic: expected a finite number"),
    (("statistics", "residual_unit"), _DELETE, r"fit\.statistics\.residual_unit: missing"),
    (("statistics", "r2"), 0.9, r"fit\.statistics: unknown key 'r2'"),
    (("parameters", "Fc", "value"), math.nan, r"fit\.parameters\.Fc\.value: expected a finite number \[N\]"),
    (("parameters", "Fc", "stderr"), -1.0, r"fit\.parameters\.Fc\.stderr: expected a non-negative finite number"),
    (("parameters", "Fc", "stdev"), 1.0, r"fit\.parameters\.Fc: unknown key 'stdev'; did you mean 'stderr'"),
    (("data", 0, "sha256"), "abc", r"fit\.data\[0\]\.sha256: expected 64 lowercase hex digits"),
    (("data", 0, "path"), _DELETE, r"fit\.data\[0\]\.path: missing"),
    (("families", "lugre", "fit_percent"), 120.0, r"fit\.families\.lugre\.fit_percent"),
    (("settings", "tol"), math.nan, r"fit\.settings\.tol: expected a finite number"),
    (("warnings",), "one string", r"fit\.warnings: expected a list"),
    (("method",), "", r"fit\.method: expected a non-empty string"),
    (("covarience",), None, r"fit: unknown key 'covarience'; did you mean 'covariance'"),
    (("statistics",), _DELETE, r"fit\.statistics: missing"),
])
def test_validation_names_the_key(path, value, expected):
    d = _set(copy.deepcopy(_record_dict()), path, value)
    with pytest.raises(BundleError, match=expected):
        FitRecord.from_dict(d)


def test_fit_percent_may_be_negative_and_exactly_100():
    for fp in (100.0, -35.0):
        d = _set(_record_dict(), ("statistics", "fit_percent"), fp)
        assert FitRecord.from_dict(d).statistics["fit_percent"] == fp


def test_record_in_a_bundle_section_is_validated_on_load(tmp_path):
    fr = LuGre.paper()
    rec = FitRecord.from_dict(_record_dict())
    bundle = Bundle(Bundle.paper().rig, friction=LuGre(**{n: getattr(fr, n) for n in fr.names}, fit=rec.to_dict()))
    path = bundle.save(tmp_path / "b.json")
    loaded = Bundle.load(path)
    assert FitRecord.from_dict(loaded.friction.fit, "friction.fit") == rec
    data = json.loads(path.read_text(encoding="utf-8"))
    data["friction"]["fit"]["statistics"]["points"] = -5
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(BundleError, match=r"b\.json: friction\.fit\.statistics\.points: expected a positive integer"):
        Bundle.load(path)


def test_free_form_fit_notes_still_load():
    """Bundle.paper()'s valve fit (method, anchor_pressure, rms_deviation_fraction_of_choked_flow) is a
    note, not a record: it loads as it is."""
    paper = Bundle.paper()
    assert set(paper.valve.fit) == {"method", "anchor_pressure", "rms_deviation_fraction_of_choked_flow"}
    assert Bundle.from_dict(paper.to_dict()).valve.fit == paper.valve.fit


def test_write_bundle_section_refuses_an_invalid_record(tmp_path):
    fr = LuGre.paper()
    bad = _set(_record_dict(), ("covariance", "matrix"), [[1.0]])
    section = LuGre(**{n: getattr(fr, n) for n in fr.names}, fit=bad)
    with pytest.raises(BundleError, match=r"friction\.fit\.covariance\.matrix: expected 3 rows"):
        write_bundle_section(tmp_path / "b.json", "friction", section, rig=Bundle.paper().rig)
    assert not (tmp_path / "b.json").exists()
