"""What every report needs, computed one way: tracking errors over a stated window, steady-state
errors at holds, fit percentage (100 (1 - NRMSE)), and the residual whiteness test.

Pure functions of numpy arrays (SI units in, SI units out). Bad input (mismatched lengths,
non-finite samples, an empty window) raises :class:`MetricsError`; nothing is dropped silently.
The tracking error is ``y - y_ref`` [m], the sign of
:func:`servopneu.controller.loop.tracking_error` and of the paper's ỹ = y − y_d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number

TIME_TOL = 1e-9      # s: window ends are compared with this slack, sample times being sums of float steps
Z99 = 2.5758293035489004   # two-sided 99 % quantile of the standard normal distribution


class MetricsError(InputError):
    """Input a metric cannot be computed on: names the argument, what was expected and what was found."""


def _array(name: str, x: Any, n: int | None = None) -> np.ndarray:
    """A finite, non-empty 1-D float array (of length ``n`` when given)."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise MetricsError(f"{name}: expected an array of numbers, found {type(x).__name__}") from None
    if a.ndim != 1 or a.size == 0:
        raise MetricsError(f"{name}: expected a non-empty 1-D array, found shape {a.shape}")
    if n is not None and a.size != n:
        raise MetricsError(f"{name}: expected {n} samples (as the first argument), found {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise MetricsError(f"{name}: expected finite values, found {float(a[i])!r} at index {i} ({int(bad.sum())} in all)")
    return a


def rms(x: Any) -> float:
    """Root mean square ``sqrt(mean(x**2))``.

    Parameters
    ----------
    x : samples [any unit]

    Returns
    -------
    float : the RMS [unit of x]

    Raises
    ------
    MetricsError : empty, not 1-D, or a non-finite sample.
    """
    a = _array("x", x)
    return math.sqrt(float(np.mean(a * a)))


def nrmse(measured: Any, predicted: Any) -> float:
    """Normalised RMS error ``‖y − ŷ‖ / ‖y − mean(y)‖`` (0 for a perfect prediction, 1 for the mean).

    The normalisation of MATLAB System Identification Toolbox's ``goodnessOfFit(..., 'NRMSE')``,
    whose ``compare`` reports ``fit = 100 (1 − NRMSE)`` (:func:`fit_percent`).

    Parameters
    ----------
    measured : y, the measured signal [any unit]
    predicted : ŷ, the model's prediction of it, same length [unit of y]

    Returns
    -------
    float : NRMSE [1], in [0, inf)

    Raises
    ------
    MetricsError : mismatched lengths, non-finite samples, or a constant ``measured`` (no variation to
        normalise by).
    """
    y = _array("measured", measured)
    yhat = _array("predicted", predicted, y.size)
    spread = float(np.linalg.norm(y - y.mean()))
    if not spread > 0.0:
        raise MetricsError(f"measured: expected a signal that varies, found all {y.size} samples equal to {float(y[0])!r}")
    return float(np.linalg.norm(y - yhat)) / spread


def fit_percent(measured: Any, predicted: Any) -> float:
    """Fit percentage ``100 (1 − ‖y − ŷ‖ / ‖y − mean(y)‖)`` [%].

    The "fit" of MATLAB System Identification Toolbox's ``compare`` (NRMSE fit): 100 for a perfect
    prediction, 0 for predicting the mean, negative for anything worse than the mean.

    Parameters
    ----------
    measured : y, the measured signal [any unit]
    predicted : ŷ, the model's prediction, same length [unit of y]

    Returns
    -------
    float : fit [%], at most 100

    Raises
    ------
    MetricsError : as :func:`nrmse`.
    """
    return 100.0 * (1.0 - nrmse(measured, predicted))


@dataclass(frozen=True)
class TrackingErrors:
    """Tracking error ``y - y_ref`` over a window.

    Attributes
    ----------
    rms : RMS error [m]
    max_abs : largest ``|error|`` [m]
    mean : mean error [m] (negative: the piston lags below the reference)
    window : (t0, t1) the statistics cover [s]; samples with t0 <= t < t1 (``closed="left"``) or
        t0 <= t <= t1 (``closed="both"``)
    n : number of samples in the window
    """

    rms: float
    max_abs: float
    mean: float
    window: tuple[float, float]
    n: int


def _window_mask(t: np.ndarray, window: Any, closed: str) -> tuple[np.ndarray, tuple[float, float]]:
    if not isinstance(window, (tuple, list)) or len(window) != 2:
        raise MetricsError(f"window: expected (t0, t1) [s], found {window!r}")
    t0 = check_number("window start", window[0], "s", error=MetricsError)
    if isinstance(window[1], (int, float)) and window[1] == math.inf:
        t1 = math.inf                                   # to the end of the run
    else:
        t1 = check_number("window end", window[1], "s", lower=t0, lower_open=True, error=MetricsError)
    if closed not in ("left", "both"):
        raise MetricsError(f"closed: expected 'left' or 'both', found {closed!r}")
    upper = t <= t1 + TIME_TOL if closed == "both" else t < t1 - TIME_TOL
    mask = (t >= t0 - TIME_TOL) & upper
    if not mask.any():
        raise MetricsError(f"window [{t0:g}, {t1:g}{']' if closed == 'both' else ')'} s: contains no samples "
                           f"(samples span {t.min():g} to {t.max():g} s)")
    return mask, (t0, t1)


def tracking_errors(t: Any, y: Any, y_ref: Any, window: tuple[float, float], *, closed: str = "left") -> TrackingErrors:
    """RMS, maximum and mean of the tracking error ``y - y_ref`` over a stated time window.

    Parameters
    ----------
    t : sample times [s]
    y : position [m]
    y_ref : reference position [m], same length
    window : (t0, t1) [s]; required, because every number must say which part of a run it describes
        (t1 may be ``math.inf``: to the end). Ends are compared with a slack of :data:`TIME_TOL`.
    closed : ``"left"`` (default): t0 <= t < t1, so consecutive windows share no sample;
        ``"both"``: t0 <= t <= t1

    Returns
    -------
    TrackingErrors : rms, max_abs, mean [m], window [s], n

    Raises
    ------
    MetricsError : mismatched lengths, non-finite samples, t1 <= t0, or no sample in the window.
    """
    t = _array("t", t)
    e = _array("y", y, t.size) - _array("y_ref", y_ref, t.size)
    mask, span = _window_mask(t, window, closed)
    w = e[mask]
    return TrackingErrors(rms=math.sqrt(float(np.mean(w * w))), max_abs=float(np.max(np.abs(w))),
                          mean=float(np.mean(w)), window=span, n=int(w.size))


@dataclass(frozen=True)
class Hold:
    """One stretch of constant reference and the error held there.

    Attributes
    ----------
    t0, t1 : first and last sample time of the constant reference [s]
    mean_error : mean of ``y - y_ref`` over the samples with t >= t0 + settle [m]
    y_ref : the reference held [m] (its mean over the hold)
    n : number of samples averaged
    """

    t0: float
    t1: float
    mean_error: float
    y_ref: float
    n: int


def _constant_runs(r: np.ndarray, tolerance: float) -> list[tuple[int, int]]:
    """Maximal index runs [i, j] (greedy from the left) over which max(r) - min(r) <= tolerance."""
    runs = []
    # candidate stretches where consecutive samples move by <= tolerance; inside, split on the range
    step_ok = np.abs(np.diff(r)) <= tolerance
    edges = np.flatnonzero(np.diff(np.concatenate(([0], step_ok.astype(np.int8), [0]))))
    for a, b in zip(edges[::2], edges[1::2]):   # samples a..b have small steps between them
        if np.ptp(r[a:b + 1]) <= tolerance:      # the usual case: one hold, no sample loop
            runs.append((int(a), int(b)))
            continue
        i = a
        lo = hi = r[i]
        for k in range(a + 1, b + 1):
            lo, hi = min(lo, r[k]), max(hi, r[k])
            if hi - lo > tolerance:
                runs.append((i, k - 1))
                i, lo, hi = k, r[k], r[k]
        runs.append((i, b))
    return runs


def steady_state_errors(t: Any, y: Any, y_ref: Any, *, min_hold: float = 0.5, settle: float = 0.25,
                        tolerance: float = 1e-6) -> list[Hold]:
    """Mean tracking error at each hold: a stretch where ``y_ref`` stays constant for ``min_hold`` s or more.

    Parameters
    ----------
    t : sample times, increasing [s]
    y : position [m]
    y_ref : reference position [m], same length
    min_hold : shortest constant stretch counted as a hold [s] (default 0.5 s), measured from its first
        to its last sample
    settle : time after the hold starts that is left out of the mean, the transient [s]
        (default 0.25 s); must be shorter than ``min_hold``
    tolerance : largest spread max(y_ref) - min(y_ref) within a hold [m] (default 1 µm)

    Returns
    -------
    list[Hold] : the holds in time order (t0, t1, mean_error, y_ref, n); empty when there is none

    Raises
    ------
    MetricsError : mismatched lengths, non-finite samples, times that do not increase, or settings
        out of range (min_hold <= 0, settle < 0 or settle >= min_hold, tolerance < 0).
    """
    t = _array("t", t)
    e = _array("y", y, t.size) - _array("y_ref", y_ref, t.size)
    r = _array("y_ref", y_ref, t.size)
    check_number("min_hold", min_hold, "s", lower=0.0, lower_open=True, error=MetricsError)
    check_number("settle", settle, "s", lower=0.0, upper=min_hold, upper_open=True, error=MetricsError)
    check_number("tolerance", tolerance, "m", lower=0.0, error=MetricsError)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise MetricsError(f"t: expected increasing sample times, found t[{i + 1}] = {float(t[i + 1])!r} after {float(t[i])!r}")
    holds = []
    for i, j in _constant_runs(r, tolerance):
        if t[j] - t[i] < min_hold - TIME_TOL:
            continue
        sel = slice(i + int(np.searchsorted(t[i:j + 1], t[i] + settle - TIME_TOL)), j + 1)
        holds.append(Hold(t0=float(t[i]), t1=float(t[j]), mean_error=float(np.mean(e[sel])),
                          y_ref=float(np.mean(r[i:j + 1])), n=int(e[sel].size)))
    return holds


def residual_autocorrelation(residual: Any, max_lag: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Normalised auto-correlation of a residual and its 99 % whiteness band.

    ``acf[k] = R(k) / R(0)`` with ``R(k) = (1/N) Σ_t ε(t) ε(t+k)`` (no mean removed: a biased residual
    is not white either). For a white residual, √N·acf[k] (k ≥ 1) is asymptotically N(0, 1), so about
    1 % of the lags fall outside ±2.576/√N (L. Ljung, *System Identification: Theory for the User*,
    2nd ed., 1999, sec. 16.6, residual analysis / whiteness test).

    Parameters
    ----------
    residual : ε(t), equally spaced samples [any unit]
    max_lag : largest lag k [samples], 1 <= max_lag < N

    Returns
    -------
    lags : 0..max_lag [samples]
    acf : normalised auto-correlation, acf[0] = 1 [1]
    band99 : 2.576/√N [1], the 99 % band half-width

    Raises
    ------
    MetricsError : non-finite samples, an all-zero residual, or max_lag out of range.
    """
    eps = _array("residual", residual)
    n = eps.size
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or not 1 <= max_lag < n:
        raise MetricsError(f"max_lag: expected an integer in [1, {n - 1}] (the residual has {n} samples), "
                           f"found {max_lag!r}")
    size = 1 << int(2 * n - 1).bit_length()          # zero-padded: linear, not circular, correlation
    spectrum = np.fft.rfft(eps, size)
    r = np.fft.irfft(spectrum * np.conj(spectrum), size)[:max_lag + 1] / n
    if not r[0] > 0.0:
        raise MetricsError(f"residual: expected a non-zero residual, found all {n} samples zero")
    return np.arange(max_lag + 1), r / r[0], Z99 / math.sqrt(n)


def fraction_outside_band(acf: Any, band: float) -> float:
    """Fraction of lags k >= 1 with ``|acf[k]| > band`` (about 0.01 for a white residual and the 99 % band).

    Parameters
    ----------
    acf : normalised auto-correlation from :func:`residual_autocorrelation`, acf[0] = 1 [1]
    band : band half-width, e.g. its ``band99`` [1]

    Returns
    -------
    float : fraction in [0, 1]

    Raises
    ------
    MetricsError : fewer than two lags, non-finite values, or a negative band.
    """
    a = _array("acf", acf)
    if a.size < 2:
        raise MetricsError(f"acf: expected lags 0..max_lag with max_lag >= 1, found {a.size} value(s)")
    b = check_number("band", band, "", lower=0.0, error=MetricsError)
    return float(np.mean(np.abs(a[1:]) > b))
