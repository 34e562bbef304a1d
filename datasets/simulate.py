"""``identify simulate``: write a synthetic data set and say what its runs achieved.

The data set comes from :func:`~.dataset.generate` (synthetic rig with a known truth, the
experiments a lab runs, MCAP logs like a recorder's). The summary reads the tracking logs
back through the same reader users point at their own logs, so it exercises the whole
log path: simulate -> write MCAP -> read -> metrics.

:func:`simulate_dataset` does the work and returns data; :func:`format_simulation` turns it
into the command's lines; :func:`dataset_replacement` says what it replaces in ``--out DIR``: a data
set of the same synthetic rig, seed, format and experiments is regenerated over itself (said in one
line); another data set's ``truth.json`` and ``manifest.json`` are refused without ``--force``, and
with it the old data set's listed files are removed first, so that no log of the other truth stays
beside the new ones. :func:`configure` and :func:`run` are the subcommand.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from servopneu.identify.logs.reader import read_log
from servopneu.identify.metrics import tracking_errors
from servopneu.identify.outputs import OutputError, output_folder
from servopneu.plant.errors import InputError

from .dataset import EXPERIMENTS, FORMATS, DatasetManifest, generate
from .rigs import RIGS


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


def dataset_replacement(out: str | os.PathLike[str], *, rig: str, seed: int, experiments: Sequence[str], fmt: str,
                        quick: bool, force: bool) -> tuple[list[str], list[Path]]:
    """What ``identify simulate`` replaces in ``out``: (lines to print, files to remove first).

    Parameters
    ----------
    out : the data set folder
    rig, seed, experiments, fmt, quick : the new data set (synthetic rig name, master seed, experiment
        names, log format, quick settings)
    force : replace another data set

    Returns
    -------
    (list of str, list of Path) : what is replaced, and the other data set's files to remove

    Raises
    ------
    OutputError : ``out`` holds another data set (or a ``truth.json`` without manifest) and not ``force``.
    """
    out = Path(out)
    manifest_path, truth_path = out / "manifest.json", out / "truth.json"
    if not manifest_path.exists() and not truth_path.exists():
        return [], []
    try:
        old = DatasetManifest.load(out)
    except InputError:
        old = None
    if old is not None and (old.rig, old.seed, tuple(old.experiments), old.log_format, old.quick) == (
            rig, int(seed), tuple(experiments), fmt, bool(quick)):
        return [f"replacing the data set in {out} (same rig, seed and settings)"], []
    what = ("a truth.json that no manifest describes" if old is None else
            f"another data set (synthetic rig '{old.rig}', seed {old.seed}, {old.log_format}, "
            f"{'quick' if old.quick else 'full'} settings, {len(old.files)} logs)")
    if not force:
        raise OutputError(f"{out}: holds {what}; its truth.json and manifest.json would be replaced and its logs "
                          f"mixed with the new ones: give another --out, or --force to replace it")
    listed = [] if old is None else [out / rel for f in old.files for rel in [f.path, *[p for p, _ in f.sidecars()]]]
    remove = [p for p in listed if p.is_file()]
    return [f"replacing {what} in {out}: its {len(remove)} files removed"], remove


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``identify simulate``.

    Parameters
    ----------
    parser : the ``simulate`` subcommand's parser: ``--synthetic-rig``, ``--out``, ``--force``,
        ``--experiments``, ``--format``, ``--full``, ``--seed``.
    """
    parser.add_argument("--synthetic-rig", default="paper", choices=sorted(RIGS), metavar="NAME",
                        help=f"synthetic rig: {', '.join(sorted(RIGS))} (default paper)")
    parser.add_argument("--out", default="servopneu-data", type=output_folder, metavar="DIR",
                        help="output directory (default servopneu-data)")
    parser.add_argument("--force", action="store_true",
                        help="replace another data set in DIR (its truth, manifest and logs); without it that is refused")
    parser.add_argument("--experiments", default=",".join(EXPERIMENTS), metavar="LIST",
                        help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all)")
    parser.add_argument("--format", dest="fmt", default="workbench", choices=FORMATS,
                        help="workbench (default: MCAP with embedded rig) or ros2 (CDR logs + rig files)")
    parser.add_argument("--full", action="store_true",
                        help="full settings (more speeds, longer holds) instead of the quick default data set")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0)")


def run(args: argparse.Namespace) -> int:
    """Write the data set and print what it holds and how its tracking runs tracked.

    Parameters
    ----------
    args : the parsed arguments (synthetic_rig, out, force, experiments, fmt, full, seed)

    Returns
    -------
    int
        Exit status 0 (bad input raises an InputError, which the command turns into status 2).
    """
    names = tuple(e.strip() for e in args.experiments.split(",") if e.strip())
    if all(n in EXPERIMENTS for n in names):   # (unknown names: the generator's own error)
        lines, remove = dataset_replacement(args.out, rig=args.synthetic_rig, seed=args.seed, experiments=names,
                                            fmt=args.fmt, quick=not args.full, force=args.force)
        for path in remove:
            path.unlink()
        for line in lines:
            print(line)
    simulation = simulate_dataset(args.synthetic_rig, args.out, args.experiments, seed=args.seed, fmt=args.fmt,
                                  quick=not args.full, progress=lambda line: print(f"  wrote {line}"))
    for line in format_simulation(simulation):
        print(line)
    return 0
