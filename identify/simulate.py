"""``identify simulate``: write a synthetic data set and say what its runs achieved.

The data set comes from ``servopneu.datasets`` (synthetic rig with a known truth, the
experiments a lab runs, MCAP logs like a recorder's). The summary reads the tracking logs
back through the same reader users point at their own logs, so it exercises the whole
log path: simulate -> write MCAP -> read -> metrics.

:func:`simulate_dataset` does the work and returns data; :func:`format_simulation` turns it
into the command's lines.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .logs.reader import read_log
from .metrics import tracking_errors

if TYPE_CHECKING:  # the data-set generator is heavy: imported when a data set is made
    from servopneu.datasets import DatasetManifest


@dataclass(frozen=True)
class TrackingResult:
    """How well one tracking log's run tracked: over the log's second half, with the logged y.

    ``rms`` and ``max_abs`` of y - y_ref [m]; ``friction_compensation``: as the experiment
    records it (None: not recorded)."""

    path: Path
    rms: float
    max_abs: float
    friction_compensation: bool | None


@dataclass(frozen=True)
class Simulation:
    """A written data set (``manifest``) and the :class:`TrackingResult` of its tracking logs."""

    manifest: DatasetManifest
    tracking: tuple[TrackingResult, ...]


def _experiment_beside(path: Path) -> dict:
    """A ROS 2 data set keeps each run's experiment description in ``<run>.experiment.json``."""
    beside = path.with_suffix(".experiment.json")
    try:
        return json.loads(beside.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def tracking_results(paths: Sequence[Path], rig_files: Sequence[Path | None]) -> list[TrackingResult]:
    """Tracking error of each log that has ``y_ref``, over its second half.

    Parameters
    ----------
    paths : MCAP logs.
    rig_files : the rig file of each log (None: the log carries the workbench layout).

    Returns
    -------
    list of TrackingResult
        One per log that has a ``y_ref`` signal, in the order given.

    Raises
    ------
    LogError, RigFileError
        A log or rig file cannot be read.
    """
    results = []
    for path, rig in zip(paths, rig_files):
        frame = read_log(path, rig)
        if "y_ref" not in frame:
            continue
        t = frame["t"].to_numpy()
        # the log's second half: past the first cycle's transient
        errors = tracking_errors(t, frame["y"].to_numpy(), frame["y_ref"].to_numpy(),
                                 window=(t[0] + 0.5 * (t[-1] - t[0]), t[-1]), closed="both")
        experiment = frame.attrs.get("experiment") or _experiment_beside(Path(path))
        comp = (experiment.get("controller") or {}).get("friction_compensation")
        results.append(TrackingResult(Path(path), errors.rms, errors.max_abs, comp))
    return results


def simulate_dataset(synthetic_rig: str, out: str | os.PathLike[str], experiments: str | Sequence[str], *,
                     seed: int = 0, fmt: str = "workbench", quick: bool = True,
                     progress: Callable[[str], None] | None = None) -> Simulation:
    """Write a synthetic data set and read its tracking logs back.

    Parameters
    ----------
    synthetic_rig : name of a synthetic rig of ``servopneu.datasets.RIGS`` (e.g. ``"paper"``).
    out : the data set directory.
    experiments : comma-separated names or a sequence of ``servopneu.datasets.EXPERIMENTS``.
    seed : master seed of the data set.
    fmt : ``"workbench"`` (MCAP with embedded rig) or ``"ros2"`` (CDR logs + rig files).
    quick : the quick settings (few speeds, short holds) instead of the full ones.
    progress : called with one line per file written.

    Returns
    -------
    Simulation
        The manifest and the tracking results.

    Raises
    ------
    InputError
        An unknown rig, experiment or format; OSError: ``out`` cannot be written.
    """
    from servopneu.datasets import generate

    manifest = generate(synthetic_rig, out, experiments, seed=seed, fmt=fmt, quick=quick, progress=progress)
    tracking = [f for f in manifest.files if f.kind == "tracking"]
    paths = [manifest.directory / f.path for f in tracking]
    rigs = [manifest.directory / f.rig_file if f.rig_file else None for f in tracking]
    return Simulation(manifest, tuple(tracking_results(paths, rigs)))


def format_simulation(simulation: Simulation) -> list[str]:
    """The lines ``identify simulate`` prints after writing.

    Parameters
    ----------
    simulation : from :func:`simulate_dataset`.

    Returns
    -------
    list of str
        The data set (files, duration, size, rig, seed), then per tracking log its RMS and
        max tracking error [mm].
    """
    manifest = simulation.manifest
    lines = [f"{manifest.directory}: {len(manifest.files)} logs, {manifest.total_duration:.1f} s of rig data, "
             f"{manifest.total_bytes / 1e6:.1f} MB, synthetic rig '{manifest.rig}' (truth in {manifest.truth}), "
             f"seed {manifest.seed}, {manifest.elapsed:.1f} s"]
    for r in simulation.tracking:
        label = ("" if r.friction_compensation is None
                 else " with friction compensation" if r.friction_compensation else " without compensation")
        lines.append(f"  {r.path.name}: tracking error RMS {1e3 * r.rms:.2f} mm, max {1e3 * r.max_abs:.2f} mm "
                     f"(second half, logged y){label}")
    return lines
