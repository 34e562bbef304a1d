"""The reference a logged run tracked, rebuilt from its ``y_ref`` samples with three derivatives.

The cascade controller needs y_d and its first three derivatives (paper eqs 26-27 and 31 use up
to the jerk). A log carries only the sampled y_ref, so it is fitted with a quintic smoothing
spline (scipy ``make_smoothing_spline`` is cubic only; ``UnivariateSpline(k=5)`` with the
smoothing factor s = N sigma^2 of the estimated sample noise sigma): C4, so the jerk is
continuous. The stated error of each derivative is the difference between the spline of all
samples and the spline of every second sample (a self-consistency estimate of the discretisation
and noise error; it is zero only for a reference the spline reproduces exactly).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import UnivariateSpline
from scipy.signal import savgol_coeffs, savgol_filter

from servopneu.plant.errors import InputError

#: relative derivative error (stated error / peak |derivative|) above which a warning is raised
DERIVATIVE_WARN = 0.05


@dataclass(frozen=True)
class ReferenceFit:
    """y_ref rebuilt as a spline.

    Attributes
    ----------
    samples : numpy.ndarray
        Shape (4, N) on the replay's time grid: y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3].
    noise : float
        Estimated white noise of the logged y_ref [m] (0 for a clean reference).
    residual_rms : float
        RMS of y_ref - spline [m].
    errors : tuple of float
        Stated RMS error of y_d, dy_d, ddy_d, dddy_d [m, m/s, m/s^2, m/s^3] (spline of all
        samples against spline of every second sample).
    peaks : tuple of float
        max |derivative| of each of the four rows [SI].
    warnings : tuple of str
        Why the reference may be too noisy or too coarse for the controller's derivatives.
    """

    samples: np.ndarray
    noise: float
    residual_rms: float
    errors: tuple[float, float, float, float]
    peaks: tuple[float, float, float, float]
    warnings: tuple[str, ...]

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary (no samples)."""
        return {"method": "quintic smoothing spline (scipy UnivariateSpline, k=5, s=N sigma^2)",
                "noise_m": self.noise, "residual_rms_m": self.residual_rms,
                "stated_error": dict(zip(("y_d_m", "dy_d_m_s", "ddy_d_m_s2", "dddy_d_m_s3"), self.errors)),
                "peak": dict(zip(("y_d_m", "dy_d_m_s", "ddy_d_m_s2", "dddy_d_m_s3"), self.peaks))}


def white_noise_std(x: np.ndarray, window: int = 31) -> float:
    """White noise on a smooth signal [unit of x]: the RMS residual of a cubic Savitzky-Golay
    smoother over ``window`` samples, divided by sqrt(1 - h0) (h0 the smoother's centre weight,
    so that the residual of white noise of std s has RMS s exactly). Jittered time stamps count
    as noise here, as they should for the spline: they scatter y_ref about a smooth curve.
    """
    if x.size < window + 2:
        return 0.0
    residual = x - savgol_filter(x, window, 3, mode="interp")
    h0 = float(savgol_coeffs(window, 3)[window // 2])
    return float(np.sqrt(np.mean(residual[window:-window] ** 2) / (1.0 - h0)))


def _spline(t: np.ndarray, y: np.ndarray, sigma: float) -> tuple[UnivariateSpline, bool]:
    """The smoothing spline, and whether FITPACK reached its residual target (it warns, and returns its
    last iterate, when 20 iterations do not; the residual is then reported, not printed as a warning)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        spline = UnivariateSpline(t, y, k=5, s=t.size * sigma**2)
    return spline, not any(issubclass(w.category, UserWarning) for w in caught)


def fit_reference(t_log: np.ndarray, y_ref: np.ndarray, t: np.ndarray, where: str) -> ReferenceFit:
    """Fit the logged reference and evaluate it with its derivatives on the replay grid ``t``.

    Parameters
    ----------
    t_log : numpy.ndarray
        Logged sample times [s], increasing.
    y_ref : numpy.ndarray
        Logged reference [m].
    t : numpy.ndarray
        Replay time grid [s] (inside the logged span).
    where : str
        The log, for messages.

    Returns
    -------
    ReferenceFit

    Raises
    ------
    InputError
        Fewer than 12 samples (a quintic spline of every second sample needs 6), or times that
        do not increase.
    """
    if t_log.size < 12:
        raise InputError(f"{where}: y_ref: expected at least 12 samples to rebuild the reference, found {t_log.size}")
    if not np.all(np.diff(t_log) > 0):
        raise InputError(f"{where}: t: expected increasing sample times for the reference spline")
    sigma = white_noise_std(y_ref)
    full, converged = _spline(t_log, y_ref, sigma)
    half, _ = _spline(t_log[::2], y_ref[::2], sigma)
    samples = np.array([full.derivative(k)(t) if k else full(t) for k in range(4)])
    # the error estimate leaves out the outermost 2 % where the half-sample spline extrapolates
    span = t_log[-1] - t_log[0]
    inner = (t > t_log[0] + 0.02 * span) & (t < t_log[-1] - 0.02 * span)
    check = t[inner] if inner.any() else t
    errors = tuple(float(np.sqrt(np.mean((full.derivative(k)(check) - half.derivative(k)(check)) ** 2)) if k else
                         np.sqrt(np.mean((full(check) - half(check)) ** 2))) for k in range(4))
    peaks = tuple(float(np.max(np.abs(row))) for row in samples)
    residual = float(np.sqrt(np.mean((y_ref - full(t_log)) ** 2)))
    warns = []
    if not converged:
        warns.append(f"{where}: y_ref: the smoothing spline stopped at FITPACK's iteration limit; its residual "
                     f"{residual:.3g} m against the logged noise {sigma:.3g} m")
    # a held (coarse) reference: samples where the spline moves but the logged value did not
    v_log = np.abs(full.derivative(1)(t_log[1:]))
    moving = v_log > 0.01 * peaks[1] if peaks[1] > 0 else np.zeros(v_log.size, bool)
    held = moving & (np.diff(y_ref) == 0)
    names = ("dy_d", "ddy_d", "dddy_d")
    for k in (1, 2):   # the jerk is only a feed-forward of eq. 31's rate term: warn on v and a
        if peaks[k] > 0 and errors[k] > DERIVATIVE_WARN * peaks[k]:
            warns.append(f"{where}: y_ref is too noisy or too coarse for its derivatives: stated error of {names[k - 1]} "
                         f"{errors[k]:.3g} is {100 * errors[k] / peaks[k]:.0f} % of its peak {peaks[k]:.3g} (SI)")
    if moving.any() and held[moving].mean() > 0.3:
        warns.append(f"{where}: y_ref is coarse: held for {100 * held[moving].mean():.0f} % of the samples while "
                     f"the reference moves (a slower or quantised reference); its derivatives are interpolated")
    return ReferenceFit(samples, sigma, residual, errors, peaks, tuple(warns))  # type: ignore[arg-type]
