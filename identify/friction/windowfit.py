"""The simulation-error fit of sigma0, sigma1 (map held): robust window selection, several starts,
and the delete-one-log jackknife of its estimates (used by :mod:`.pipeline`, stage 3). The starts and
the jackknife refits are independent fits: they run as :class:`DynamicTask` on any executor
(:mod:`servopneu.identify.executor`), with the same results as in this process."""

from __future__ import annotations

import math
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from servopneu.plant import Bounds, LuGre, Parameter

from ..executor import SerialExecutor, map_tasks
from ..fitting import fit_least_squares
from .dynamic import Window, fixed_substeps, window_error, window_residual

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def joint_parameters(lugre: LuGre) -> list[Parameter]:
    inf = math.inf
    return [Parameter("sigma0", lugre.sigma0, "N/m", bounds=Bounds(1.0, 1e9)),
            Parameter("sigma1", max(lugre.sigma1, 1e-3), "N s/m", bounds=Bounds(0.0, 1e7)),
            Parameter("sigma2", lugre.sigma2, "N s/m", bounds=Bounds(0.0, inf)),
            Parameter("Fc", max(lugre.Fc, 1e-6), "N", bounds=Bounds(1e-6, inf)),
            Parameter("Fs_excess", max(lugre.Fs - lugre.Fc, 1e-6), "N", bounds=Bounds(0.0, inf)),
            Parameter("vs", lugre.vs, "m/s", bounds=Bounds(1e-5, 10.0)),
            Parameter("Fs", lugre.Fs, "N", bounds=Bounds(0.0, inf))]


def lugre_of(values: dict[str, float]) -> LuGre:
    Fs = values["Fc"] + values["Fs_excess"] if "Fs_excess" in values else values["Fs"]
    return LuGre(values["sigma0"], values["sigma1"], values["sigma2"], values["Fc"], max(Fs, values["Fc"]),
                 values["vs"])


#: a window whose error RMS exceeds this multiple of the median window's is chaotic (see _coherent)
CHAOTIC = 4.0
#: at most this many fit-and-reselect rounds of the dynamic fit, and per jackknife refit
DYNAMIC_ROUNDS = 6
#: rounds per start before the starts are compared (the best one then runs to DYNAMIC_ROUNDS)
START_ROUNDS = 2
JACKKNIFE_ROUNDS = 1
#: starting sigma1 of the dynamic fit, a decade apart, in units of the critical-damping scale sqrt(sigma0 M)
SIGMA1_STARTS = (0.1, 1.0)


def coherent(windows: Sequence[Window], lugre: LuGre, mass: float, nsub: int) -> tuple[list[Window], int]:
    """The windows whose simulation follows the data, and how many were left out.

    Near break-away the friction peak is flat in time while the force rises slowly, so a tiny force
    or start-state error moves the simulated slip by many milliseconds and the position error by
    millimetres: such windows carry timing, not parameter information, and would dominate a least-
    squares cost. A window whose error RMS exceeds CHAOTIC times the median (at the current
    estimate) is left out; at most a third of them. The selection depends on the estimate, so
    :func:`fit_dynamic` iterates it to a fixed point and the jackknife repeats it per left-out log.
    """
    rms = np.array([float(np.sqrt(np.mean(window_error(w, lugre, mass, nsub) ** 2))) for w in windows])
    rms = np.where(np.isfinite(rms), rms, np.inf)
    limit = max(CHAOTIC * float(np.median(rms)), float(np.quantile(rms, 2 / 3)))
    keep = [w for w, r in zip(windows, rms) if r <= limit]
    return keep, len(windows) - len(keep)


def trimmed_cost(windows: Sequence[Window], lugre: LuGre, mass: float, nsub: int) -> float:
    """Mean squared simulation error [m^2] of the best two thirds of the windows (least trimmed squares)."""
    mse = np.sort([float(np.mean(window_error(w, lugre, mass, nsub) ** 2)) for w in windows])
    mse = np.where(np.isfinite(mse), mse, np.inf)
    return float(np.mean(mse[: max(1, (2 * mse.size) // 3)]))


def fit_dynamic(all_windows: Sequence[Window], start: LuGre, mass: float, dt: float, rounds: int,
                 evaluate: Callable[[], None], say: Progress) -> tuple[LuGre, list[Window], int]:
    """sigma0, sigma1 by simulation error (map held), re-selecting the coherent windows at each new
    estimate until the selection holds or ``rounds`` fits were made; (estimate, windows, left out)."""
    selected: list[int] = []
    windows, dropped = list(all_windows), 0
    for _ in range(rounds):
        nsub = fixed_substeps(start, mass, dt)
        windows, dropped = coherent(all_windows, start, mass, nsub)
        ids = [id(w) for w in windows]
        if ids == selected:
            break
        selected = ids
        dyn_res = window_residual(windows, mass, 2e-5, nsub)

        def residual(values: dict[str, float], dyn_res=dyn_res) -> np.ndarray:
            evaluate()
            return dyn_res(lugre_of(values))

        fit = fit_least_squares(residual, joint_parameters(start), fixed=("sigma2", "Fc", "Fs_excess", "vs"),
                                expressions={"Fs": "Fc + Fs_excess"}, x_scale="jac", diff_step=1e-4,
                                ftol=1e-4, xtol=1e-4)
        start = lugre_of(fit.values())
        say(f"friction: sigma0 {start.sigma0:.4g} N/m, sigma1 {start.sigma1:.4g} N s/m on {len(windows)} windows "
            f"({dropped} chaotic ones left out)")
    return start, windows, dropped


@dataclass(frozen=True)
class DynamicTask:
    """One dynamic fit to run on an executor (a sigma1 start, a jackknife refit): the windows, the
    start, the mass [kg], the sample time [s] and the number of fit-and-reselect rounds."""

    windows: tuple[Window, ...]
    start: LuGre
    mass: float
    dt: float
    rounds: int


def _no_count() -> None:
    return None


def run_dynamic_task(task: DynamicTask) -> LuGre:
    """The estimate of :func:`fit_dynamic` for ``task`` (a module-level function: it is pickled to workers).

    Parameters
    ----------
    task : DynamicTask

    Returns
    -------
    LuGre
        The fitted parameters (sigma0, sigma1 fitted; the map held).
    """
    return fit_dynamic(task.windows, task.start, task.mass, task.dt, task.rounds, _no_count, _quiet)[0]


def jackknife(all_windows: Sequence[Window], dyn: LuGre, mass: float, dt: float,
               executor: Executor | None = None) -> dict[str, float]:
    """Delete-one-log jackknife stderr [N/m, N s/m] of sigma0 and sigma1: the dynamic fit (window
    selection included) repeated with each log's windows left out, from the full-data estimate.

    The cluster-robust covariance linearises at one window selection; sigma1 rests on a few
    windows whose inclusion flips with the estimate, which only a refit shows (Efron & Stein 1981).
    """
    logs = list(dict.fromkeys(w.log for w in all_windows))
    if len(logs) < 3:
        return {}
    tasks = [DynamicTask(tuple(w for w in all_windows if w.log != log), dyn, mass, dt, JACKKNIFE_ROUNDS)
             for log in logs]
    fits = map_tasks(run_dynamic_task, tasks, executor if executor is not None else SerialExecutor())
    est = np.array([(lugre.sigma0, lugre.sigma1) for lugre in fits])
    g = len(logs)
    var = (g - 1) / g * np.sum((est - est.mean(axis=0)) ** 2, axis=0)
    return {"sigma0": float(math.sqrt(var[0])), "sigma1": float(math.sqrt(var[1]))}
