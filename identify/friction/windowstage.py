"""The simulation-error window stage of ``identify friction`` (stage 3 of :mod:`.pipeline`).

sigma0, sigma1 and Fs (Fc, sigma2 of the map held; vs too where the map's profile likelihood leaves it
free and the slow runs stick-slip) by simulation error on the slow windows (reversals, sticks, slips,
presliding swings), every window's start velocity and friction estimated with the measured ones as a
prior (errors in variables, :mod:`.startstate`): a coarse sigma0 grid first (the cost is far from
quadratic across decades of stiffness), then fit-and-reselect of the coherent windows from two sigma1
starts (:mod:`.windowfit`), the smallest trimmed cost kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np

from servopneu.plant import LuGre
from servopneu.plant.errors import InputError

from ..executor import map_tasks, open_executor
from .dynamic import MAX_WINDOWS_PER_LOG, Window, find_windows, fixed_substeps, takes_part, window_error
from .mapstage import FirstMap
from .startstate import WindowBatch, profiled_stderr, with_starts
from .windowfit import DYNAMIC_ROUNDS, SIGMA1_STARTS, DynamicOutcome, DynamicTask, run_dynamic_task

#: a log moving less than the pipeline's MIN_MOTION joins the windows if it clears its noise
#: (dynamic.takes_part) and its friction stays below this multiple of the map's Fs (else the piston was clamped)
PRESLIDING_FORCE = 1.2
#: sigma0 grid [N/m] of the start (seals to soft bristles)
SIGMA0_GRID = tuple(float(x) for x in np.geomspace(1e3, 3e5, 11))


@dataclass(frozen=True)
class Candidates:
    """The simulation windows of stage 3 and how they are fitted.

    Attributes
    ----------
    windows : list of Window
        Every candidate window (measured start states).
    vs_from_windows : bool
        Whether the windows fit vs too: the map does not bound it and the slow runs stick-slip.
    v_slow : float
        The speed [m/s] below which motion makes windows.
    """

    windows: list[Window]
    vs_from_windows: bool
    v_slow: float


@dataclass(frozen=True)
class WindowFit:
    """Stage 3's result.

    Attributes
    ----------
    lugre : LuGre
        sigma0, sigma1, Fs (and vs where the windows fitted it) of the windows; the rest the map's.
    windows : list of Window
        Every candidate window, starting from its estimated start state.
    stderr : dict
        Cluster-robust stderr (clusters = logs) of sigma0, sigma1 (and vs) with the start states profiled out.
    """

    lugre: LuGre
    windows: list[Window]
    stderr: dict[str, float]


def select_windows(first: FirstMap, moving: Sequence[bool], max_windows: int) -> Candidates:
    """The candidate windows of stage 3.

    Parameters
    ----------
    first : stage 2 (signals with offsets removed, segments, map)
    moving : per log, whether it moves; max_windows : at most this many windows in all

    Returns
    -------
    Candidates : presliding logs join where they clear their noise and their friction stays below the
        break-away level (a clamped piston's "friction" is the clamp's force)

    Raises
    ------
    InputError : no reversal, stick or slow-motion window
    """
    static, signals = first.static, first.signals
    # where the map cannot bound vs (no steady speed near or below it) and the slow runs stick-slip, their
    # slips fit it too. Without stick-slip the windows (presliding sticks, reversals) do not locate vs: on a
    # sticky truth logged from 1.5 vs up they put it at 4.6 vs with a stderr of 13 %
    vs_from_windows = not static.vs_determined and any(s.kind == "break-away" and s.used for s in first.segments)
    v_slow = max(2.0 * static.values["vs"], 2e-3)
    in_windows = [m or (takes_part(sig.y) and float(np.quantile(np.abs(sig.friction), 0.99))
                        < PRESLIDING_FORCE * static.values["Fs"]) for m, sig in zip(moving, signals)]
    per_log = max(4, min(MAX_WINDOWS_PER_LOG, max_windows // max(1, sum(in_windows))))
    windows: list[Window] = []
    for sig, takes in zip(signals, in_windows):
        if takes:
            windows += find_windows(sig, v_slow=v_slow, max_windows=per_log)
    if len(windows) > max_windows:
        pick = np.unique(np.linspace(0, len(windows) - 1, max_windows).round().astype(int))
        windows = [windows[k] for k in pick]
    if not windows:
        raise InputError("logs: no reversal, stick or slow-motion window for the dynamic parameters sigma0, sigma1: "
                         "record motion runs that reverse or stop (or presliding runs)")
    return Candidates(windows, vs_from_windows, v_slow)


def sigma0_start(windows: Sequence[Window], static: dict[str, float], mass: float, dt: float) -> LuGre:
    """The start of the window fit: the best of the SIGMA0_GRID by trimmed cost.

    Parameters
    ----------
    windows : the candidate windows; static : the map's Fc, Fs, vs, sigma2 (held)
    mass : moving mass [kg]; dt : sample period [s]

    Returns
    -------
    LuGre : the grid's best sigma0, sigma1 = sqrt(sigma0 M) (critical damping), the map's others
    """
    best = None
    for s0 in SIGMA0_GRID:
        trial = LuGre(s0, math.sqrt(s0 * mass), static["sigma2"], static["Fc"], static["Fs"], static["vs"])
        ns = fixed_substeps(trial, mass, dt, 1.0)
        rms = np.sort([float(np.mean(window_error(w, trial, mass, ns) ** 2)) for w in windows])
        cost = float(np.mean(rms[: max(1, (2 * rms.size) // 3)]))   # trimmed: chaotic windows do not decide
        if best is None or cost < best[0]:
            best = (cost, trial)
    assert best is not None
    return best[1]


def fit_start_states(candidates: Candidates, start: LuGre, mass: float, dt: float, jobs: int | None,
                     executor: str | Executor | None, say: Callable[[str], None]) -> DynamicOutcome:
    """The window fit with every window's start state estimated, from SIGMA1_STARTS.

    sigma1 is weakly determined and its cost has local minima: as in FAST-LTS (Rousseeuw & Van Driessen
    2006) the fit runs from several sigma1 and keeps the fit whose first pass over all windows has the
    smallest trimmed cost, a criterion that does not depend on a selection.

    Parameters
    ----------
    candidates : the windows (:func:`select_windows`); start : :func:`sigma0_start`
    mass : moving mass [kg]; dt : sample period [s]
    jobs, executor : where the sigma1 starts run (:func:`servopneu.identify.executor.open_executor`)
    say : progress, one line each

    Returns
    -------
    DynamicOutcome : the kept fit (its estimate, start states, kept windows)
    """
    windows = candidates.windows
    with open_executor(jobs, executor) as pool:
        say(f"friction: {len(SIGMA1_STARTS)} sigma1 starts, start states of {len(windows)} windows estimated")
        starts = [DynamicTask(tuple(windows), dataclasses.replace(start, sigma1=f * math.sqrt(start.sigma0 * mass)),
                              mass, dt, DYNAMIC_ROUNDS, vary_vs=candidates.vs_from_windows)
                  for f in SIGMA1_STARTS]
        found = map_tasks(run_dynamic_task, starts, pool,
                          lambda done, total: say(f"friction: sigma1 start {done} of {total} fitted"))
    outcome = min(found, key=lambda fit: fit.trimmed)
    dyn = outcome.lugre
    say(f"friction: sigma0 {dyn.sigma0:.4g} N/m, sigma1 {dyn.sigma1:.4g} N s/m, vs {1e3 * dyn.vs:.3g} mm/s on "
        f"{int(outcome.kept.sum())} windows ({int((~outcome.kept).sum())} chaotic ones left out)")
    return outcome


def window_fit(candidates: Candidates, outcome: DynamicOutcome, mass: float, dt: float) -> WindowFit:
    """Stage 3's estimate, its stderr and the windows from their estimated start states.

    Parameters
    ----------
    candidates : the windows; outcome : :func:`fit_start_states`
    mass : moving mass [kg]; dt : sample period [s]

    Returns
    -------
    WindowFit : the stderr with the start states profiled out, clusters = logs (a delete-one-log jackknife
        of the fit would cost one fit per log: ~10 s each)
    """
    dyn = outcome.lugre
    kept_windows = [w for w, k in zip(candidates.windows, outcome.kept) if k]
    stderr = profiled_stderr(WindowBatch.of(kept_windows), dyn, mass, fixed_substeps(dyn, mass, dt),
                             outcome.starts[outcome.kept], [w.log for w in kept_windows],
                             vary_vs=candidates.vs_from_windows)
    stderr.pop("Fs", None)
    return WindowFit(dyn, with_starts(candidates.windows, outcome.starts), stderr)
