"""The cascade controller with LuGre friction compensation (paper, sections 4-5).

The equations are implemented, each with its number, in ``controller/_kernel.py``
(``cascade_law``); this class holds the gains, checks them against the paper's
stability conditions (46)-(48), and packs them for the compiled loop.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from servopneu.plant import Bundle
from servopneu.plant.errors import ParameterError, StabilityWarning

from . import settings as defaults
from ._kernel import controller_record
from .settings import PAPER_GAINS, ControllerSettings, check_setting, settings_from

__all__ = ["PAPER_GAINS", "CascadeController", "StabilityReport", "smoothing_m"]


def smoothing_m(v: Any, kv: float) -> Any:
    """The smoothed ``|v|`` of the modified observer, m(v) = (2/pi) v atan(kv v) (paper, eq. 23).

    Parameters
    ----------
    v : float or array_like
        Velocity [m/s].
    kv : float
        Slope of the smoothing [s/m].

    Returns
    -------
    float or numpy.ndarray
        m(v) [m/s], >= 0.
    """
    return 2.0 / math.pi * np.asarray(v) * np.arctan(kv * np.asarray(v))


@dataclass(frozen=True)
class StabilityReport:
    """The paper's sufficient conditions for a uniformly positive definite N2 (eqs 46-48) at m_bar.

    Attributes
    ----------
    v_max : float
        The speed bound evaluated [m/s].
    m_bar : float
        m(v_max) [m/s].
    condition_46, condition_47, condition_48 : bool
        Whether each condition holds.
    KD_required : float
        The KD [N s/m] that (47) needs at v_max.
    v_guaranteed : float
        The largest ``|v|`` [m/s] up to which (47) holds with this KD.
    """

    v_max: float
    m_bar: float
    condition_46: bool
    condition_47: bool
    condition_48: bool
    KD_required: float
    v_guaranteed: float

    @property
    def ok(self) -> bool:
        """True when all three conditions hold."""
        return self.condition_46 and self.condition_47 and self.condition_48


@dataclass(frozen=True)
class CascadeController:
    """The paper's cascade controller (eqs 21-38); defaults in :mod:`servopneu.controller.settings`.

    Parameters
    ----------
    bundle : Bundle
        The controller's model of the rig (nominal parameters: geometry, valve map for the
        inverse of eq. 38, LuGre values for the observer).
    KD : float
        Gain of eq. 26 [N s/m], > 0.
    lam : float
        lambda of eq. 27 [1/s], > 0 (the rig file's ``lambda``).
    Kp : float
        Pressure-loop gain of eq. 31 [1/s], > 0.
    K : float
        Observer gain of eq. 23 [m/(N s), the unit of eq. 46's bound 2/sigma1], > 0 and
        < 2/sigma1 with friction compensation (eq. 46).
    kv : float
        Slope of the smoothing m(v) [s/m], > 0.
    velocity_filter_tau : float
        First-order low-pass on the backward difference of y [s], >= 0 (0 = raw difference).
    friction_compensation : bool
        Add the LuGre observer's F_hat (eqs 21, 23).
    inverse_blend : float
        [Pa/s], >= 0: for ``|u_hat|`` below it the command is blended linearly to 0 V instead of
        jumping across the valve's dead zone (0 = the exact inverse of eq. 38 everywhere). The
        default, about 3 % of u_hat at full opening mid-stroke, corresponds to a pressure error of
        inverse_blend / Kp = 3.3 kPa, i.e. 1.4 N on the paper's piston; with SensorNoise.typical()
        it cuts dead-zone crossings while holding from ~1000 to ~20 in 2 s.
    complementary_tau : float
        [s], >= 0. 0 (default) = the paper's velocity estimate, a filtered backward difference
        of y. > 0 = a complementary filter with that crossover: the model's acceleration
        (A p_Delta - F_hat)/M integrated at high frequency, the differenced position at low
        frequency. With a calibrated bundle and sensor noise it cuts the velocity noise ~8x and
        the tracking error ~7x; with a wrong model it biases the velocity by complementary_tau
        times the acceleration error, so use it once the bundle is calibrated.
    extra : Mapping
        Free-form annotations, not compared and not used by the controller.

    Raises
    ------
    ParameterError
        ``bundle`` not a Bundle, a setting out of range (named as the argument, e.g. ``lam``),
        or K >= 2/sigma1 (eq. 46).
    """

    bundle: Bundle
    KD: float = defaults.DEFAULT_KD
    lam: float = defaults.DEFAULT_LAMBDA
    Kp: float = defaults.DEFAULT_KP
    K: float = defaults.DEFAULT_K
    kv: float = defaults.DEFAULT_KV
    velocity_filter_tau: float = defaults.DEFAULT_VELOCITY_FILTER_TAU
    friction_compensation: bool = defaults.DEFAULT_FRICTION_COMPENSATION
    inverse_blend: float = defaults.DEFAULT_INVERSE_BLEND
    complementary_tau: float = defaults.DEFAULT_COMPLEMENTARY_TAU
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.bundle, Bundle):
            raise ParameterError(f"bundle: expected a servopneu.plant.Bundle, found {type(self.bundle).__name__}")
        # the valve inverse (eq. 38) and the observer (eqs 21, 23) need both identified sections
        self.bundle.require("valve", "build the cascade controller (valve inverse, eq. 38)")
        self.bundle.require("friction", "build the cascade controller (friction observer, eqs 21-23)")
        for name in ("KD", "lam", "Kp", "K", "kv", "velocity_filter_tau", "friction_compensation", "inverse_blend",
                     "complementary_tau"):
            object.__setattr__(self, name, check_setting(name, getattr(self, name)))
        limit = 2.0 / self.bundle.friction.sigma1 if self.bundle.friction.sigma1 > 0 else math.inf
        if self.friction_compensation and self.K >= limit:
            raise ParameterError(
                f"controller gain K: expected K < 2/sigma1 = {limit:.4g} (paper eq. 46), found {self.K:g}"
            )

    @classmethod
    def from_settings(cls, bundle: Bundle, settings: Any) -> CascadeController:
        """The controller a rig file's ``[controller]`` table (or an object of settings) describes.

        Parameters
        ----------
        bundle : Bundle
            The controller's model of the rig. ``settings.model_bundle``, if any, is not read
            here: the caller resolves it to ``bundle``.
        settings : Mapping, ControllerSettings, CascadeController or object
            A mapping with the rig file keys (``KD``, ``lambda``, ``Kp``, ``K``, ``kv``,
            ``velocity_filter_tau``, ``friction_compensation``, ``inverse_blend``,
            ``complementary_tau``, ``model_bundle``), a :class:`ControllerSettings`, or an object
            with those attributes (``lam`` or ``lambda``). Absent keys take the defaults of
            :mod:`servopneu.controller.settings`.

        Returns
        -------
        CascadeController

        Raises
        ------
        ParameterError
            An unknown key or attribute, naming the closest valid key (``'Kd'`` -> ``'KD'``),
            or a value out of range, naming the key as written.
        """
        if isinstance(settings, CascadeController):
            settings = settings.controller_settings()
        return cls(bundle, **settings_from(settings).gains())

    def stability(self, v_max: float) -> StabilityReport:
        """Evaluate eqs 46-48 with m_bar = m(v_max) (paper, Stability Analysis).

        Parameters
        ----------
        v_max : float
            The largest speed [m/s] the run reaches (its sign is ignored).

        Returns
        -------
        StabilityReport

        Notes
        -----
        The paper bounds g(v) by Fs when deriving (47)-(48) from Gershgorin's condition (ii);
        condition (ii) has to hold for every g in [Fc, Fs], so its worst case g = Fc is used here —
        the paper's Fs version is not conservative.
        """
        fr = self.bundle.friction
        m_bar = float(smoothing_m(abs(v_max), self.kv))
        s0s1 = fr.sigma0 * fr.sigma1
        g_low = min(fr.Fc, fr.Fs)
        c46 = self.K < (2.0 / fr.sigma1 if fr.sigma1 > 0 else math.inf)
        c48 = self.K < 0.5 * m_bar / g_low
        kd_req = s0s1 * (0.5 * m_bar / g_low - self.K)
        c47 = self.KD > kd_req
        # the largest |v| at which (ii) holds, with g at its lower bound Fc
        m_ok = 2.0 * fr.Fc * (self.KD + s0s1 * self.K) / s0s1 if s0s1 > 0 else math.inf
        v_ok = _inverse_m(m_ok, self.kv)
        return StabilityReport(float(abs(v_max)), m_bar, c46, c47, c48, kd_req, v_ok)

    def warn_stability(self, v_max: float) -> StabilityReport:
        """Warn (StabilityWarning) if, with friction compensation, eqs 46-48 fail for speeds up to v_max.

        Parameters
        ----------
        v_max : float
            The largest speed [m/s] the run reaches.

        Returns
        -------
        StabilityReport
            As :meth:`stability`.
        """
        rep = self.stability(v_max)
        if self.friction_compensation and not rep.ok:
            failed = [f"({n})" for n, ok in ((46, rep.condition_46), (47, rep.condition_47), (48, rep.condition_48)) if not ok]
            detail = ""
            if not rep.condition_47:
                detail = (f"; (47) needs KD > {rep.KD_required:.4g} N s/m at |v| = {rep.v_max:.3g} m/s, "
                          f"found KD = {self.KD:g}: the convergence proof covers |v| < {rep.v_guaranteed * 1e3:.3g} mm/s only")
            warnings.warn(f"cascade controller gains break the paper's stability condition(s) {', '.join(failed)}"
                          f"{detail}", StabilityWarning, stacklevel=3)
        return rep

    def kernel_params(self) -> np.ndarray:
        """Gains and nominal model (rig, friction) for the compiled loop, by name.

        Returns
        -------
        numpy.ndarray
            Shape (1,), dtype ``_kernel.CONTROLLER_DTYPE`` (fields and units there); the
            nominal valve map goes to the kernel as ``bundle.valve.kernel``.
        """
        r, fr = self.bundle.rig, self.bundle.friction
        return controller_record(
            KD=self.KD, lam=self.lam, Kp=self.Kp, K=self.K, kv=self.kv, velocity_filter_tau=self.velocity_filter_tau,
            friction_compensation=self.friction_compensation, inverse_blend=self.inverse_blend,
            complementary_tau=self.complementary_tau, M=r.moving_mass, A=r.piston_area, L=r.stroke,
            V10=r.dead_volume_1, V20=r.dead_volume_2, r=r.heat_capacity_ratio,
            rRT=r.heat_capacity_ratio * r.gas_constant * r.temperature, sigma0=fr.sigma0, sigma1=fr.sigma1,
            sigma2=fr.sigma2, Fc=fr.Fc, Fs=fr.Fs, vs=fr.vs,
        )

    def settings(self) -> dict[str, Any]:
        """The ``[controller]`` table of a rig file describing this controller.

        Returns
        -------
        dict
            Rig file key (``lambda`` for ``lam``) -> value; ``from_settings(bundle, settings())``
            gives this controller back.
        """
        return self.controller_settings().to_dict()

    def controller_settings(self) -> ControllerSettings:
        """This controller's settings (without ``model_bundle``).

        Returns
        -------
        ControllerSettings
        """
        return ControllerSettings(**{name: getattr(self, name) for name in ControllerSettings().gains()})


def _inverse_m(m: float, kv: float) -> float:
    """The v >= 0 with m(v) = m (bisection; m is increasing on v >= 0)."""
    if not math.isfinite(m):
        return math.inf
    lo, hi = 0.0, max(1.0, m * 2 + 1.0)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if float(smoothing_m(mid, kv)) < m:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
