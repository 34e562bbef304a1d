"""Mass flow from the pressure of a closed chamber (paper eq. 2 at y' = 0; docs/explanation/identification.md#the-valve-map-identify-valve).

With the piston clamped the chamber volume V is constant and eq. 2 reduces to
``dp/dt = r R T q / V``, so ``q = V / (r R T) dp/dt``. dp/dt comes from a centred
Savitzky-Golay differentiator (a local polynomial fitted by least squares over a window
of ``2h + 1`` samples, its slope at the centre): no lag, and a white-noise gain stated by
:func:`savgol_noise_gain`. Near a step's edges the window would straddle the command
change, so each step is trimmed by ``h`` samples at both ends (segments.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number


@dataclass(frozen=True)
class Differentiator:
    """Centred Savitzky-Golay differentiator.

    window : full window length [samples], odd; polyorder : degree of the local polynomial;
    sample_period : dt [s].
    """

    window: int
    polyorder: int
    sample_period: float

    def __post_init__(self) -> None:
        if self.window % 2 == 0 or self.window < self.polyorder + 2:
            raise InputError(f"differentiator window: expected an odd number of samples > polyorder + 1 "
                             f"({self.polyorder + 1}), found {self.window}")

    @classmethod
    def from_time(cls, window_s: float, sample_period: float, polyorder: int = 3) -> Differentiator:
        """The odd window closest to ``window_s`` [s] at ``sample_period`` [s] (at least polyorder + 2 samples)."""
        check_number("valve differentiator window", window_s, "s", lower=0.0, lower_open=True)
        n = int(round(window_s / sample_period))
        n = max(n + (n % 2 == 0), polyorder + 2 + (polyorder % 2 == 1))
        return cls(n, polyorder, float(sample_period))

    @property
    def half(self) -> int:
        """h: samples trimmed at each edge of a step."""
        return self.window // 2

    @property
    def noise_gain(self) -> float:
        """std of dp/dt [Pa/s] per 1 Pa of white pressure noise: sqrt(sum c_k^2) / dt."""
        return savgol_noise_gain(self.window, self.polyorder, self.sample_period)

    def derivative(self, p: np.ndarray) -> np.ndarray:
        """dp/dt [Pa/s] of samples p [Pa]; the first and last ``half`` values are not centred (trim them)."""
        return savgol_filter(np.asarray(p, dtype=float), self.window, self.polyorder, deriv=1,
                             delta=self.sample_period, mode="interp")

    def smooth(self, p: np.ndarray) -> np.ndarray:
        """The centred local-polynomial value of p (same window) [Pa]."""
        return savgol_filter(np.asarray(p, dtype=float), self.window, self.polyorder, mode="interp")

    def to_dict(self) -> dict[str, Any]:
        return {"method": "Savitzky-Golay, centred (no lag)", "window_samples": self.window,
                "window_s": self.window * self.sample_period, "polyorder": self.polyorder,
                "sample_period_s": self.sample_period, "lag_s": 0.0,
                "noise_gain_per_s": self.noise_gain, "edge_trim_samples": self.half}


def savgol_noise_gain(window: int, polyorder: int, sample_period: float) -> float:
    """White-noise gain of the centred Savitzky-Golay first derivative [1/s].

    Parameters
    ----------
    window : window length [samples]; polyorder : polynomial degree; sample_period : dt [s]

    Returns
    -------
    float : std(dp/dt estimate) / std(p noise) [1/s] = sqrt(sum of squared coefficients) / dt
    """
    c = savgol_coeffs(window, polyorder, deriv=1, delta=sample_period)
    return float(math.sqrt(np.sum(c**2)))


def mass_flow_from_pressure(dp_dt: Any, volume: float, rRT: float) -> np.ndarray:
    """Net mass flow into a closed chamber q = V / (r R T) dp/dt [kg/s] (paper eq. 2 at y' = 0).

    Parameters
    ----------
    dp_dt : pressure rate [Pa/s]; volume : chamber volume V [m^3]; rRT : r R T [J/kg]

    Returns
    -------
    ndarray : q [kg/s]
    """
    return np.asarray(dp_dt, dtype=float) * (volume / rRT)
