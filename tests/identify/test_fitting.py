"""The lmfit adapter against NIST StRD certified results, and its guarantees: bounds exact (never
swapped or clipped), expression constraints hold with propagated stderr, bad input named.

NIST data and certified values: NIST/ITL Statistical Reference Datasets, nonlinear regression
(https://www.itl.nist.gov/div898/strd/nls/nls_main.shtml), in tests/identify/data/nist_strd.json
(Roszman1 as shipped in lmfit-py's NIST_STRD/Roszman1.dat). NIST certifies parameters and standard
deviations to 11 significant digits; stderr is ``sqrt(diag((JᵀJ)⁻¹)·RSS/(n−p))``.

Tolerances: parameter values 1e-6 relative, standard deviations 1e-4 relative, residual sum of squares
1e-8 relative, reached with solver tolerances ftol = xtol = gtol = 1e-15 (lmfit's 1e-8 default stops
Thurber at ~4e-5). Both NIST starting points of each problem are used.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from servopneu.identify.covariance import RESOLVED_RTOL
from servopneu.identify.fitting import FitError, FitResult, covariance_at, fit_least_squares
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import POSITIVE, Bounds, Parameter

NIST = json.loads((Path(__file__).parent / "data" / "nist_strd.json").read_text())["problems"]
VALUE_RTOL, STDERR_RTOL, RSS_RTOL = 1e-6, 1e-4, 1e-8
TIGHT = dict(ftol=1e-15, xtol=1e-15, gtol=1e-15)


def nist_model(name: str, b: dict[str, float], x: np.ndarray) -> np.ndarray:
    """The certified model of each problem, as NIST states it."""
    if name in ("Misra1a", "BoxBOD"):
        return b["b1"] * (1 - np.exp(-b["b2"] * x))
    if name == "Roszman1":
        return b["b1"] - b["b2"] * x - np.arctan(b["b3"] / (x - b["b4"])) / math.pi
    if name == "Thurber":
        num = b["b1"] + b["b2"] * x + b["b3"] * x**2 + b["b4"] * x**3
        return num / (1 + b["b5"] * x + b["b6"] * x**2 + b["b7"] * x**3)
    raise AssertionError(name)


def test_nist_file_covers_three_difficulties():
    assert {p["difficulty"] for p in NIST.values()} == {"lower", "average", "higher"}
    # the observation counts NIST states (Misra1a 14, Roszman1 25, Thurber 37, BoxBOD 6)
    assert {k: len(p["x"]) for k, p in NIST.items()} == {"Misra1a": 14, "Roszman1": 25, "Thurber": 37, "BoxBOD": 6}


# BoxBOD from start 1 (b = 1, 1) tries steps whose residuals are finite but square to inf in scipy's cost
@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")
@pytest.mark.parametrize("start", ["start1", "start2"])
@pytest.mark.parametrize("name", list(NIST))
def test_nist_certified_values_and_standard_deviations(name, start):
    """Misra1a (lower), Roszman1 (average), Thurber and BoxBOD (higher difficulty)."""
    p = NIST[name]
    x, y = np.array(p["x"]), np.array(p["y"])
    pars = [Parameter(k, v[start], "1") for k, v in p["parameters"].items()]
    r = fit_least_squares(lambda b: y - nist_model(name, b, x), pars, **TIGHT)
    assert r.success and r.warnings == ()
    assert r.ndata == len(x) and r.nvarys == len(pars) and r.names == tuple(p["parameters"])
    for k, cert in p["parameters"].items():
        assert r[k].value == pytest.approx(cert["value"], rel=VALUE_RTOL), k
        assert r[k].stderr == pytest.approx(cert["stderr"], rel=STDERR_RTOL), k
        assert r[k].unit == "1"
    assert r.chisqr == pytest.approx(p["residual_sum_of_squares"], rel=RSS_RTOL)
    assert math.sqrt(r.redchi) == pytest.approx(p["residual_standard_deviation"], rel=RSS_RTOL)
    # the covariance is the one the stderrs come from
    np.testing.assert_allclose(np.sqrt(np.diag(r.covariance)), [r[k].stderr for k in r.names], rtol=1e-12)
    corr = r.correlation()
    np.testing.assert_allclose(np.diag(corr), 1.0, rtol=1e-12)
    np.testing.assert_allclose(corr, corr.T, rtol=1e-12)


def test_nist_misra1a_with_levenberg_marquardt():
    """``method="leastsq"`` (MINPACK) also reaches the certified Misra1a result."""
    p = NIST["Misra1a"]
    x, y = np.array(p["x"]), np.array(p["y"])
    pars = [Parameter(k, v["start2"], "1") for k, v in p["parameters"].items()]
    r = fit_least_squares(lambda b: y - nist_model("Misra1a", b, x), pars, method="leastsq", ftol=1e-15, xtol=1e-15)
    for k, cert in p["parameters"].items():
        assert r[k].value == pytest.approx(cert["value"], rel=VALUE_RTOL)
        assert r[k].stderr == pytest.approx(cert["stderr"], rel=STDERR_RTOL)


def test_aic_bic_are_the_gaussian_likelihood_ones():
    p = NIST["Misra1a"]
    x, y = np.array(p["x"]), np.array(p["y"])
    r = fit_least_squares(lambda b: y - nist_model("Misra1a", b, x),
                          [Parameter(k, v["start2"], "1") for k, v in p["parameters"].items()], **TIGHT)
    n, k = 14, 2
    assert r.aic == pytest.approx(n * math.log(r.chisqr / n) + 2 * k, rel=1e-12)
    assert r.bic == pytest.approx(n * math.log(r.chisqr / n) + math.log(n) * k, rel=1e-12)


# -- a small problem with a known answer: y = a exp(-b x) ------------------------------------------------

X = np.linspace(0.0, 2.0, 41)
Y = 3.0 * np.exp(-1.5 * X)


def decay(v):
    return v["a"] * np.exp(-v["b"] * X) - Y


@pytest.mark.parametrize("method", ["least_squares", "leastsq"])
def test_bounds_are_passed_exactly_and_an_active_bound_is_reported(method):
    """The unconstrained optimum b = 1.5 lies above the upper bound 1.2: the fit stops at 1.2 (not at a
    swapped or clipped value) and says so."""
    r = fit_least_squares(decay, [Parameter("a", 1.0, "m"), Parameter("b", 0.5, "1/s", bounds=Bounds(0.0, 1.2))],
                          method=method)
    assert r["b"].value == pytest.approx(1.2, rel=1e-6)
    assert r["b"].bounds == Bounds(0.0, 1.2)
    assert "b at its upper bound 1.2 1/s" in r.warnings
    assert not any(w.startswith("a ") for w in r.warnings)


def test_lower_bound_zero_is_named_with_its_unit():
    """A friction level whose data want it negative stops at 0 N, with the warning the brief asks for."""
    v = np.linspace(0.1, 1.0, 10)
    force = -2.0 + 5.0 * v                       # Fc + sigma2 v with a negative "Fc"
    r = fit_least_squares(lambda p: p["Fc"] + p["sigma2"] * v - force,
                          [Parameter("Fc", 10.0, "N", bounds=POSITIVE), Parameter("sigma2", 1.0, "N s/m")])
    assert r["Fc"].value == pytest.approx(0.0, abs=1e-9)
    assert "Fc at its lower bound 0 N" in r.warnings


def test_bounds_reversed_are_rejected_never_swapped():
    """Bounds(lower > upper) cannot be built; one smuggled into a frozen Parameter is refused by name."""
    with pytest.raises(InputError):
        Bounds(2.0, 1.0)
    p = Parameter("b", 1.5, "1/s", bounds=Bounds(1.0, 2.0))
    object.__setattr__(p.bounds, "lower", 3.0)          # bypass the frozen check, as a bug could
    with pytest.raises(FitError, match=r"parameter b bounds: expected lower <= upper, found \[3.0, 2.0\]"):
        fit_least_squares(decay, [Parameter("a", 1.0, "m"), p])


def test_expression_constraint_holds_and_its_stderr_is_propagated():
    """Fs = Fc + Fs_excess with Fs_excess >= 0 keeps Fs >= Fc although the data pull Fs below Fc;
    stderr(Fs)^2 = C_FcFc + C_ee + 2 C_Fce (linear propagation through the covariance)."""
    rng = np.random.default_rng(7)
    n = 50
    # data: level Fc = 30 N for the first half, Fs = 25 N for the second (Fs < Fc, i.e. infeasible)
    target = np.r_[np.full(n, 30.0), np.full(n, 25.0)] + 0.5 * rng.standard_normal(2 * n)

    def res(p):
        return np.r_[np.full(n, p["Fc"]), np.full(n, p["Fs"])] - target

    pars = [Parameter("Fc", 20.0, "N", bounds=POSITIVE), Parameter("Fs_excess", 5.0, "N", bounds=POSITIVE),
            Parameter("Fs", 25.0, "N", bounds=POSITIVE)]
    r = fit_least_squares(res, pars, expressions={"Fs": "Fc + Fs_excess"})
    assert r["Fs"].value >= r["Fc"].value
    assert r["Fs"].value == pytest.approx(r["Fc"].value + r["Fs_excess"].value, rel=1e-12)
    assert "Fs_excess at its lower bound 0 N" in r.warnings
    assert r.names == ("Fc", "Fs_excess") and r.nvarys == 2

    # feasible data: the constraint is inactive and the derived stderr is the propagated one
    target2 = np.r_[np.full(n, 30.0), np.full(n, 40.0)] + 0.5 * rng.standard_normal(2 * n)
    r2 = fit_least_squares(lambda p: np.r_[np.full(n, p["Fc"]), np.full(n, p["Fs"])] - target2, pars,
                           expressions={"Fs": "Fc + Fs_excess"})
    assert r2.warnings == ()
    assert r2["Fc"].value == pytest.approx(target2[:n].mean(), rel=1e-7)
    assert r2["Fs"].value == pytest.approx(target2[n:].mean(), rel=1e-7)
    c = r2.covariance
    assert r2["Fs"].stderr == pytest.approx(math.sqrt(c[0, 0] + c[1, 1] + 2 * c[0, 1]), rel=1e-6)
    # and analytically: the stderr of a mean of n samples with the pooled residual variance
    sigma = math.sqrt(r2.chisqr / (2 * n - 2))
    assert r2["Fs"].stderr == pytest.approx(sigma / math.sqrt(n), rel=1e-6)


def _offset_problem(seed: int):
    """y = 40 N + c x + b + noise, the noise made orthogonal to the model (so that the optimum is b = 0,
    c = 2 exactly): a force offset b on a residual built from forces of ~40 N."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, 60)
    X = np.c_[np.ones_like(x), x]
    noise = 0.2 * rng.standard_normal(x.size)
    noise -= X @ np.linalg.lstsq(X, noise, rcond=None)[0]

    def res(p):
        return 40.0 + p["c"] * x + p["b"] - (40.0 + 2.0 * x + noise)
    return res, X


