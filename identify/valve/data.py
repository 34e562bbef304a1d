"""From clamped-piston log frames to mass-flow points per valve path.

Per log: check the clamp and the sensors (segments.py), find the steps of constant command,
differentiate each chamber pressure (flow.py), keep per step and chamber the samples after
the valve's response and the differentiator's half window and before the pressure settles,
and turn dp/dt into q = V/(r R T) dp/dt with V from the clamp position and dead volumes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number
from servopneu.plant.rig import RigGeometry

from .flow import Differentiator, mass_flow_from_pressure
from .paths import PathData, group_amplitudes
from .segments import Step, ValveDataError, active_range, check_clamped, check_not_saturated, find_steps, noise_std


class ValveWarning(UserWarning):
    """Something about the valve data worth a look (supply mismatch, doubtful separability...)."""


@dataclass(frozen=True)
class Settings:
    """Settings of the valve identification.

    window : differentiator window [s]; polyorder : its polynomial degree; response : time skipped
    after each command change for the valve's response [s]; settle_factor : a chamber counts as
    settled when its smoothed ``|dp/dt|`` falls below this many times the dp/dt noise;
    polytropic_exponent : r of q = V/(r R T) dp/dt (None: the rig's heat capacity ratio, the
    paper's adiabatic r); degrees : candidate degrees of the pressure polynomial; iso_m : the ISO
    subsonic index m (held unless fit_iso_m); pressure_spacing : points of a step are taken evenly
    in pressure, this far apart [Pa] (a settling tail holds many samples at nearly one pressure,
    where the differentiator's bias is largest; even spacing keeps it from dominating the fit);
    separability_threshold : warn when a rank-1 map
    explains less than this share [%] of the binned flow table (separability.py: 100 (1 - ||T - T1|| / ||T||)).
    """

    window: float = 0.021
    polyorder: int = 3
    response: float = 0.005
    settle_factor: float = 3.0
    polytropic_exponent: float | None = None
    degrees: tuple[int, ...] = tuple(range(1, 9))
    iso_m: float = 0.5
    fit_iso_m: bool = False
    separability_threshold: float = 97.0
    pressure_spacing: float = 2000.0

    def __post_init__(self) -> None:
        # bad settings are refused, never repaired
        check_number("valve setting window", self.window, "s", lower=0.0, lower_open=True, upper=1.0)
        if isinstance(self.polyorder, bool) or not isinstance(self.polyorder, int) or not 1 <= self.polyorder <= 6:
            raise InputError(f"valve setting polyorder: expected an integer in 1..6, found {self.polyorder!r}")
        check_number("valve setting response", self.response, "s", lower=0.0, upper=1.0)
        check_number("valve setting settle_factor", self.settle_factor, "1", lower=0.0, lower_open=True)
        if self.polytropic_exponent is not None:
            check_number("polytropic_exponent", self.polytropic_exponent, "1", lower=1.0, upper=2.0)
        degrees = tuple(self.degrees)
        if not degrees or any(isinstance(d, bool) or not isinstance(d, int) or not 1 <= d <= 12 for d in degrees):
            raise InputError(f"valve setting degrees: expected integers in 1..12, found {list(degrees)}")
        object.__setattr__(self, "degrees", degrees)
        check_number("valve setting iso_m", self.iso_m, "1", lower=0.2, upper=1.5)
        check_number("valve setting separability_threshold", self.separability_threshold, "%", lower=0.0,
                     lower_open=True, upper=100.0)
        check_number("valve setting pressure_spacing", self.pressure_spacing, "Pa", lower=0.0)

    def to_dict(self) -> dict[str, Any]:
        """The settings as the fit record stores them.

        Returns
        -------
        dict
            Keys with their units in the name (``window_s``, ``response_s``, ``pressure_spacing_Pa``).
        """
        return {"window_s": self.window, "polyorder": self.polyorder, "response_s": self.response,
                "settle_factor": self.settle_factor, "polytropic_exponent": self.polytropic_exponent,
                "degrees": list(self.degrees), "iso_m": self.iso_m, "fit_iso_m": self.fit_iso_m,
                "separability_threshold_percent": self.separability_threshold,
                "pressure_spacing_Pa": self.pressure_spacing}


@dataclass
class LogData:
    """What one log contributed: name, clamp, noise levels, steps, and its points (a frame)."""

    name: str
    clamp: dict[str, float]
    pressure_noise: dict[str, float]
    volumes: tuple[float, float]
    steps: list[Step]
    points: pd.DataFrame
    supply: float | None
    supply_noise: float | None
    differentiator: Differentiator
    warnings: list[str] = field(default_factory=list)


def _sample_period(t: np.ndarray, where: str) -> float:
    """The mean of the intervals [s] shorter than 1.5 median intervals: where rows are stamped on
    arrival (a recorder's jitter), the mean telescopes to the span, while the median of jittered
    intervals is off by about jitter / sqrt(samples) (0.07 % on a 0.3 ms jitter), and so is dp/dt."""
    if t.size < 2:
        raise ValveDataError(f"{where}: {t.size} sample(s): too short to differentiate")
    d = np.diff(t)
    return float(np.mean(d[d < 1.5 * np.median(d)]))


def extract_log(frame: pd.DataFrame, index: int, name: str, rig: RigGeometry, settings: Settings) -> LogData:
    """The flow points of one clamped-piston log.

    Parameters
    ----------
    frame : t [s], y [m], p1, p2 [Pa], u [V], optionally ps [Pa]; index : the log's number;
    name : the log, for messages; rig : its geometry; settings : the identification settings

    Returns
    -------
    LogData : points with columns t, log, step, chamber, sign, u, p [Pa], q_measured [kg/s], sigma_q [kg/s]

    Raises
    ------
    ValveDataError : moving piston, saturated sensor, too short to differentiate
    """
    where = f"log {name}"
    for col in ("t", "y", "p1", "p2", "u"):
        if col not in frame:
            raise ValveDataError(f"{where}: no {col} signal; expected t, y, p1, p2, u (and ps where logged)")
    t = frame["t"].to_numpy(dtype=float)
    dt = _sample_period(t, where)
    diff = Differentiator.from_time(settings.window, dt, settings.polyorder)
    if t.size < 3 * diff.window:
        raise ValveDataError(f"{where}: {t.size} samples: too short to differentiate (the {diff.window}-sample "
                             f"differentiator needs at least {3 * diff.window})")
    clamp = check_clamped(t, frame["y"].to_numpy(dtype=float), rig.stroke, where)
    supply = float(np.median(frame["ps"])) if "ps" in frame else rig.supply_pressure
    for sig in ("p1", "p2"):
        check_not_saturated(sig, frame[sig].to_numpy(dtype=float), t, where,
                            ends=(rig.atmospheric_pressure, supply))
    y = clamp["y_clamp"]
    if not 0.0 <= y <= rig.stroke:
        raise ValveDataError(f"{where}: the clamp position {y:.4f} m is outside the stroke [0, {rig.stroke:g}] m")
    volumes = rig.volumes(y)
    r = settings.polytropic_exponent if settings.polytropic_exponent is not None else rig.heat_capacity_ratio
    rRT = r * rig.gas_constant * rig.temperature
    steps, u_tol = find_steps(t, frame["u"].to_numpy(dtype=float), index)
    skip = int(round(settings.response / dt))
    has_ps = "ps" in frame
    ps_all = frame["ps"].to_numpy(dtype=float) if has_ps else None
    rows = []
    noise = {}
    for chamber in (1, 2):
        p = frame[f"p{chamber}"].to_numpy(dtype=float)
        sigma_p = noise_std(p)
        noise[f"p{chamber}"] = sigma_p
        dp = diff.derivative(p)
        # a wider centred smoother decides where the chamber has settled (not the noisy dp/dt itself,
        # which would select on the noise and bias the tail)
        wide = Differentiator.from_time(3 * diff.window * dt, dt, 2)
        dp_wide = wide.derivative(p)
        p_smooth = diff.smooth(p)
        sigma_dp = sigma_p * diff.noise_gain
        sigma_q = float(mass_flow_from_pressure(sigma_dp, volumes[chamber - 1], rRT))
        for j, s in enumerate(steps):
            if abs(s.u) <= u_tol:
                s.reason = s.reason or "null command"
                s.chambers[chamber] = None
                continue
            start, stop = s.i0 + skip + diff.half, s.i1 - diff.half
            if stop - start < 5:
                s.reason = s.reason or (f"too short to differentiate ({s.i1 - s.i0} samples, the differentiator "
                                        f"trims {skip + diff.half} + {diff.half})")
                s.chambers[chamber] = None
                continue
            rng = active_range(dp_wide, start, stop, settings.settle_factor * sigma_dp)
            s.chambers[chamber] = rng
            if rng is None or rng[1] - rng[0] < 3:
                s.chambers[chamber] = None
                continue
            idx = even_in_pressure(p_smooth, np.arange(*rng), settings.pressure_spacing)
            q = mass_flow_from_pressure(dp[idx], volumes[chamber - 1], rRT)
            rows.append(pd.DataFrame({"t": t[idx], "log": index, "step": j, "chamber": chamber,
                                      "sign": int(np.sign(s.u)), "u": s.u, "p": p[idx], "q_measured": q,
                                      "sigma_q": sigma_q}))
    supply = supply_noise = None
    if has_ps:
        supply_noise = noise_std(ps_all)
        supply = float(np.median(ps_all))
    for s in steps:
        if has_ps:
            s.ps = float(np.median(ps_all[s.i0:s.i1]))
        if not s.reason:
            if all(s.chambers.get(c) is None for c in (1, 2)):
                s.reason = "no pressure change above noise (settled, or inside the dead zone)"
            else:
                s.used = True
    points = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["t", "log", "step", "chamber", "sign", "u", "p", "q_measured", "sigma_q"])
    return LogData(name, clamp, noise, volumes, steps, points, supply, supply_noise, diff)


def even_in_pressure(p_smooth: np.ndarray, idx: np.ndarray, spacing: float) -> np.ndarray:
    """The samples of ``idx`` at which the smoothed pressure has travelled another ``spacing`` since
    the last one taken (the first always).

    Parameters
    ----------
    p_smooth : smoothed pressure of the whole log [Pa]; idx : candidate sample indices (ascending);
    spacing : pressure travel between kept samples [Pa] (<= 0 keeps all)

    Returns
    -------
    ndarray : the kept indices
    """
    if spacing <= 0 or idx.size < 2:
        return idx
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(p_smooth[idx])))])
    level = np.floor(travel / spacing)
    keep = np.concatenate([[True], level[1:] > level[:-1]])
    return idx[keep]


def supply_pressure(logs: Sequence[LogData], rig: RigGeometry) -> tuple[float, str, list[str]]:
    """The supply pressure of the fit: the median logged ps over the used steps where ps is
    logged, else the rig's; a logged value within 3 x its sensor noise (at least 200 Pa) of the
    rig's is the same pressure, and the rig's value is kept (so the bundle's rig and valve agree).

    Parameters
    ----------
    logs : the extracted logs; rig : the rig geometry (its supply_pressure [Pa])

    Returns
    -------
    (ps [Pa], where it came from, warnings) : a disagreement beyond noise, or a supply that varies
    between steps by more than 6 x its noise (at least 1 kPa), is a warning
    """
    values = [s.ps for log in logs for s in log.steps if s.used and s.ps is not None]
    if not values:
        return rig.supply_pressure, "rig supply_pressure (no ps logged)", []
    ps = float(np.median(values))
    noises = [log.supply_noise for log in logs if log.supply_noise]
    sigma = max(noises) if noises else 0.0
    out = []
    tol = max(3.0 * sigma, 200.0)
    source = "median of the logged ps over the used steps"
    if abs(ps - rig.supply_pressure) > tol:
        out.append(f"the logged supply pressure {ps / 1e5:.4f} bar differs from the rig's supply_pressure "
                   f"{rig.supply_pressure / 1e5:.4f} bar by more than the sensor noise (3 x {sigma:.0f} Pa); "
                   f"the map (and the bundle's rig) use the logged one")
    else:
        # indistinguishable within noise: keep the rig's value, so the bundle's rig and valve agree
        # with an existing bundle of the same rig
        source = (f"rig supply_pressure (the logged median {ps / 1e5:.4f} bar agrees within 3 x the "
                  f"{sigma:.0f} Pa sensor noise)")
        ps = rig.supply_pressure
    spread = max(values) - min(values)
    if spread > max(6.0 * sigma, 1000.0):
        out.append(f"the supply pressure varies by {spread / 1e5:.3f} bar between steps (a drooping regulator?); "
                   f"the map uses the median {ps / 1e5:.4f} bar")
    return ps, source, out


def path_data(points: pd.DataFrame, chamber: int, sign: int, ps: float, pa: float, T: float,
              tolerance: float = 0.02) -> PathData | None:
    """The points of one path (chamber and sign of u) grouped by command amplitude.

    Parameters
    ----------
    points : the flow points of all logs; chamber : 1 or 2; sign : +1 or -1; ps, pa : supply and
    atmospheric pressure [Pa]; T : supply temperature [K]; tolerance : amplitudes closer than this
    are one [V]

    Returns
    -------
    PathData or None : None when the path has no points
    """
    sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
    if sel.empty:
        return None
    amps, labels = group_amplitudes(np.abs(sel["u"].to_numpy()), tolerance)
    return PathData(chamber, sign, sel["p"].to_numpy(float), sel["q_measured"].to_numpy(float),
                    sel["sigma_q"].to_numpy(float), labels, amps, ps, pa, T)
