"""The one least-squares adapter: the project's :class:`~servopneu.plant.parameters.Parameter` in,
a :class:`FitResult` out, lmfit in between (nothing else in the project imports lmfit).

Why an adapter: lmfit repairs silently where the project must not. It swaps ``min > max``, it clips
a value set outside its bounds (``lmfit.Parameter.value`` setter), and a NaN residual ends in an
opaque solver error. Here every input is checked first (:class:`FitError` names the parameter),
constrained (expression) parameters are evaluated without bounds and checked against their own
bounds afterwards, and what a caller must know about the fit — no convergence, a parameter at a
bound, no covariance — is returned in :attr:`FitResult.warnings` instead of being hidden.

Standard errors are not lmfit's: lmfit takes the covariance from the solver's last Jacobian, whose
relative finite-difference step falls below one ulp of the residual where a parameter is fitted to
~0, and the result is then singular or silently wrong depending on the last bits of the arithmetic.
The covariance is ``(JᵀJ)⁻¹`` at the solution scaled by the reduced chi-square (``scale_covar=True``,
the convention of NIST StRD's certified standard deviations) from a Jacobian resolved by
construction (:mod:`servopneu.identify.covariance`: central differences on a per-parameter scale
with an absolute floor, each column checked against rounding, exact columns for linear
parameters), :func:`covariance_at` at any given point; those of expression parameters are
propagated through it (the delta method).

Example: a steady-state friction curve with ``Fs >= Fc`` as an expression::

    pars = [Parameter("Fc", 30.0, "N", bounds=POSITIVE), Parameter("Fs_excess", 5.0, "N", bounds=POSITIVE),
            Parameter("Fs", 35.0, "N", bounds=POSITIVE), Parameter("vs", 0.01, "m/s", bounds=Bounds(1e-4, 1.0)),
            Parameter("sigma2", 50.0, "N s/m", bounds=POSITIVE)]
    def residual(p):   # N
        return p["Fc"] + (p["Fs"] - p["Fc"]) * np.exp(-(v / p["vs"]) ** 2) + p["sigma2"] * v - force
    fit = fit_least_squares(residual, pars, expressions={"Fs": "Fc + Fs_excess"}, x_scale="jac")
    fit["Fs"].value, fit["Fs"].stderr, fit.warnings
    record = fit.to_record(method="lugre steady state, least_squares", residual_unit="N", fit_percent=...)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from servopneu.plant.errors import InputError
from servopneu.plant.json_values import json_ready
from servopneu.plant.parameters import Bounds, Parameter, check_number, unknown_key_message

from .covariance import CENTRAL_STEP, RESOLVED_RTOL, STEP_FACTORS, Jacobian, least_squares_covariance, resolved_jacobian

METHODS = ("least_squares", "leastsq")   # lmfit methods with a Jacobian, hence a covariance
BOUND_RTOL = 1e-6                        # "at a bound": within this fraction of the parameter's scale
# Finite-difference step of least_squares relative to |x|. scipy's default (sqrt(eps) * max(1, |x|)) is
# absolute for |x| < 1: 3 % of K = 2.22e-6, and Misra1a's b2 = 5.5e-4 gets its stderr 2.6e-5 wrong.
DIFF_STEP = 1.49e-8


class FitError(InputError):
    """A fit that cannot be set up or evaluated: names the parameter, what was expected, what was found."""


@dataclass(frozen=True, eq=False)
class FitResult:
    """A least-squares fit: fitted parameters, covariance, residual and statistics.

    Attributes
    ----------
    parameters : every parameter in the order given (varied, fixed and expression ones), fitted values
        with ``stderr`` (None for fixed parameters and where no covariance could be estimated)
    names : the varied parameters, in the order of ``covariance``
    covariance : (n, n) covariance of the varied parameters [their units], None when not estimable
    residual : the weighted residual at the solution
    ndata, nvarys : number of residual values, of varied parameters
    chisqr, redchi : sum of squared residuals, ``chisqr / max(1, ndata - nvarys)``
    aic, bic : Akaike / Bayesian information criteria, ``n ln(chisqr/n) + 2 k`` / ``+ ln(n) k``
    success, message, nfev : the solver's verdict, its message and the number of residual calls
    warnings : what the caller must know: no convergence, parameters at a bound, no covariance
    expressions : the constraint expressions of derived parameters, by name
    jacobian : the resolved Jacobian of the varied parameters at the solution the covariance comes from
        (:class:`~servopneu.identify.covariance.Jacobian`), None where none was computed
    """

    parameters: tuple[Parameter, ...]
    names: tuple[str, ...]
    covariance: np.ndarray | None
    residual: np.ndarray
    ndata: int
    nvarys: int
    chisqr: float
    redchi: float
    aic: float
    bic: float
    success: bool
    message: str
    nfev: int
    warnings: tuple[str, ...] = ()
    expressions: Mapping[str, str] = field(default_factory=dict)
    jacobian: Jacobian | None = None

    def values(self) -> dict[str, float]:
        """Fitted values of all parameters.

        Returns
        -------
        dict[str, float] : ``{name: value}`` [each parameter's unit], in the order given
        """
        return {p.name: p.value for p in self.parameters}

    def correlation(self) -> np.ndarray | None:
        """Correlation matrix of the varied parameters (``names`` order), None without covariance.

        Returns
        -------
        np.ndarray | None : ``C_ij / sqrt(C_ii C_jj)``, ones on the diagonal
        """
        if self.covariance is None:
            return None
        sd = np.sqrt(np.diag(self.covariance))
        if not np.all(sd > 0):
            return None
        return self.covariance / np.outer(sd, sd)

    def __getitem__(self, name: str) -> Parameter:
        """The fitted parameter ``name``; KeyError naming the closest name when there is none."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(unknown_key_message(name, [p.name for p in self.parameters], "fit result"))

    @property
    def residual_rms(self) -> float:
        """RMS of the weighted residual, ``sqrt(chisqr / ndata)`` [residual unit]."""
        return math.sqrt(float(np.mean(self.residual ** 2)))

    def to_record(self, *, method: str, residual_unit: str, fit_percent: float | None = None,
                  data: Sequence[Any] = (), settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The fit record of a bundle section (JSON-ready: plain floats, lists, None).

        Parameters
        ----------
        method : what was fitted how, for the reader (``"lugre steady-state map, least_squares"``)
        residual_unit : unit of the (weighted) residual, for ``statistics.residual_rms`` (``"N"``, ``"1"``)
        fit_percent : 100 (1 - NRMSE) of the model's prediction [%], when one was computed
            (:func:`servopneu.identify.metrics.fit_percent`)
        data : the data used (``[{"path": ..., "sha256": ..., "segments": ...}]``)
        settings : the settings the fit ran with

        Returns
        -------
        dict
            ``{"method", "settings", "parameters": {name: {value, stderr, unit}}, "covariance":
            {"parameters": [...], "matrix": [[...]]} | None, "statistics": {"points", "residual_rms",
            "residual_unit", "fit_percent", "aic", "bic"}, "data": [...], "warnings": [...]}``

        Raises
        ------
        FitError : an empty ``method``, a ``residual_unit`` that is not a string, a non-finite ``fit_percent``.
        """
        if not isinstance(method, str) or not method.strip():
            raise FitError(f"fit record method: expected a non-empty string, found {method!r}")
        if not isinstance(residual_unit, str):
            raise FitError(f"fit record residual_unit: expected a string, found {residual_unit!r}")
        if fit_percent is not None:
            fit_percent = check_number("fit record fit_percent", fit_percent, "%", upper=100.0, error=FitError)
        cov = None
        if self.covariance is not None:
            cov = {"parameters": list(self.names), "matrix": [[float(x) for x in row] for row in self.covariance]}
        return {
            "method": method,
            "settings": dict(settings or {}),
            "parameters": {p.name: p.to_dict() for p in self.parameters},
            "covariance": cov,
            "statistics": {"points": int(self.ndata), "residual_rms": self.residual_rms,
                           "residual_unit": residual_unit, "fit_percent": fit_percent,
                           "aic": json_ready(self.aic), "bic": json_ready(self.bic)},
            "data": list(data),
            "warnings": list(self.warnings),
        }


def _check_parameters(parameters: Sequence[Parameter], fixed: Sequence[str],
                      expressions: Mapping[str, str]) -> dict[str, Parameter]:
    """By name, after checking what lmfit would repair or reject obscurely."""
    if isinstance(parameters, Parameter) or not isinstance(parameters, Sequence) or not parameters:
        raise FitError(f"parameters: expected a non-empty sequence of Parameter, found {parameters!r}")
    by_name: dict[str, Parameter] = {}
    for p in parameters:
        if not isinstance(p, Parameter):
            raise FitError(f"parameters: expected Parameter objects, found {p!r}")
        if not isinstance(p.name, str) or not p.name.isidentifier():
            raise FitError(f"parameter {p.name!r}: expected a Python identifier as name (lmfit expressions use it)")
        if p.name in by_name:
            raise FitError(f"parameter {p.name!r}: given twice")
        # Parameter checks these on construction; re-checked because frozen objects can still be bypassed
        check_number(f"parameter {p.name} initial value", p.value, p.unit, error=FitError)
        lo, hi = p.bounds.lower, p.bounds.upper
        if not (isinstance(p.bounds, Bounds) and lo <= hi):
            raise FitError(f"parameter {p.name} bounds: expected lower <= upper, found [{lo!r}, {hi!r}]")
        if lo == hi and p.name not in fixed and p.name not in expressions:
            raise FitError(f"parameter {p.name} bounds: lower = upper = {lo:g} [{p.unit}] leaves nothing to fit; "
                           f"list it in fixed")
        if not lo <= p.value <= hi:
            raise FitError(f"parameter {p.name} initial value: expected a value in [{lo:g}, {hi:g}] [{p.unit}], "
                           f"found {p.value!r}")
        by_name[p.name] = p
    if isinstance(fixed, str):
        raise FitError(f"fixed: expected a sequence of parameter names, found the string {fixed!r}")
    for name in fixed:
        if name not in by_name:
            raise FitError(unknown_key_message(name, by_name, "fixed"))
        if name in expressions:
            raise FitError(f"fixed: parameter {name!r} also has an expression; give it one or the other")
    for name, expr in expressions.items():
        if name not in by_name:
            raise FitError(unknown_key_message(name, by_name, "expressions") +
                           "; list a Parameter for it (its unit and bounds)")
        if not isinstance(expr, str) or not expr.strip():
            raise FitError(f"expressions[{name!r}]: expected a non-empty lmfit expression string, found {expr!r}")
    return by_name


def _lmfit_parameters(by_name: Mapping[str, Parameter], fixed: Sequence[str], expressions: Mapping[str, str]):
    """lmfit.Parameters with the exact bounds of varied parameters; fixed and derived ones unbounded
    so that lmfit never clips them (derived values are checked against their bounds by the caller)."""
    import lmfit  # the only lmfit import of the project; deferred to keep ``identify`` start-up fast

    params = lmfit.Parameters()
    for name, p in by_name.items():
        if name in expressions:
            continue
        vary = name not in fixed
        lo, hi = (p.bounds.lower, p.bounds.upper) if vary else (-math.inf, math.inf)
        try:
            params.add(name, value=p.value, vary=vary, min=lo, max=hi)
        except (KeyError, ValueError) as exc:
            raise FitError(f"parameter {name!r}: not usable as an lmfit parameter ({exc})") from None
    for name, expr in expressions.items():
        try:
            params.add(name, expr=expr)
        except (KeyError, NameError, SyntaxError, ValueError) as exc:
            raise FitError(f"expressions[{name!r}] = {expr!r}: cannot be evaluated ({exc})") from None
        value = params[name].value
        if value is None or not math.isfinite(value):
            raise FitError(f"expressions[{name!r}] = {expr!r}: expected a finite value at the initial "
                           f"parameters, found {value!r}")
    for name, par in params.items():   # lmfit must not have changed anything
        p = by_name[name]
        if name not in expressions and name not in fixed:
            assert par.min == p.bounds.lower and par.max == p.bounds.upper, name
    return params


def _values_text(values: Mapping[str, float]) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in values.items())


class _Residual:
    """The user's residual behind lmfit's calling convention, checking every return value."""

    def __init__(self, residual: Callable[[dict[str, float]], np.ndarray], expressions: Mapping[str, str]):
        self.residual = residual
        self.expressions = expressions
        self.size: int | None = None

    def __call__(self, params) -> np.ndarray:
        values = {name: float(par.value) for name, par in params.items()}
        for name in self.expressions:
            if not math.isfinite(values[name]):
                raise FitError(f"expressions[{name!r}] = {self.expressions[name]!r}: evaluated to {values[name]!r} "
                               f"at {_values_text(values)}")
        out = np.asarray(self.residual(values))
        real = np.issubdtype(out.dtype, np.floating) or np.issubdtype(out.dtype, np.integer)
        if out.ndim != 1 or out.size == 0 or not real:
            raise FitError(f"residual: expected a non-empty 1-D array of real numbers, found shape {out.shape} "
                           f"dtype {out.dtype} at {_values_text(values)}")
        if self.size is None:
            self.size = out.size
        elif out.size != self.size:
            raise FitError(f"residual: expected {self.size} values (as on the first call), found {out.size} "
                           f"at {_values_text(values)}")
        bad = ~np.isfinite(out)
        if bad.any():
            raise FitError(f"residual: {int(bad.sum())} non-finite value(s) (first at index {int(np.argmax(bad))}: "
                           f"{float(out[bad][0])!r}) at {_values_text(values)}")
        return out.astype(float, copy=False)


def _bound_warnings(by_name: Mapping[str, Parameter], values: Mapping[str, float], varied: Sequence[str]) -> list[str]:
    out = []
    for name in varied:
        p, x = by_name[name], values[name]
        lo, hi = p.bounds.lower, p.bounds.upper
        scale = max([abs(b) for b in (lo, hi) if math.isfinite(b)] + [abs(p.value), abs(x)])
        for side, b in (("lower", lo), ("upper", hi)):
            if math.isfinite(b) and abs(x - b) <= BOUND_RTOL * scale:
                out.append(f"{name} at its {side} bound {b:g} {p.unit}".rstrip())
    return out


def _floor(p: Parameter, scales: Mapping[str, float]) -> float:
    """A parameter's typical magnitude [its unit]: as given, else its start's magnitude, else 1 unit."""
    if p.name in scales:
        return check_number(f"scales[{p.name!r}]", scales[p.name], p.unit, lower=0.0, lower_open=True,
                            error=FitError)
    return abs(p.value) if p.value != 0 else 1.0


@dataclass(frozen=True, eq=False)
class Covariance:
    """The covariance at a point (:func:`covariance_at`).

    Attributes
    ----------
    names : the varied parameters, in the order of ``matrix``
    matrix : (p, p) covariance [their units], None when not estimable (see ``warnings``)
    stderr : standard errors of the varied and the derived parameters, by name (empty without ``matrix``)
    warnings : why there is no covariance, naming the parameter
    jacobian : the Jacobian it was computed from (steps and discrepancy per column)
    """

    names: tuple[str, ...]
    matrix: np.ndarray | None
    stderr: Mapping[str, float]
    warnings: tuple[str, ...]
    jacobian: Jacobian


def _covariance(wrapped: _Residual, params: Any, varied: Sequence[str], by_name: Mapping[str, Parameter], *,
                scale_covar: bool, rel_step: float, scales: Mapping[str, float],
                linear: Mapping[str, np.ndarray], rtol: float = RESOLVED_RTOL) -> Covariance:
    """The covariance of the varied parameters at ``params`` from a resolved Jacobian (:mod:`.covariance`),
    and the stderr of the derived parameters by linear propagation through it (the delta method)."""
    trial = params.copy()
    x = np.array([float(params[n].value) for n in varied])
    floor = np.array([_floor(by_name[n], scales) for n in varied])
    lower = np.array([by_name[n].bounds.lower for n in varied])
    upper = np.array([by_name[n].bounds.upper for n in varied])
    derived = [n for n in params if params[n].expr is not None]

    def put(values: np.ndarray) -> None:
        for n, v in zip(varied, values):
            trial[n].value = float(v)
        trial.update_constraints()

    def residual(values: np.ndarray) -> np.ndarray:
        put(values)
        return wrapped(trial)

    for n in linear:
        if n not in varied:
            raise FitError(unknown_key_message(n, varied, "linear") + " (a varied parameter)")
    exact = {j: np.asarray(linear[n], dtype=float) for j, n in enumerate(varied) if n in linear}
    jac = resolved_jacobian(residual, x, floor, rel_step=rel_step, lower=lower, upper=upper, exact=exact, rtol=rtol)
    messages = []
    for j in jac.unresolved:
        p = by_name[varied[j]]
        if not np.any(jac.matrix[:, j]):
            messages.append(f"covariance not estimable: the residual does not change with {p.name} (steps up to "
                            f"{max(STEP_FACTORS) * rel_step * max(abs(x[j]), floor[j]):.3g} {p.unit}): no standard errors")
        else:
            messages.append(f"covariance not estimable: the Jacobian column of {p.name} is not resolved by finite "
                            f"differences (its one-sided differences disagree by {100 * jac.discrepancy[j]:.3g} % at "
                            f"the best step, {jac.steps[j]:.3g} {p.unit}): no standard errors")
    cov = None if messages else least_squares_covariance(jac.matrix, jac.residual, np.maximum(np.abs(x), floor),
                                                         scale_covar=scale_covar)
    if cov is None:
        if not messages:
            messages.append("covariance not estimable (singular Jacobian at the solution): no standard errors")
        return Covariance(tuple(varied), None, {}, tuple(messages), jac)
    stderr = {n: float(math.sqrt(max(cov[j, j], 0.0))) for j, n in enumerate(varied)}
    if derived:
        # derived values are cheap (no residual call): central differences with the residual's steps
        G = np.empty((len(derived), x.size))
        for j in range(x.size):
            h = jac.steps[j] or rel_step * max(abs(x[j]), floor[j])
            up, down = x.copy(), x.copy()
            up[j], down[j] = min(x[j] + h, upper[j]), max(x[j] - h, lower[j])
            put(up)
            d_up = np.array([float(trial[n].value) for n in derived])
            put(down)
            d_down = np.array([float(trial[n].value) for n in derived])
            G[:, j] = (d_up - d_down) / (up[j] - down[j])
        stderr |= {n: float(math.sqrt(max(g @ cov @ g, 0.0))) for n, g in zip(derived, G)}
    return Covariance(tuple(varied), cov, stderr, (), jac)


def covariance_at(residual: Callable[[dict[str, float]], np.ndarray], parameters: Sequence[Parameter], *,
                  fixed: Sequence[str] = (), expressions: Mapping[str, str] | None = None,
                  scales: Mapping[str, float] | None = None, linear: Mapping[str, np.ndarray] | None = None,
                  scale_covar: bool = True, rel_step: float = CENTRAL_STEP) -> Covariance:
    """The least-squares covariance ``s^2 (J^T J)^-1`` at the parameters' values (not a fit: the point
    is given), from a Jacobian resolved by construction (:mod:`servopneu.identify.covariance`).

    Parameters
    ----------
    residual, parameters, fixed, expressions : as :func:`fit_least_squares`; the point is each
        parameter's ``value``
    scales : ``{name: typical magnitude}`` [its unit], the absolute floor of its finite-difference step
        (default: the magnitude of its value, or 1 unit where that is 0)
    linear : ``{name: column}`` for parameters the residual is linear in (a force offset): the column
        ``d residual / d parameter`` is used exactly (checked once against a difference)
    scale_covar : scale by ``s^2 = RSS / (n - p)`` (True) or not (residual weighted by known sigmas)
    rel_step : the finite-difference step relative to ``max(|value|, scale)``

    Returns
    -------
    Covariance : ``matrix`` None with the reason in ``warnings`` where a column is not resolved or the
        Jacobian is singular

    Raises
    ------
    FitError : as :func:`fit_least_squares` for bad parameters or residuals; a non-positive scale.
    """
    expressions = dict(expressions or {})
    by_name = _check_parameters(parameters, tuple(fixed), expressions)
    params = _lmfit_parameters(by_name, tuple(fixed), expressions)
    varied = [n for n, par in params.items() if par.vary]
    if not varied:
        raise FitError("parameters: nothing varied, every parameter is fixed or derived")
    wrapped = _Residual(residual, expressions)
    return _covariance(wrapped, params, varied, by_name, scale_covar=scale_covar, rel_step=rel_step,
                       scales=dict(scales or {}), linear=dict(linear or {}))


def fit_least_squares(residual: Callable[[dict[str, float]], np.ndarray], parameters: Sequence[Parameter], *,
                      fixed: Sequence[str] = (), expressions: Mapping[str, str] | None = None,
                      method: str = "least_squares", max_nfev: int | None = None,
                      scales: Mapping[str, float] | None = None, linear: Mapping[str, np.ndarray] | None = None,
                      resolve_rtol: float = RESOLVED_RTOL, **kws: Any) -> FitResult:
    """Minimise ``sum(residual(values)**2)`` over the parameters' values within their bounds.

    Parameters
    ----------
    residual : ``residual(values) -> 1-D np.ndarray``, the weighted residual for ``values`` =
        ``{name: value}`` of every parameter (varied, fixed and derived); same length on every call,
        finite
    parameters : the parameters (initial value, unit, bounds); bounds of varied parameters are
        passed to the solver exactly (never swapped, never clipped)
    fixed : names of parameters held at their initial value
    expressions : ``{name: lmfit expression}`` for derived parameters (each also listed in
        ``parameters`` for its unit and bounds; its initial value is not used). A constraint such as
        ``Fs >= Fc`` is ``{"Fs": "Fc + Fs_excess"}`` with ``Fs_excess`` a parameter bounded below by 0.
        Derived values are reported with propagated stderr; one outside its bounds is a FitError.
    method : ``"least_squares"`` (scipy's trust-region reflective, bounds handled by the solver) or
        ``"leastsq"`` (MINPACK Levenberg–Marquardt, bounds by lmfit's variable transformation)
    max_nfev : maximum number of residual calls (lmfit's default, ``2000 (nvarys + 1)``, if None);
        reaching it is reported in ``warnings``, not raised
    scales : ``{name: typical magnitude}`` [its unit]: the absolute floor of the covariance's
        finite-difference step (:func:`covariance_at`; default the magnitude of the start, 1 unit at 0)
    linear : ``{name: column d residual / d parameter}`` for parameters the residual is linear in (force
        offsets): their covariance columns are exact
    resolve_rtol : the agreement of the differences with h and 2h that resolves a covariance column
        (:data:`~servopneu.identify.covariance.RESOLVED_RTOL`; looser for a simulated residual)
    **kws : ``scale_covar`` (default True: covariance scaled by the reduced chi-square, the NIST StRD
        convention; False when the residual is weighted by known absolute standard deviations), and
        solver options passed through (scipy ``least_squares``: ``x_scale="jac"``, ``ftol``, ``xtol``,
        ``gtol`` (lmfit's default 1e-8 each), ``loss``, ``diff_step`` (here default :data:`DIFF_STEP`,
        relative to each parameter's magnitude; a larger one, for a residual that is a simulation, is
        also the covariance's relative step)...)

    Returns
    -------
    FitResult : fitted parameters in the order given, covariance, statistics and ``warnings``
        ("did not converge: ...", "Fc at its lower bound 0 N", "covariance not estimable ...")

    Raises
    ------
    FitError : a parameter with a non-finite initial value or one outside its bounds, duplicate or
        unknown names in ``fixed``/``expressions``, an expression that cannot be evaluated, a
        residual returning NaN/inf or an array of the wrong shape, fewer residual values than varied
        parameters, an unknown method, or a derived parameter ending outside its bounds.
    """
    if isinstance(fixed, str):
        raise FitError(f"fixed: expected a sequence of parameter names, found the string {fixed!r}")
    expressions = dict(expressions or {})
    fixed = tuple(fixed)
    by_name = _check_parameters(parameters, fixed, expressions)
    if method not in METHODS:
        raise FitError(f"method: expected one of {list(METHODS)}, found {method!r}")
    if max_nfev is not None and (isinstance(max_nfev, bool) or not isinstance(max_nfev, (int, np.integer))
                                 or max_nfev < 1):
        raise FitError(f"max_nfev: expected a positive integer or None, found {max_nfev!r}")
    params = _lmfit_parameters(by_name, fixed, expressions)
    varied = [n for n, par in params.items() if par.vary]
    if not varied:
        raise FitError("parameters: nothing to fit, every parameter is fixed or derived")
    wrapped = _Residual(residual, expressions)
    ndata = wrapped(params).size          # checks shape and finiteness at the initial values
    if ndata < len(varied):
        raise FitError(f"residual: expected at least {len(varied)} values (one per varied parameter: "
                       f"{', '.join(varied)}), found {ndata}")

    import lmfit

    rel_step = max(CENTRAL_STEP, float(kws.get("diff_step") or 0.0))
    if method == "least_squares":
        kws.setdefault("diff_step", DIFF_STEP)
    scale_covar = bool(kws.pop("scale_covar", True))
    # the covariance is computed below from a resolved Jacobian, never from the solver's last one
    out = lmfit.minimize(wrapped, params, method=method, max_nfev=max_nfev, scale_covar=scale_covar,
                         calc_covar=False, **kws)

    values = {name: float(par.value) for name, par in out.params.items()}
    warnings = []
    success = bool(out.success) and not getattr(out, "aborted", False)
    message = str(out.message)
    if not success:
        warnings.append(f"did not converge: {message}")
    warnings += _bound_warnings(by_name, values, varied)

    covariance, stderrs, jacobian = None, {}, None
    if ndata == len(varied):
        # zero degrees of freedom: redchi, hence every stderr, is meaningless
        warnings.append(f"as many residual values as varied parameters ({ndata}): no standard errors")
    else:
        found = _covariance(wrapped, out.params, varied, by_name, scale_covar=scale_covar, rel_step=rel_step,
                            scales=dict(scales or {}), linear=dict(linear or {}), rtol=resolve_rtol)
        covariance, stderrs, jacobian = found.matrix, found.stderr, found.jacobian
        warnings += found.warnings

    fitted = []
    for name, p in by_name.items():
        x = values[name]
        stderr = None
        if name in stderrs and math.isfinite(stderrs[name]):
            stderr = stderrs[name]
        if name in expressions and x not in p.bounds:
            raise FitError(f"{name} = {expressions[name]} = {x:.6g} [{p.unit}] after the fit: expected a value in "
                           f"[{p.bounds.lower:g}, {p.bounds.upper:g}]; constrain it through its expression")
        fitted.append(Parameter(name, x, p.unit, bounds=p.bounds, stderr=stderr,
                                strictly_positive=p.strictly_positive and x > 0))
        if p.strictly_positive and not x > 0:
            warnings.append(f"{name} = {x:g} {p.unit}: expected a positive value")

    return FitResult(
        parameters=tuple(fitted), names=tuple(out.var_names), covariance=covariance,
        residual=np.array(out.residual, dtype=float), ndata=int(out.ndata), nvarys=int(out.nvarys),
        chisqr=float(out.chisqr), redchi=float(out.redchi), aic=float(out.aic), bic=float(out.bic),
        success=success, message=message, nfev=int(out.nfev), warnings=tuple(warnings),
        expressions=expressions, jacobian=jacobian,
    )