@pytest.mark.parametrize("b", [0.0, 1e-10, 3e-8])
@pytest.mark.parametrize("declared", [False, True])
def test_covariance_at_an_offset_near_zero_is_the_ordinary_least_squares_one(b, declared):
    """At fixed points b = 0, 1e-10 and 3e-8 N, where a step relative to |b| is at or below one ulp of a
    residual built from 40 N forces (lmfit's Jacobian column came out 0 or 13.96 instead of 1), the
    covariance with the offset's scale 1 N equals the ordinary least-squares one, s^2 (X^T X)^-1 with s^2 = RSS / (n - p) (any
    regression text), by finite differences and with the offset's column declared linear; the
    derived c + b by linear propagation."""
    res, X = _offset_problem(3)
    pars = [Parameter("b", b, "N"), Parameter("c", 2.0, "N"), Parameter("c_plus_b", 2.0, "N")]
    found = covariance_at(res, pars, expressions={"c_plus_b": "c + b"}, scales={"b": 1.0},
                          linear={"b": np.ones(X.shape[0])} if declared else None)
    r = res({"b": b, "c": 2.0})
    cov = float(r @ r) / (X.shape[0] - 2) * np.linalg.inv(X.T @ X)
    assert found.warnings == () and found.names == ("b", "c")
    np.testing.assert_allclose(found.matrix, cov, rtol=1e-6)
    assert found.stderr["b"] == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-6)
    assert found.stderr["c_plus_b"] == pytest.approx(math.sqrt(cov[0, 0] + cov[1, 1] + 2 * cov[0, 1]), rel=1e-6)


