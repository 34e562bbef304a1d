"""The simulation-error fit of sigma0, sigma1, Fs (Fc, vs, sigma2 held; every window's start state
estimated: :mod:`.startstate`): robust window selection and several starts (used by :mod:`.pipeline`,
stage 3). The starts are independent fits: they run as :class:`DynamicTask` on any executor
(:mod:`servopneu.identify.executor`), with the same results as in this process."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from servopneu.plant import Bounds, LuGre, Parameter

from .dynamic import Window, fixed_substeps, window_error
from .startstate import WindowBatch, batch_window_cost, fit_with_starts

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


#: a window whose error RMS exceeds this multiple of the median window's is chaotic (see coherent)
CHAOTIC = 4.0
#: at most this many fit-and-reselect rounds of the dynamic fit (the first on all windows)
DYNAMIC_ROUNDS = 3
#: starting sigma1 of the dynamic fit, a decade apart, in units of the critical-damping scale sqrt(sigma0 M)
SIGMA1_STARTS = (0.1, 1.0)


def coherent(windows: Sequence[Window], lugre: LuGre, mass: float, nsub: int) -> tuple[list[Window], int]:
    """The windows whose simulation follows the data, and how many were left out.

    Near break-away the friction peak is flat in time while the force rises slowly, so a tiny force
    or start-state error moves the simulated slip by many milliseconds and the position error by
    millimetres: such windows carry timing, not parameter information, and would dominate a least-
    squares cost. A window whose error RMS exceeds CHAOTIC times the median (at the current
    estimate) is left out; at most a third of them.
    """
    rms = np.array([float(np.sqrt(np.mean(window_error(w, lugre, mass, nsub) ** 2))) for w in windows])
    keep = _coherent_mask(rms ** 2)
    return [w for w, k in zip(windows, keep) if k], int((~keep).sum())


def _coherent_mask(mse: np.ndarray) -> np.ndarray:
    mse = np.where(np.isfinite(mse), mse, np.inf)
    limit = max(CHAOTIC ** 2 * float(np.median(mse)), float(np.quantile(mse, 2 / 3)))
    return mse <= limit


@dataclass(frozen=True)
class DynamicOutcome:
    """A dynamic fit: the estimate (map held), the start state of every window it was given (W, 2, in
    prior standard deviations; see :mod:`.startstate`), which windows it kept, the trimmed mean cost
    per sample of its first pass over all windows [-] (comparable between starts), and iterations."""

    lugre: LuGre
    starts: np.ndarray
    kept: np.ndarray
    trimmed: float
    iterations: int


def fit_dynamic(windows: Sequence[Window], start: LuGre, mass: float, dt: float, rounds: int,
                evaluate: Callable[[], None], say: Progress, *, starts: np.ndarray | None = None,
                max_iterations: int = 60, vary_vs: bool = False) -> DynamicOutcome:
    """sigma0, sigma1, Fs by simulation error with every window's start state estimated
    (:func:`~.startstate.fit_with_starts`, Fc, vs, sigma2 held), on the coherent windows: each round
    first gives every window its best start state at the current estimate, leaves out the chaotic ones
    (per-sample cost above CHAOTIC^2 times the median, at most a third: a window whose simulated slip
    is milliseconds off costs thousands of times the others and would stall the fit) and refits on
    the rest, until the selection holds or ``rounds`` fits were made. ``vary_vs``: vs is fitted too
    (where the map leaves it free: the slips' velocity profiles carry the Stribeck drop)."""
    nsub = fixed_substeps(start, mass, dt)
    batch_all = WindowBatch.of(windows)
    count = {"n": 0}

    def progress(lugre: LuGre, cost: float) -> None:
        evaluate()
        count["n"] += 1
        if count["n"] % 10 == 0:
            say(f"friction: simulation-error fit, iteration {count['n']}: sigma0 {lugre.sigma0:.4g} N/m, "
                f"sigma1 {lugre.sigma1:.4g} N s/m")

    estimate = start
    all_starts = None if starts is None else np.array(starts, dtype=float)
    kept = np.zeros(len(windows), dtype=bool)
    iterations = 0
    last = math.inf
    for _ in range(max(1, rounds)):
        everyone = fit_with_starts(batch_all, estimate, mass, nsub, starts=all_starts, fit_parameters=False,
                                   max_iterations=max_iterations, search=True)
        searched = float(everyone.window_cost.sum())
        all_starts = everyone.starts
        mask = _coherent_mask(everyone.window_cost / batch_all.sizes)
        if np.array_equal(mask, kept) and searched >= last * (1 - 1e-3):
            break   # same windows, and the search found no better starts than the last fit ended with
        kept = mask
        batch = WindowBatch.of([w for w, k in zip(windows, kept) if k])
        fit = fit_with_starts(batch, estimate, mass, nsub, starts=all_starts[kept], free_rounds=0,
                              max_iterations=max_iterations, on_iteration=progress,
                              vary=(True, True, True, vary_vs))
        estimate = fit.lugre
        all_starts[kept] = fit.starts
        iterations += fit.iterations
        last = float(batch_window_cost(batch_all, estimate, mass, nsub, all_starts).sum())
    per_sample = batch_window_cost(batch_all, estimate, mass, nsub, all_starts) / batch_all.sizes
    trimmed = float(np.mean(np.sort(per_sample)[: max(1, (2 * per_sample.size) // 3)]))
    say(f"friction: sigma0 {estimate.sigma0:.4g} N/m, sigma1 {estimate.sigma1:.4g} N s/m, Fs {estimate.Fs:.4g} N on "
        f"{int(kept.sum())} windows with their start states estimated ({int((~kept).sum())} chaotic ones left out)")
    return DynamicOutcome(estimate, all_starts, kept, trimmed, iterations)


@dataclass(frozen=True)
class DynamicTask:
    """One dynamic fit to run on an executor (a sigma1 start): the windows, the
    start, the mass [kg], the sample time [s], the number of fit-and-reselect rounds, warm start
    states (W, 2) or None, the iteration cap, and whether vs is fitted too."""

    windows: tuple[Window, ...]
    start: LuGre
    mass: float
    dt: float
    rounds: int
    starts: np.ndarray | None = None
    max_iterations: int = 60
    vary_vs: bool = False


def _no_count() -> None:
    return None


def run_dynamic_task(task: DynamicTask) -> DynamicOutcome:
    """:func:`fit_dynamic` for ``task`` (a module-level function: it is pickled to workers).

    Parameters
    ----------
    task : DynamicTask

    Returns
    -------
    DynamicOutcome
        The fitted parameters (sigma0, sigma1 fitted; the map held) and start states.
    """
    return fit_dynamic(task.windows, task.start, task.mass, task.dt, task.rounds, _no_count, _quiet,
                       starts=task.starts, max_iterations=task.max_iterations, vary_vs=task.vary_vs)
