"""Fit records: what an identified bundle section says about how it was fitted (docs/reference/bundle.md).

A :class:`FitRecord` goes into a section's ``fit`` object (``ValveModel.fit``, ``LuGre.fit``) as
``record.to_dict()``::

    {"method": "least squares (lmfit, leastsq)",
     "settings": {...},                                   # free-form, JSON values
     "parameters": {"sigma0": {"value": 4500.0, "stderr": 120.0, "unit": "N/m"}, ...},
     "covariance": {"parameters": ["sigma0", ...], "matrix": [[...], ...]},   # or null
     "statistics": {"points": 12000, "residual_rms": 0.8, "residual_unit": "N",
                    "fit_percent": 93.1, "aic": -1234.5, "bic": -1200.2},     # last three may be null
     "data": [{"path": "run1.mcap", "sha256": "…64 hex…", "segments": [...]}],
     "families": {"lugre": {statistics}, ...},           # model-family choice, may be empty
     "warnings": ["..."]}

A ``fit`` object holding any of ``parameters``, ``statistics``, ``covariance`` or ``data`` is read as a
record and validated (an error names the key); any other ``fit`` object is an older free-form note
(e.g. ``Bundle.paper()``'s valve fit) and is kept as it is.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import BundleError
from .parameters import check_keys, check_number

RECORD_KEYS = ("method", "settings", "parameters", "covariance", "statistics", "data", "families", "warnings")
#: keys whose presence makes a ``fit`` object a record (validated), not a free-form note
_MARKER_KEYS = ("parameters", "statistics", "covariance", "data")
STATISTICS_KEYS = ("points", "residual_rms", "residual_unit", "fit_percent", "aic", "bic")
#: symmetry tolerance of a covariance matrix, relative to its largest diagonal element
_SYMMETRY_RTOL = 1e-9


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise BundleError(f"{where}: expected an object, found {type(value).__name__}")
    return value


def _string(value: Any, where: str, empty: bool = False) -> str:
    if not isinstance(value, str) or (not empty and not value):
        raise BundleError(f"{where}: expected a non-empty string, found {value!r}")
    return value


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, (list, tuple)):
        raise BundleError(f"{where}: expected a list, found {type(value).__name__}")
    return list(value)


def _json_value(value: Any, where: str) -> Any:
    """A deep copy of a JSON-able value (objects with string keys, lists, str, finite numbers, bool, null)."""
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        x = check_number(where, value, error=BundleError)
        return int(value) if isinstance(value, (int, np.integer)) else x
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise BundleError(f"{where}: expected string keys, found {k!r}")
            out[k] = _json_value(v, f"{where}.{k}")
        return out
    if isinstance(value, (list, tuple)):
        return [_json_value(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise BundleError(f"{where}: expected a JSON value, found {type(value).__name__}")


def _optional_number(stats: Mapping[str, Any], key: str, where: str, **limits: Any) -> float | None:
    value = stats.get(key)
    return None if value is None else check_number(f"{where}.{key}", value, error=BundleError, **limits)


def check_statistics(data: Any, where: str) -> dict[str, Any]:
    """Validate fit statistics ``{"points", "residual_rms", "residual_unit", "fit_percent", "aic", "bic"}``.

    Parameters
    ----------
    data : the statistics object
    where : its key path, for messages (``"friction.fit.statistics"``)

    Returns
    -------
    dict : the statistics with every key present (``fit_percent``, ``aic``, ``bic`` None when not given)

    Raises
    ------
    BundleError : naming the key: points not a positive integer, a negative or non-finite RMS,
        fit_percent above 100, a non-finite AIC/BIC, an unknown or missing key.
    """
    stats = _mapping(data, where)
    check_keys(stats, STATISTICS_KEYS, where, error=BundleError)
    for key in ("points", "residual_rms", "residual_unit"):
        if key not in stats:
            raise BundleError(f"{where}.{key}: missing")
    points = stats["points"]
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points <= 0:
        raise BundleError(f"{where}.points: expected a positive integer, found {points!r}")
    unit = _string(stats["residual_unit"], f"{where}.residual_unit", empty=True)
    return {
        "points": int(points),
        "residual_rms": check_number(f"{where}.residual_rms", stats["residual_rms"], unit, lower=0.0, error=BundleError),
        "residual_unit": unit,
        # fit % = 100 (1 - NRMSE): 100 is a perfect fit, any negative value a fit worse than the mean
        "fit_percent": _optional_number(stats, "fit_percent", where, upper=100.0),
        "aic": _optional_number(stats, "aic", where),
        "bic": _optional_number(stats, "bic", where),
    }


def _check_parameters(data: Any, where: str) -> dict[str, dict[str, Any]]:
    params = _mapping(data, where)
    out: dict[str, dict[str, Any]] = {}
    for name, entry in params.items():
        w = f"{where}.{name}"
        entry = _mapping(entry, w)
        check_keys(entry, ("value", "stderr", "unit"), w, error=BundleError)
        if "value" not in entry:
            raise BundleError(f"{w}.value: missing")
        unit = _string(entry.get("unit", ""), f"{w}.unit", empty=True)
        stderr = entry.get("stderr")
        out[str(name)] = {
            "value": check_number(f"{w}.value", entry["value"], unit, error=BundleError),
            "stderr": None if stderr is None else check_number(f"{w}.stderr", stderr, unit, lower=0.0, error=BundleError),
            "unit": unit,
        }
    return out


def _check_covariance(data: Any, parameters: Mapping[str, Any], where: str) -> dict[str, Any] | None:
    if data is None:
        return None
    cov = _mapping(data, where)
    check_keys(cov, ("parameters", "matrix"), where, error=BundleError)
    for key in ("parameters", "matrix"):
        if key not in cov:
            raise BundleError(f"{where}.{key}: missing")
    names = _list(cov["parameters"], f"{where}.parameters")
    for i, name in enumerate(names):
        if not isinstance(name, str) or name not in parameters:
            raise BundleError(f"{where}.parameters[{i}]: expected one of the fitted parameters "
                              f"{list(parameters)}, found {name!r}")
    if len(set(names)) != len(names):
        raise BundleError(f"{where}.parameters: expected distinct names, found {names}")
    rows = _list(cov["matrix"], f"{where}.matrix")
    n = len(names)
    if len(rows) != n:
        raise BundleError(f"{where}.matrix: expected {n} rows (one per name in {where}.parameters), found {len(rows)}")
    matrix = np.empty((n, n))
    for i, row in enumerate(rows):
        row = _list(row, f"{where}.matrix[{i}]")
        if len(row) != n:
            raise BundleError(f"{where}.matrix[{i}]: expected {n} values (a square matrix), found {len(row)}")
        for j, value in enumerate(row):
            matrix[i, j] = check_number(f"{where}.matrix[{i}][{j}]", value, error=BundleError)
    diag = np.diag(matrix)
    if np.any(diag < 0):
        i = int(np.argmax(diag < 0))
        raise BundleError(f"{where}.matrix[{i}][{i}]: expected a non-negative variance, found {diag[i]!r}")
    tol = _SYMMETRY_RTOL * (float(diag.max()) if n else 0.0)
    asym = np.abs(matrix - matrix.T)
    if n and asym.max() > tol:
        i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
        raise BundleError(f"{where}.matrix: expected a symmetric matrix, found [{i}][{j}] = {matrix[i, j]!r} "
                          f"but [{j}][{i}] = {matrix[j, i]!r}")
    return {"parameters": list(names), "matrix": matrix.tolist()}


def _check_data(data: Any, where: str) -> list[dict[str, Any]]:
    out = []
    for i, entry in enumerate(_list(data, where)):
        w = f"{where}[{i}]"
        entry = _mapping(entry, w)
        check_keys(entry, ("path", "sha256", "segments"), w, error=BundleError)
        for key in ("path", "sha256"):
            if key not in entry:
                raise BundleError(f"{w}.{key}: missing")
        digest = entry["sha256"]
        if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
            raise BundleError(f"{w}.sha256: expected 64 lowercase hex digits, found {digest!r}")
        out.append({"path": _string(entry["path"], f"{w}.path"), "sha256": digest,
                    "segments": _json_value(_list(entry.get("segments", []), f"{w}.segments"), f"{w}.segments")})
    return out


@dataclass(frozen=True)
class FitRecord:
    """How a bundle section was fitted: method, settings, estimates, covariance, statistics, data used.

    Parameters
    ----------
    method : what was fitted and how (``"least squares (lmfit, leastsq)"``)
    settings : the fit's settings (free-form JSON values: bounds, windows, tolerances)
    parameters : name -> ``{"value", "stderr", "unit"}`` (stderr may be None)
    covariance : ``{"parameters": [names in order], "matrix": [[...]]}`` or None; the names are a
        subset of ``parameters`` (a fixed parameter has no row), the matrix square, symmetric, its
        diagonal non-negative
    statistics : ``{"points", "residual_rms", "residual_unit", "fit_percent", "aic", "bic"}``;
        fit_percent = 100 (1 - NRMSE) [%] <= 100, AIC/BIC where a model family was chosen
    data : ``[{"path", "sha256", "segments": [...]}]``, the logs used and which parts of them
    families : family name -> statistics of each candidate model family (empty when none was compared)
    warnings : what the fit found doubtful, one line each

    Raises
    ------
    BundleError : on construction, naming the key of the first defect (see :meth:`from_dict`).
    """

    method: str
    settings: Mapping[str, Any]
    parameters: Mapping[str, Mapping[str, Any]]
    covariance: Mapping[str, Any] | None
    statistics: Mapping[str, Any]
    data: tuple[Mapping[str, Any], ...] = ()
    families: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self._validate("fit")

    def _validate(self, where: str) -> None:
        _string(self.method, f"{where}.method")
        settings = _json_value(_mapping(self.settings, f"{where}.settings"), f"{where}.settings")
        parameters = _check_parameters(self.parameters, f"{where}.parameters")
        covariance = _check_covariance(self.covariance, parameters, f"{where}.covariance")
        statistics = check_statistics(self.statistics, f"{where}.statistics")
        data = _check_data(self.data, f"{where}.data")
        families = {str(name): check_statistics(stats, f"{where}.families.{name}")
                    for name, stats in _mapping(self.families, f"{where}.families").items()}
        warns = tuple(_string(w, f"{where}.warnings[{i}]") for i, w in enumerate(_list(self.warnings, f"{where}.warnings")))
        for name, value in (("settings", settings), ("parameters", parameters), ("covariance", covariance),
                            ("statistics", statistics), ("data", tuple(data)), ("families", families),
                            ("warnings", warns)):
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """The record as a section's ``fit`` object (a deep copy; every key present).

        Returns
        -------
        dict : JSON-ready, keys in the order of ``RECORD_KEYS``
        """
        return copy.deepcopy({
            "method": self.method, "settings": dict(self.settings), "parameters": dict(self.parameters),
            "covariance": None if self.covariance is None else dict(self.covariance),
            "statistics": dict(self.statistics), "data": list(self.data), "families": dict(self.families),
            "warnings": list(self.warnings),
        })

    @classmethod
    def from_dict(cls, data: Any, where: str = "fit") -> FitRecord:
        """Read and validate a record; messages name ``where`` and the offending key.

        Parameters
        ----------
        data : the ``fit`` object
        where : its key path (``"friction.fit"``)

        Returns
        -------
        FitRecord

        Raises
        ------
        BundleError : an unknown or missing key, a non-finite number, a covariance that is not square,
            symmetric or sized like its parameter list, points not a positive integer, fit_percent > 100.
        """
        data = _mapping(data, where)
        check_keys(data, RECORD_KEYS, where, error=BundleError)
        for key in ("method", "parameters", "statistics"):
            if key not in data:
                raise BundleError(f"{where}.{key}: missing")
        record = object.__new__(cls)
        for name in RECORD_KEYS:
            default: Any = {} if name in ("settings", "families") else [] if name in ("data", "warnings") else None
            object.__setattr__(record, name, data.get(name, default))
        record._validate(where)
        return record

    def correlation(self) -> dict[str, Any] | None:
        """The correlation matrix rho_ij = C_ij / sqrt(C_ii C_jj) of the covariance, same parameter order.

        Returns
        -------
        dict or None : ``{"parameters": [...], "matrix": [[...]]}`` (None without a covariance); a
        parameter with zero variance gets NaN in its row and column (its correlation is undefined).
        """
        if self.covariance is None:
            return None
        c = np.array(self.covariance["matrix"], dtype=float).reshape(len(self.covariance["parameters"]), -1)
        s = np.sqrt(np.diag(c))
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = c / np.outer(s, s)
        return {"parameters": list(self.covariance["parameters"]), "matrix": rho.tolist()}


def is_record(fit: Mapping[str, Any]) -> bool:
    """Whether a ``fit`` object is a :class:`FitRecord` (holds a record key), not a free-form note."""
    return any(key in fit for key in _MARKER_KEYS)


def fit_section(data: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The optional ``fit`` object of a bundle section, validated as a :class:`FitRecord` when it is one.

    Parameters
    ----------
    data : the section (``valve`` or ``friction`` object)
    where : its key path, for messages

    Returns
    -------
    dict : the fit object (normalised by the record when it is one; a free-form note as found)

    Raises
    ------
    BundleError : ``fit`` is not an object, or a record with a defect (named by key).
    """
    fit = data.get("fit", {})
    if not isinstance(fit, Mapping):
        raise BundleError(f"{where}.fit: expected an object, found {type(fit).__name__}")
    if is_record(fit):
        return FitRecord.from_dict(fit, f"{where}.fit").to_dict()
    return dict(fit)


__all__ = ["RECORD_KEYS", "STATISTICS_KEYS", "FitRecord", "check_statistics", "fit_section", "is_record"]