@pytest.mark.parametrize("seed", [3, 11])
def test_a_parameter_fitted_to_zero_keeps_its_standard_errors(seed):
    """Wherever the solver stops near b = 0 (last-bit behaviour), the fit's covariance is the ordinary
    least-squares one."""
    res, X = _offset_problem(seed)
    r = fit_least_squares(res, [Parameter("b", 0.0, "N"), Parameter("c", 1.0, "N")])
    assert abs(r["b"].value) < 1e-6 and r["c"].value == pytest.approx(2.0, rel=1e-6)
    assert not any("not estimable" in w for w in r.warnings)
    cov = r.chisqr / (X.shape[0] - 2) * np.linalg.inv(X.T @ X)
    np.testing.assert_allclose(r.covariance, cov, rtol=1e-6)
    assert r["b"].stderr == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-6)


@pytest.mark.parametrize("a, b", [(3.0, 0.0), (0.7, 1e-9), (5.0, 2.5)])
@pytest.mark.parametrize("scaled", [False, True])
def test_covariance_at_a_nonlinear_point_uses_the_analytic_jacobian(a, b, scaled):
    """y = a exp(-b t): J = [exp(-b t), -a t exp(-b t)] analytically; at b = 0 (no scale from the value)
    the step rests on the floor, and the covariance matches s^2 (J^T J)^-1 of the analytic J: to 1e-6 with
    b's scale given (1/s), to the accuracy the column check promises without (b = 1e-9 then sets the
    step's floor, and its column is resolved to RESOLVED_RTOL)."""
    rng = np.random.default_rng(int(1e3 * a))
    t = np.linspace(0.0, 2.0, 41)
    y = 3.0 * np.exp(-1.5 * t) + 0.05 * rng.standard_normal(t.size)

    def res(v):
        return v["a"] * np.exp(-v["b"] * t) - y

    found = covariance_at(res, [Parameter("a", a, "m"), Parameter("b", b, "1/s")],
                          scales={"b": 1.0} if scaled else None)
    J = np.c_[np.exp(-b * t), -a * t * np.exp(-b * t)]
    rr = res({"a": a, "b": b})
    np.testing.assert_allclose(found.matrix, float(rr @ rr) / (t.size - 2) * np.linalg.inv(J.T @ J),
                               rtol=1e-6 if scaled else 4 * RESOLVED_RTOL)


