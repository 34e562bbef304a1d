"""``identify batch``: the calibration of many rigs, one task per rig, on one executor.

Each rig is one task (:func:`run_rig`): ``identify valve``, then ``identify friction`` (both into
the rig's bundle), then ``identify validate`` with that bundle, in this order. The tasks run on the
executor of :func:`servopneu.identify.executor.open_executor` (this process, local processes or a
Dask cluster) and come back in manifest order, so the results do not depend on where they ran.

A rig's bundle is built in a copy beside it and renamed over it only when every step of the rig
has succeeded: a rig that fails (bad logs, a rig file error) leaves its existing bundle and report
untouched, and the other rigs go on. Warnings raised in a worker travel back in its result.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from servopneu.plant.errors import InputError
from servopneu.plant.json_values import json_ready

from ..errors import UsageError
from .manifest import STEPS, Manifest, RigEntry, load_manifest

if TYPE_CHECKING:
    import pandas as pd

#: the LuGre parameters of a row, with the unit of their column
FRICTION_COLUMNS = (("sigma0", "N/m"), ("sigma1", "N s/m"), ("sigma2", "N s/m"), ("Fc", "N"), ("Fs", "N"),
                    ("vs", "m/s"))
BATCH_FORMAT = "servopneu.batch/1"
_QUIET = (DeprecationWarning, PendingDeprecationWarning, ResourceWarning)


@dataclass(frozen=True)
class RigTask:
    """What one worker needs for one rig: the resolved manifest entry, the steps asked for, the
    validation's seed (picklable; carries everything its result depends on)."""

    rig: RigEntry
    steps: tuple[str, ...]
    seed: int = 0


