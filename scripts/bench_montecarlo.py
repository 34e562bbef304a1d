"""Benchmark: a 32-run Monte Carlo validation (``validate_bundle(..., monte_carlo=32)``) on one and
two local processes.

The workload: one 16 s paper-polynomial tracking log of the paper rig (8 s with ``--quick``), the
paper's bundle with a friction fit record (1 % stderr on each LuGre parameter, diagonal
covariance), 32 closed-loop replays of drawn plants. Run ``python scripts/bench_montecarlo.py``.

montecarlo_runs_per_s_1proc            runs per second in this process (``--jobs 1``)
montecarlo_runs_per_s_2proc            on 2 local processes, the pool already started (warm workers)
montecarlo_runs_per_s_2proc_startup    the same with the pool's start-up and shutdown included
montecarlo_speedup_2proc               2proc / 1proc, start-up excluded (target >= 1.6)
montecarlo_speedup_2proc_startup       the same, start-up included

The Monte Carlo part is timed from its first submitted run to the end of ``validate_bundle``
(the ordinary per-log validation before it is not part of the figure); with start-up included it
is the whole call less a plain validation of the same log.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np

from servopneu.plant import Bundle, FitRecord

RUNS = 32


class TimedExecutor(Executor):
    """Delegates to ``inner``; remembers when the first task was submitted."""

    def __init__(self, inner: Executor) -> None:
        self.inner = inner
        self.first: float | None = None

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        if self.first is None:
            self.first = time.perf_counter()
        return self.inner.submit(fn, *args, **kwargs)


def bench_bundle() -> Bundle:
    """The paper's bundle with a friction record: 1 % stderr on each parameter, no correlation."""
    paper = Bundle.paper()
    fr = paper.friction
    names = list(fr.names)
    se = {n: 0.01 * getattr(fr, n) for n in names}
    parameters = {n: {"value": getattr(fr, n), "stderr": se[n], "unit": ""} for n in names}
    record = FitRecord("benchmark: 1 % stderr", {}, parameters,
                       {"parameters": names, "matrix": np.diag([se[n] ** 2 for n in names]).tolist()},
                       {"points": 1, "residual_rms": 0.0, "residual_unit": "N"})
    return paper.replace(friction=type(fr)(**{n: getattr(fr, n) for n in names}, fit=record.to_dict()))


def _mc_seconds(validate: Callable[..., Any], inner: Executor, **kwargs: Any) -> float:
    timed = TimedExecutor(inner)
    validate(executor=timed, **kwargs)
    assert timed.first is not None
    return time.perf_counter() - timed.first


def bench_montecarlo(quick: bool = False) -> list[tuple[str, float]]:
    """Time the 32-run Monte Carlo on 1 and 2 processes.

    Parameters
    ----------
    quick : bool
        An 8 s log instead of 16 s, one repetition instead of the best of 3.

    Returns
    -------
    list of (name, value)
        The figures of the module docstring.
    """
    from servopneu.datasets import tracking_runs
    from servopneu.datasets.logformat import write_log
    from servopneu.identify.executor import SerialExecutor, open_executor
    from servopneu.identify.validate import validate_bundle

    bundle = bench_bundle()
    repeat = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        run = tracking_runs("paper", references=("paper-polynomial",), compensation=(True,),
                            duration=8.0 if quick else 16.0)[0]
        log = write_log(Path(tmp) / f"{run.name}.mcap", run.frame, bundle.rig, run.experiment)

        def validate(**kwargs: Any) -> Any:
            return validate_bundle([log], bundle, **kwargs)

        validate(monte_carlo=2)   # warm-up: imports, compiled kernels, caches
        # serial and parallel interleaved, best of each: a machine shared with other work loads both alike
        serial, warm = math.inf, math.inf
        with open_executor(jobs=2) as pool:
            validate(monte_carlo=8, executor=pool)      # start the workers and load their kernels
            for _ in range(repeat):
                serial = min(serial, _mc_seconds(validate, SerialExecutor(), monte_carlo=RUNS))
                warm = min(warm, _mc_seconds(validate, pool, monte_carlo=RUNS))
        base, whole = math.inf, math.inf
        for _ in range(repeat):
            base = min(base, _timed(lambda: validate()))
            whole = min(whole, _timed(lambda: validate(monte_carlo=RUNS, jobs=2)))
        with_startup = whole - base
    one, two, two_startup = RUNS / serial, RUNS / warm, RUNS / with_startup
    return [("montecarlo_runs_per_s_1proc", one), ("montecarlo_runs_per_s_2proc", two),
            ("montecarlo_runs_per_s_2proc_startup", two_startup), ("montecarlo_speedup_2proc", two / one),
            ("montecarlo_speedup_2proc_startup", two_startup / one)]


def _timed(fn: Callable[[], Any]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="an 8 s log, one repetition")
    args = parser.parse_args(argv)
    for key, value in bench_montecarlo(args.quick):
        print(f"{key}: {value:.4g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