def test_a_column_below_one_ulp_is_reported_not_used():
    """A floor of 1e-22 N puts every step tried (up to 6e-14 N) within a few ulps of a 40 N residual: no
    standard errors and a warning naming b, instead of a quantised column."""
    res, _ = _offset_problem(3)
    found = covariance_at(res, [Parameter("b", 0.0, "N"), Parameter("c", 2.0, "N")], scales={"b": 1e-22})
    assert found.matrix is None and found.stderr == {}
    assert len(found.warnings) == 1 and "covariance not estimable" in found.warnings[0]
    assert " of b " in found.warnings[0] or "with b " in found.warnings[0]


def test_a_parameter_the_residual_ignores_is_named():
    found = covariance_at(lambda v: decay(v), [Parameter("a", 3.0, "m"), Parameter("b", 1.5, "1/s"),
                                               Parameter("unused", 1.0, "m")])
    assert found.matrix is None
    assert found.warnings == ("covariance not estimable: the residual does not change with unused "
                              "(steps up to 0.0606 m): no standard errors",)


def test_a_column_declared_linear_is_checked():
    """A wrong exact column is a programming error of the caller, not silently used."""
    with pytest.raises(ValueError, match="not linear"):
        covariance_at(decay, [Parameter("a", 3.0, "m"), Parameter("b", 1.5, "1/s")], linear={"a": np.ones(X.size)})


def test_a_parameter_on_its_bound_gets_a_one_sided_column():
    """Fs_excess = 0 on its lower bound 0: the residual is not evaluated below it, and the one-sided
    second-order column still gives the ordinary least-squares covariance of the linear model."""
    v = np.linspace(0.1, 1.0, 12)
    rng = np.random.default_rng(5)
    force = 30.0 + 0.0 * np.exp(-v / 0.2) + 0.3 * rng.standard_normal(v.size)
    seen = []

    def res(p):
        seen.append(p["e"])
        return p["Fc"] + p["e"] * np.exp(-v / 0.2) - force

    found = covariance_at(res, [Parameter("Fc", 30.0, "N"), Parameter("e", 0.0, "N", bounds=POSITIVE)])
    assert min(seen) >= 0.0
    X = np.c_[np.ones_like(v), np.exp(-v / 0.2)]
    rr = res({"Fc": 30.0, "e": 0.0})
    np.testing.assert_allclose(found.matrix, float(rr @ rr) / (v.size - 2) * np.linalg.inv(X.T @ X), rtol=1e-6)