@dataclass(frozen=True)
class RigResult:
    """The outcome of one rig.

    Attributes
    ----------
    name : str
        The rig's name.
    status : str
        ``"ok"``, ``"failed"`` (bad input: ``error`` is its one line) or ``"error"`` (a bug:
        ``error`` holds the traceback).
    steps : tuple of str
        The steps that ran to the end (for a failed rig nothing was written).
    error : str or None
        Why the rig failed, prefixed by the step (``"friction: ..."``).
    warnings : tuple of str
        Every warning of its steps, once each, in order.
    values : dict
        Headline numbers (JSON-ready, None where not computed): ``valve_family``,
        ``valve_fit_percent`` [%], the six LuGre values (SI) and their ``<name>_stderr``,
        ``tracking_rms_log``, ``tracking_rms_sim`` [m] (quadratic mean over the validated logs),
        ``fit_y``, ``fit_p1``, ``fit_p2`` [%] (mean over the logs), ``validated_logs``, ``skipped_logs``.
    bundle, report : str
        The rig's bundle file and report folder.
    seconds : float
        Wall time of the task [s] (not part of the results' identity).
    """

    name: str
    status: str
    steps: tuple[str, ...]
    error: str | None
    warnings: tuple[str, ...]
    values: dict[str, Any]
    bundle: str
    report: str
    seconds: float = field(default=0.0, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The rig's entry of ``batch.json``.

        Returns
        -------
        dict
            name, status, steps, error, warnings, values, bundle, report, seconds.
        """
        return {"name": self.name, "status": self.status, "steps": list(self.steps), "error": self.error,
                "warnings": list(self.warnings), "values": dict(self.values), "bundle": self.bundle,
                "report": self.report, "seconds": self.seconds}


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}"
    return str(exc).replace("\n", " ")


def _validation_values(validation: Any) -> dict[str, Any]:
    logs = [log.metrics for log in validation.logs]

    def quadratic_mean(key: str) -> float | None:
        values = [json_ready(m["tracking"][key]["rms_m"]) for m in logs]
        values = [v for v in values if v is not None]
        return math.sqrt(sum(v * v for v in values) / len(values)) if values else None

    out: dict[str, Any] = {"tracking_rms_log": quadratic_mean("logged"), "tracking_rms_sim": quadratic_mean("simulated")}
    for s in ("y", "p1", "p2"):
        values = [v for m in logs if (v := json_ready(m["signals"][s]["fit_percent"])) is not None]
        out[f"fit_{s}"] = sum(values) / len(values) if values else None
    out.update(validated_logs=len(logs), skipped_logs=len(validation.skipped))
    return out


def _copy_of(bundle: Path) -> Path:
    """Where a rig's bundle is built (beside it, so that the rename is atomic)."""
    return bundle.with_name(f".{bundle.name}.{os.getpid()}.partial")


def _calibrate(task: RigTask, done: list[str], values: dict[str, Any], extra: list[str]) -> None:
    """Run the rig's steps; appends each finished step to ``done`` (the caller names the failing one)."""
    from ..friction import identify_friction, write_friction
    from ..validate import validate_bundle, write_outputs
    from ..valve import identify_valve, write_valve

    rig = task.rig
    steps = [s for s in task.steps if s in rig.logs]
    bundle = Path(rig.bundle)
    fitting = [s for s in steps if s != "validate"]
    # sections go into a copy, renamed over the bundle when the whole rig succeeded
    building = _copy_of(bundle) if fitting else bundle
    try:
        if fitting:
            bundle.parent.mkdir(parents=True, exist_ok=True)
            building.unlink(missing_ok=True)
            if bundle.exists():
                shutil.copyfile(bundle, building)
                shutil.copymode(bundle, building)
        if "valve" in steps:
            valve = identify_valve(list(rig.logs["valve"]), rig.rig, bundle=building)
            write_valve(valve, building)
            values.update(valve_family=valve.family,
                          valve_fit_percent=json_ready(valve.record.get("statistics", {}).get("fit_percent")))
            extra += valve.warnings
            done.append("valve")
        if "friction" in steps:
            fit = identify_friction(list(rig.logs["friction"]), rig.rig, bundle=building)
            write_friction(fit, building)
            for name, _ in FRICTION_COLUMNS:
                values[name] = json_ready(getattr(fit.friction, name))
                values[f"{name}_stderr"] = json_ready(fit.friction.stderr.get(name))
            extra += fit.warnings
            done.append("friction")
        validation = None
        if "validate" in steps:
            validation = validate_bundle(list(rig.logs["validate"]), building, rig.rig, seed=task.seed)
            # validated in the copy; the report names the bundle it becomes
            validation = dataclasses.replace(validation, bundle_source=str(bundle))
            values.update(_validation_values(validation))
            extra += validation.warnings
        if fitting:
            os.replace(building, bundle)
        if validation is not None:
            write_outputs(validation, rig.report)
            done.append("validate")
    finally:
        if fitting:
            building.unlink(missing_ok=True)


def empty_values() -> dict[str, Any]:
    """A row's values before any step ran (every headline number None).

    Returns
    -------
    dict
        The keys of :attr:`RigResult.values`, all None.
    """
    keys = ["valve_family", "valve_fit_percent"]
    for name, _ in FRICTION_COLUMNS:
        keys += [name, f"{name}_stderr"]
    keys += ["tracking_rms_log", "tracking_rms_sim", "fit_y", "fit_p1", "fit_p2", "validated_logs", "skipped_logs"]
    return dict.fromkeys(keys)


def run_rig(task: RigTask) -> RigResult:
    """Calibrate one rig (the task a worker runs): valve, friction, validate, as the manifest gives logs.

    Parameters
    ----------
    task : RigTask
        The rig, the steps to run, the validation's seed.

    Returns
    -------
    RigResult
        Never raises for a rig's own problem: bad input gives ``status="failed"`` with the one-line
        reason, anything else ``status="error"`` with the traceback.
    """
    clock = time.perf_counter()
    done: list[str] = []
    values = empty_values()
    extra: list[str] = []
    status, error = "ok", None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            _calibrate(task, done, values, extra)
        except (InputError, OSError) as exc:
            step = next((s for s in task.steps if s in task.rig.logs and s not in done), "batch")
            status, error = "failed", f"{step}: {_one_line(exc)}"
        except Exception as exc:
            status, error = "error", "".join(traceback.format_exception(exc)).rstrip()
    # library deprecation notices are for developers, not a lab's calibration
    raised = [str(w.message) for w in caught if not issubclass(w.category, _QUIET)]
    # messages about the copy name the bundle it stands for
    copy, bundle = str(_copy_of(Path(task.rig.bundle))), task.rig.bundle
    error = error.replace(copy, bundle) if error else error
    seen: dict[str, None] = {}
    for line in raised + list(extra):
        seen.setdefault(line.replace("\n", " ").replace(copy, bundle), None)
    return RigResult(task.rig.name, status, tuple(done), error, tuple(seen), values, task.rig.bundle,
                     task.rig.report, time.perf_counter() - clock)


@dataclass(frozen=True)
class BatchResult:
    """The rigs of a batch, in manifest order.

    Attributes
    ----------
    manifest : str
        The manifest file.
    rigs : tuple of RigResult
    settings : dict
        steps, seed, where it ran (``jobs`` or the executor).
    """

    manifest: str
    rigs: tuple[RigResult, ...]
    settings: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def exit_status(self) -> int:
        """0 when every rig is ``ok``; 1 if a rig hit a bug; 2 if a rig had bad input."""
        statuses = {r.status for r in self.rigs}
        return 1 if "error" in statuses else 2 if "failed" in statuses else 0

    def to_pandas(self) -> pd.DataFrame:
        """One row per rig (index: name).

        Returns
        -------
        pandas.DataFrame
            status, steps (comma-separated), error, the :attr:`RigResult.values` columns (SI; fit in
            %), warnings (count), seconds, bundle, report.
        """
        import pandas as pd

        rows = [{"rig": r.name, "status": r.status, "steps": ",".join(r.steps), "error": r.error, **r.values,
                 "warnings": len(r.warnings), "seconds": r.seconds, "bundle": r.bundle, "report": r.report}
                for r in self.rigs]
        return pd.DataFrame(rows).set_index("rig")

    def to_dict(self) -> dict[str, Any]:
        """The ``batch.json`` document.

        Returns
        -------
        dict
            ``format`` (``servopneu.batch/1``), ``manifest``, ``settings``, ``rigs`` ([RigResult.to_dict()]).
        """
        return json_ready({"format": BATCH_FORMAT, "manifest": self.manifest, "settings": dict(self.settings),
                           "rigs": [r.to_dict() for r in self.rigs]}, "batch")

    def summary(self) -> str:
        """What the command prints (:meth:`summary_lines`, joined by newlines).

        Returns
        -------
        str
        """
        return "\n".join(self.summary_lines())

    def summary_lines(self) -> list[str]:
        """The terminal table, then per rig its failure and warnings.

        Returns
        -------
        list of str
            A header, one line per rig (steps done, Fc, Fs, sigma0, sigma2, vs, valve fit %, tracking
            RMS simulated and logged, fit y %, status), then ``<rig>: failed: <reason>`` and
            ``<rig>: warning: <line>``.
        """
        def num(value: Any, scale: float = 1.0, fmt: str = ".4g") -> str:
            return "–" if value is None else format(value * scale, fmt)

        w = max([12] + [len(r.name) for r in self.rigs])
        lines = [f"{'rig':{w}s} {'steps':24s} {'Fc N':>7s} {'Fs N':>7s} {'σ0 N/m':>8s} {'σ2 Ns/m':>8s} "
                 f"{'vs mm/s':>7s} {'valve %':>7s} {'rms mm':>7s} {'log mm':>7s} {'fit y %':>7s}  status"]
        for r in self.rigs:
            v = r.values
            lines.append(f"{r.name:{w}s} {','.join(r.steps) or '–':24s} {num(v['Fc']):>7s} {num(v['Fs']):>7s} "
                         f"{num(v['sigma0']):>8s} {num(v['sigma2']):>8s} {num(v['vs'], 1e3):>7s} "
                         f"{num(v['valve_fit_percent'], fmt='.2f'):>7s} {num(v['tracking_rms_sim'], 1e3, '.3g'):>7s} "
                         f"{num(v['tracking_rms_log'], 1e3, '.3g'):>7s} {num(v['fit_y'], fmt='.1f'):>7s}  {r.status}")
        for r in self.rigs:
            if r.error:
                lines.append(f"{r.name}: {r.status}: {r.error}")
            lines += [f"{r.name}: warning: {w}" for w in r.warnings]
        return lines

    def write(self, out_dir: str | os.PathLike[str] | None = None) -> dict[str, Path]:
        """Write ``batch.json`` and ``batch.csv``, atomically.

        Parameters
        ----------
        out_dir : str or PathLike, optional
            Their folder (created); default the manifest's folder.

        Returns
        -------
        dict
            ``json`` and ``csv``: the paths written.
        """
        import json

        from servopneu.plant.files import atomic_write_text

        out = Path(out_dir) if out_dir is not None else Path(self.manifest).parent
        out.mkdir(parents=True, exist_ok=True)
        written = {"json": atomic_write_text(out / "batch.json", json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"),
                   "csv": atomic_write_text(out / "batch.csv", self.to_pandas().to_csv())}
        return written


def check_steps(only: str | Sequence[str] | None) -> tuple[str, ...]:
    """The steps to run, in pipeline order.

    Parameters
    ----------
    only : str, sequence of str or None
        ``"valve,friction"`` or a list of step names; None: every step.

    Returns
    -------
    tuple of str
        A subset of :data:`STEPS`, in its order.

    Raises
    ------
    UsageError
        An unknown step (named with the closest valid one), or none.
    """
    from servopneu.plant.parameters import unknown_key_message

    if only is None:
        return STEPS
    names = [s.strip() for s in only.split(",")] if isinstance(only, str) else list(only)
    names = [s for s in names if s]
    for name in names:
        if name not in STEPS:
            raise UsageError(unknown_key_message(name, STEPS, "--only").replace("unknown key", "unknown step"))
    if not names:
        raise UsageError(f"--only: expected some of {','.join(STEPS)}, found none")
    return tuple(s for s in STEPS if s in names)


def run_batch(manifest: Manifest | str | os.PathLike[str], jobs: int | None = 1, executor: Any = None, *,
              only: str | Sequence[str] | None = None, seed: int = 0,
              progress: Callable[[str], None] | None = None) -> BatchResult:
    """Calibrate every rig of a manifest, one task per rig, on one executor.

    Parameters
    ----------
    manifest : Manifest, str or PathLike
        The ``RIGS.toml`` file (or its parsed :class:`Manifest`).
    jobs : int or None
        Local processes (1: this process).
    executor : str, Executor or None
        ``"dask://HOST:PORT"`` or an executor the caller owns (then ``jobs`` must be 1).
    only : str or sequence of str, optional
        The steps to run (``"valve,friction"``); default all three.
    seed : int
        Seed of the validation replay's sensor noise, the same for every rig (identify validate --seed).
    progress : callable, optional
        Called with one line as each rig's result arrives (in manifest order).

    Returns
    -------
    BatchResult
        Per rig its status, steps and numbers; a rig's bad input is in its row, not raised.

    Raises
    ------
    ManifestError
        The manifest is not valid (nothing runs).
    UsageError
        Bad ``jobs``, ``executor`` or ``only``.
    """
    from ..executor import map_tasks, open_executor

    steps = check_steps(only)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"--seed: expected a non-negative integer, found {seed!r}")
    parsed = manifest if isinstance(manifest, Manifest) else load_manifest(manifest)
    tasks = [RigTask(rig, steps, seed) for rig in parsed.rigs]
    clock = time.perf_counter()
    where = executor if isinstance(executor, str) else ("executor" if executor is not None else f"jobs {jobs or 1}")

    def arrived(done: int, total: int) -> None:
        if progress is not None:
            progress(f"[{time.perf_counter() - clock:6.1f} s] {done}/{total} rigs done ({parsed.rigs[done - 1].name})")

    with open_executor(jobs, executor) as pool:
        results = map_tasks(run_rig, tasks, pool, progress=arrived)
    return BatchResult(str(parsed.path), tuple(results), {"steps": list(steps), "seed": seed, "where": where})
