"""The joint refinement of ``identify friction`` (stage 5 of :mod:`.pipeline`), its ring-down step and the
inputs of its covariance.

All six LuGre parameters are refined on the coherent windows and the map together, each part weighted
by its own residual RMS. On stiff bristles (sigma2/sigma0 below SIGMA1_SAMPLES samples) sigma1, and
sigma0 where the sample rate resolves the ring, come from presliding ring-downs (:mod:`.ringdown`).
The covariance is then built by the uncertainty policy (:mod:`.uncertainty_policy`) from what
:func:`error_sources` collects.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from servopneu.plant import LuGre

from ..covariance import Jacobian
from ..fitting import FitResult, fit_least_squares
from .dynamic import Window, fixed_substeps, window_residual
from .mapstage import FinalMap, map_jackknife, map_stderr
from .ringdown import RingdownFit, fit_ringdown, ringdown_period
from .static import static_residual
from .uncertainty import SIMULATION_RTOL, jacobian
from .uncertainty_policy import RINGDOWN_MIN_SAMPLES, SIGMA1_SAMPLES, ErrorSources, log_clusters, unit_clusters
from .windowfit import coherent, joint_parameters, lugre_of
from .windowstage import WindowFit

#: the windows' position residual is in units of this [m] (about the position sensor's noise)
POSITION_SCALE = 2e-5
#: the joint fit's parameter order (Fs = Fc + Fs_excess keeps Fs >= Fc)
JOINT_ORDER = ("sigma0", "sigma1", "sigma2", "Fc", "Fs_excess", "vs")


class JointResidual:
    """The joint residual: the windows' simulation error and the map's, each over its own RMS [-].

    Parameters
    ----------
    windows : the coherent windows (from their estimated start states)
    points : the map's points
    mass : moving mass [kg]; nsub : fixed substeps per sample
    start : the windows' fit (its residual RMS weights the windows); static : the map (its RMS, the map's)
    say : progress, one line per 20 evaluations
    """

    def __init__(self, windows: Sequence[Window], final_map: FinalMap, mass: float, nsub: int, start: LuGre,
                 say: Callable[[str], None]) -> None:
        static = final_map.static
        self.windows, self.points = list(windows), static.points
        self.dynamic = window_residual(self.windows, mass, POSITION_SCALE, nsub)
        self.rms_windows = max(float(np.sqrt(np.mean(self.dynamic(start) ** 2))), 1e-12)
        self.rms_map = max(float(np.sqrt(np.mean(static.residual(static.values) ** 2))), 1e-9)
        self.evaluations, self._say = 0, say

    def __call__(self, values: dict[str, float]) -> np.ndarray:
        self.evaluations += 1
        if self.evaluations % 20 == 0:
            self._say(f"friction: joint fit, {self.evaluations} evaluations")
        lugre = lugre_of(values)
        sv = {"Fc": lugre.Fc, "Fs": lugre.Fs, "vs": lugre.vs, "sigma2": lugre.sigma2}
        return np.concatenate([self.dynamic(lugre) / self.rms_windows,
                               static_residual(self.points, sv) / self.rms_map])


@dataclass(frozen=True)
class JointFit:
    """Stage 5's result.

    Attributes
    ----------
    fit : FitResult
        The last joint least-squares fit (the one with sigma0, sigma1 held where the ring-downs gave them).
    lugre : LuGre
        The identified parameters.
    first : LuGre
        The joint fit before any ring-down.
    windows : list of Window
        The coherent windows the joint fit used; ``dropped`` how many were left out.
    residual : JointResidual
    floors : dict
        Typical magnitudes, the floors of the covariance's finite-difference steps.
    nsub : int
        Fixed substeps per sample.
    ringdown : RingdownFit or None
        The ring-down fit, where sigma1 (and sigma0) came from it.
    ringdown_tried : bool
        Whether the data held enough excited windows for a ring-down fit.
    """

    fit: FitResult
    lugre: LuGre
    first: LuGre
    windows: list[Window]
    dropped: int
    residual: JointResidual
    floors: dict[str, float]
    nsub: int
    ringdown: RingdownFit | None = None
    ringdown_tried: bool = False


def _least_squares(residual: JointResidual, start: LuGre, floors: dict[str, float], fixed: tuple[str, ...] = ()
                   ) -> FitResult:
    return fit_least_squares(residual, joint_parameters(start), fixed=fixed, expressions={"Fs": "Fc + Fs_excess"},
                             x_scale="jac", diff_step=1e-4, ftol=1e-7, xtol=1e-7, scales=floors,
                             resolve_rtol=SIMULATION_RTOL)


def fit_joint(window_fit: WindowFit, final_map: FinalMap, mass: float, dt: float, vs_from_windows: bool,
              say: Callable[[str], None]) -> JointFit:
    """Stage 5: all six jointly on the coherent windows and the map.

    Parameters
    ----------
    window_fit : stage 3; final_map : stage 4
    mass : moving mass [kg]; dt : sample period [s]
    vs_from_windows : start from the windows' vs (else the map's)
    say : progress

    Returns
    -------
    JointFit : started from the windows' sigma0, sigma1 and Fs (break-aways, which the start states were
        estimated with) and the map's sigma2, Fc
    """
    dyn, static = window_fit.lugre, final_map.static
    nsub = fixed_substeps(dyn, mass, dt)
    windows, dropped = coherent(window_fit.windows, dyn, mass, nsub)
    residual = JointResidual(windows, final_map, mass, nsub, dyn, say)
    init = LuGre(dyn.sigma0, dyn.sigma1, static.values["sigma2"], static.values["Fc"],
                 max(dyn.Fs, static.values["Fc"]), dyn.vs if vs_from_windows else static.values["vs"])
    # typical magnitudes, the floors of the covariance's finite-difference steps (sigma1 and Fs - Fc may
    # end on 0): the bristle's critical damping sqrt(sigma0 M), a viscous force of Fc at 1 m/s
    floors = {"sigma0": init.sigma0, "sigma1": math.sqrt(init.sigma0 * mass), "sigma2": init.Fc / 1.0,
              "Fc": init.Fc, "Fs_excess": init.Fc, "vs": init.vs}
    joint = _least_squares(residual, init, floors)
    final = lugre_of(joint.values())
    return JointFit(joint, final, final, windows, dropped, residual, floors, nsub)


def fit_ringdowns(joint: JointFit, window_fit: WindowFit, mass: float, say: Callable[[str], None]) -> JointFit:
    """sigma1, and sigma0 where the samples resolve the ring, from presliding ring-downs on stiff bristles.

    Parameters
    ----------
    joint : stage 5; window_fit : stage 3 (all windows, from their estimated start states)
    mass : moving mass [kg]; say : progress

    Returns
    -------
    JointFit : ``joint`` where the bristles are not stiff (sigma2/sigma0 >= SIGMA1_SAMPLES samples) or
        the data hold too few ring-downs; else with the ring-downs' sigma1 and, where the ring's period
        spans RINGDOWN_MIN_SAMPLES samples, their sigma0 too and the other four refitted
    """
    final, dt = joint.lugre, joint.windows[0].dt
    if final.sigma2 / final.sigma0 >= SIGMA1_SAMPLES * dt:
        return joint
    # the joint sigma1 rests on slips' break-away timing; presliding ring-downs (position steps below
    # break-away) carry it
    ringdown = fit_ringdown(window_fit.windows, final, mass, joint.nsub)
    if ringdown is None:
        return joint
    say(f"friction: sigma0 {ringdown.sigma0:.4g} N/m, sigma1 {ringdown.sigma1:.4g} N s/m from "
        f"{len(ringdown.windows)} presliding ring-down windows (joint fit {final.sigma0:.4g}, {final.sigma1:.4g})")
    fit = joint.fit
    if ringdown_period(ringdown.sigma0, mass) >= RINGDOWN_MIN_SAMPLES * dt:
        held = dataclasses.replace(final, sigma0=ringdown.sigma0, sigma1=ringdown.sigma1)
        fit = _least_squares(joint.residual, held, joint.floors, fixed=("sigma0", "sigma1"))
        final = lugre_of(fit.values())
    else:
        # the joint sigma0 stands and sigma1 is refitted with it (the joint sigma0's quarter period may
        # pick fewer windows: then no ring-down at all)
        ringdown = fit_ringdown(ringdown.windows, final, mass, joint.nsub, vary_sigma0=False)
        final = final if ringdown is None else dataclasses.replace(final, sigma1=ringdown.sigma1)
    return dataclasses.replace(joint, fit=fit, lugre=final, ringdown=ringdown, ringdown_tried=True)


def joint_jacobian(joint: JointFit) -> Jacobian:
    """The Jacobian of the joint residual at the identified parameters, in JOINT_ORDER: the joint fit's
    own where it varied all six (same residual, point and steps), else computed (resolved, within the
    parameters' bounds)."""
    fit = joint.fit
    if fit.names == JOINT_ORDER and fit.jacobian is not None:
        return fit.jacobian
    x = np.array([fit.values()[n] for n in JOINT_ORDER])
    bounds = {p.name: p.bounds for p in joint_parameters(joint.lugre)}
    return jacobian(lambda xv: joint.residual(dict(zip(JOINT_ORDER, xv))), x,
                    np.array([joint.floors[n] for n in JOINT_ORDER]),
                    lower=np.array([bounds[n].lower for n in JOINT_ORDER]),
                    upper=np.array([bounds[n].upper for n in JOINT_ORDER]))


def error_sources(joint: JointFit, window_fit: WindowFit, final_map: FinalMap, asymmetric: bool
                  ) -> tuple[ErrorSources, dict[str, float]]:
    """What the uncertainty policy builds the covariance from (:class:`.uncertainty_policy.ErrorSources`).

    Parameters
    ----------
    joint : stages 5 and the ring-downs; window_fit : stage 3; final_map : stage 4
    asymmetric : the map was fitted without offsets (its jackknife refits too)

    Returns
    -------
    (ErrorSources, dict) : the evidence, and the map's delete-one-log jackknife stderr (also recorded)
    """
    static, windows = final_map.static, joint.windows
    jac = joint_jacobian(joint)
    r = jac.residual
    x = np.array([joint.fit.values()[n] for n in JOINT_ORDER])
    jack = map_jackknife(static.points, static.offset_mode if not asymmetric else False)
    ringdown = joint.ringdown
    stiff = joint.lugre.sigma2 / joint.lugre.sigma0 < SIGMA1_SAMPLES * windows[0].dt and ringdown is None
    sources = ErrorSources(
        jacobian=jac.matrix, residual=r, x=x,
        clusters=log_clusters([(w.log, w.y.size) for w in windows], list(static.points["log"]), len(r)),
        fine=unit_clusters([w.y.size for w in windows], len(r)),
        map_stderr=map_stderr(static), map_values=dict(static.values), map_jackknife=jack,
        window_stderr=window_fit.stderr, window_vs=window_fit.lugre.vs,
        ringdown_stderr=dict(ringdown.stderr) if ringdown is not None else {},
        breakaway_peaks=tuple(abs(s.friction_mean) for s in final_map.segments if s.kind == "break-away"),
        stiff_bristles=stiff)
    return sources, jack