def test_fixed_parameters_stay_and_have_no_stderr():
    r = fit_least_squares(decay, [Parameter("a", 3.0, "m"), Parameter("b", 1.0, "1/s")], fixed=["a"])
    assert r["a"].value == 3.0 and r["a"].stderr is None
    assert r["b"].value == pytest.approx(1.5, rel=1e-7)
    assert r.names == ("b",) and r.covariance.shape == (1, 1)


def test_non_convergence_is_visible():
    r = fit_least_squares(decay, [Parameter("a", 1.0, "m"), Parameter("b", 0.1, "1/s")], max_nfev=3)
    assert not r.success
    assert any(w.startswith("did not converge") for w in r.warnings)


def test_residual_called_with_all_values():
    seen = []

    def res(v):
        seen.append(dict(v))
        return decay(v)

    fit_least_squares(res, [Parameter("a", 1.0, "m"), Parameter("b", 1.0, "1/s"), Parameter("c", 0.0, "m")],
                      fixed=["c"], max_nfev=5)
    assert all(set(v) == {"a", "b", "c"} and all(isinstance(x, float) for x in v.values()) for v in seen)


# -- bad input: a clear FitError (an InputError) naming what is wrong -----------------------------------

def _p():
    return [Parameter("a", 1.0, "m"), Parameter("b", 1.0, "1/s")]


def test_initial_value_outside_bounds_names_the_parameter():
    p = Parameter("b", 1.0, "1/s", bounds=Bounds(0.0, 2.0))
    object.__setattr__(p, "value", 5.0)
    with pytest.raises(FitError, match=r"parameter b initial value: expected a value in \[0, 2\] \[1/s\], found 5.0"):
        fit_least_squares(decay, [Parameter("a", 1.0, "m"), p])


def test_non_finite_initial_value_names_the_parameter():
    p = Parameter("a", 1.0, "m")
    object.__setattr__(p, "value", math.nan)
    with pytest.raises(FitError, match=r"parameter a initial value: expected a finite number \[m\], found nan"):
        fit_least_squares(decay, [p, Parameter("b", 1.0, "1/s")])


def test_nan_residual_names_the_values():
    def res(v):
        out = decay(v)
        if v["b"] > 1.2:
            out[3] = math.nan
        return out

    with pytest.raises(FitError, match=r"residual: 1 non-finite value\(s\) \(first at index 3: .*nan\) at a=.*, b="):
        fit_least_squares(res, _p())
    assert issubclass(FitError, InputError) and issubclass(FitError, ValueError)


@pytest.mark.parametrize("bad, match", [
    (lambda v: np.zeros((3, 2)), r"expected a non-empty 1-D array of real numbers, found shape \(3, 2\)"),
    (lambda v: np.zeros(5, dtype=complex), r"found shape \(5,\) dtype complex128"),
    (lambda v: np.zeros(0), r"found shape \(0,\)"),
    (lambda v: np.zeros(1), r"expected at least 2 values \(one per varied parameter: a, b\), found 1"),
    (lambda v: np.full(5, math.inf), r"5 non-finite value\(s\)"),
])
def test_wrong_residual_shapes(bad, match):
    with pytest.raises(FitError, match=match):
        fit_least_squares(bad, _p())


def test_residual_changing_length_is_an_error():
    calls = []

    def res(v):
        calls.append(1)
        return decay(v) if len(calls) < 3 else decay(v)[:-1]

    with pytest.raises(FitError, match=r"expected 41 values \(as on the first call\), found 40"):
        fit_least_squares(res, _p())


@pytest.mark.parametrize("kwargs, match", [
    (dict(fixed=["aa"]), r"fixed: unknown key 'aa'; did you mean 'a'\?"),
    (dict(fixed="a"), r"fixed: expected a sequence of parameter names"),
    (dict(fixed=["a", "b"]), r"nothing to fit"),
    (dict(expressions={"c": "a + b"}), r"expressions: unknown key 'c'"),
    (dict(expressions={"b": "a + nope"}), r"expressions\['b'\] = 'a \+ nope': cannot be evaluated"),
    (dict(expressions={"b": "a"}, fixed=["b"]), r"fixed: parameter 'b' also has an expression"),
    (dict(method="nelder"), r"method: expected one of \['least_squares', 'leastsq'\], found 'nelder'"),
    (dict(max_nfev=0), r"max_nfev: expected a positive integer or None, found 0"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(FitError, match=match):
        fit_least_squares(decay, _p(), **kwargs)


def test_duplicate_and_bad_names():
    with pytest.raises(FitError, match=r"parameter 'a': given twice"):
        fit_least_squares(decay, [Parameter("a", 1.0, "m"), Parameter("a", 2.0, "m")])
    with pytest.raises(FitError, match=r"parameter 'a b': expected a Python identifier"):
        fit_least_squares(decay, [Parameter("a b", 1.0, "m")])
    with pytest.raises(FitError, match=r"parameters: expected a non-empty sequence of Parameter"):
        fit_least_squares(decay, [])


def test_derived_parameter_outside_its_bounds_is_an_error():
    """lmfit would clip an expression's value into bounds; here it is an error naming it."""
    pars = [Parameter("a", 1.0, "m"), Parameter("b", 1.0, "1/s"), Parameter("d", 0.5, "m", bounds=Bounds(0.0, 1.0))]
    with pytest.raises(FitError, match=r"d = a - 4 = .* \[m\] after the fit: expected a value in \[0, 1\]"):
        fit_least_squares(decay, pars, expressions={"d": "a - 4"})


# -- the bundle fit record ------------------------------------------------------------------------------

def test_to_record_has_the_bundle_shape_and_is_json():
    r = fit_least_squares(decay, [Parameter("a", 1.0, "m"), Parameter("b", 0.5, "1/s", bounds=Bounds(0.0, 1.2))])
    rec = r.to_record(method="exponential decay, least_squares", residual_unit="m", fit_percent=97.5,
                      data=[{"path": "a.mcap", "sha256": "00", "segments": [[0.0, 1.0]]}], settings={"x": 1})
    assert set(rec) == {"method", "settings", "parameters", "covariance", "statistics", "data", "warnings"}
    assert rec["parameters"]["b"] == {"value": r["b"].value, "stderr": r["b"].stderr, "unit": "1/s"}
    assert rec["covariance"]["parameters"] == ["a", "b"]
    np.testing.assert_array_equal(np.array(rec["covariance"]["matrix"]), r.covariance)
    st = rec["statistics"]
    assert st == {"points": 41, "residual_rms": pytest.approx(math.sqrt(r.chisqr / 41), rel=1e-12),
                  "residual_unit": "m", "fit_percent": 97.5, "aic": r.aic, "bic": r.bic}
    assert rec["warnings"] == ["b at its upper bound 1.2 1/s"]
    assert json.loads(json.dumps(rec, allow_nan=False)) == rec
    with pytest.raises(FitError, match="fit_percent"):
        r.to_record(method="m", residual_unit="m", fit_percent=math.nan)
    with pytest.raises(FitError, match="method"):
        r.to_record(method="", residual_unit="m")


def test_result_access():
    r = fit_least_squares(decay, _p())
    assert isinstance(r, FitResult)
    assert r.values() == {"a": r["a"].value, "b": r["b"].value}
    assert r["a"].value == pytest.approx(3.0, rel=1e-7) and r["b"].value == pytest.approx(1.5, rel=1e-7)
    with pytest.raises(KeyError, match="did you mean 'a'"):
        r["A"]


# an exact fit has zero stderr, and lmfit's own correlation table divides by it
@pytest.mark.filterwarnings("ignore:invalid value encountered in scalar divide:RuntimeWarning")
def test_zero_degrees_of_freedom_gives_no_stderr():
    """Two points, two parameters: an exact fit, but no residual variance to scale a covariance by."""
    x = np.array([0.0, 1.0])
    r = fit_least_squares(lambda v: v["a"] + v["b"] * x - np.array([1.0, 3.0]),
                          [Parameter("a", 0.0, "m"), Parameter("b", 0.0, "m")])
    assert r["a"].value == pytest.approx(1.0) and r["b"].value == pytest.approx(2.0)
    assert r.covariance is None and r["a"].stderr is None
    assert "as many residual values as varied parameters (2): no standard errors" in r.warnings
    assert r.to_record(method="line", residual_unit="m")["covariance"] is None


def test_unscaled_covariance_for_known_sigmas():
    """scale_covar=False: residuals weighted by a known sigma give stderr = sigma/sqrt(n) for a mean,
    whatever the scatter of the data."""
    data = np.array([1.0, 2.0, 3.0, 6.0])
    r = fit_least_squares(lambda v: (v["m"] - data) / 0.5, [Parameter("m", 0.0, "m")], scale_covar=False)
    assert r["m"].value == pytest.approx(3.0)
    assert r["m"].stderr == pytest.approx(0.5 / 2.0, rel=1e-6)
