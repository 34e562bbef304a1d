"""Wall time of a full calibration, and of a batch of two rigs on one and on two processes.

    python scripts/bench_calibration.py [--quick]

calibration_demo_s          valve + friction + validate of the embedded default data set (the paper rig's
                            quick data set: 2 valve, 5 motion/presliding, 4 tracking logs), in-process, each
                            step as ``identify demo`` runs it; the data set is generated (or found cached)
                            beforehand and not timed; after one warm-up batch (imports, compiled kernels)
calibration_demo_cpu_s      the CPU time of that calibration in this process (less sensitive to the machine's load)
batch_2rigs_jobs1_s         ``run_batch`` of a manifest with two rigs, both the default data set, in this process
batch_2rigs_jobs2_s         the same on two local processes, already started and warm (their imports done)
batch_2rigs_jobs2_cold_s    the same with the pool started by the batch (what ``identify batch --jobs 2`` costs)
batch_speedup_2proc         batch_2rigs_jobs1_s / batch_2rigs_jobs2_s

The numbers depend on the machine's load: two processes only help when two cores are free.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path


def _manifest(folder: Path, logs: dict[str, list[Path]], rigs: int, tag: str) -> Path:
    def paths(kind: str) -> str:
        return "[" + ", ".join(f'"{p}"' for p in logs[kind]) + "]"

    tables = [f'[[rig]]\nname = "rig-{k}"\nvalve = {paths("valve")}\nfriction = {paths("friction")}\n'
              f'validate = {paths("validate")}\nbundle = "{tag}/rig-{k}/bundle.json"\n' for k in range(1, rigs + 1)]
    path = folder / f"rigs-{tag}.toml"
    path.write_text("\n".join(tables))
    return path


def _calibrate(logs: dict[str, list[Path]], out: Path) -> None:
    """The three pipelines in order, as ``identify demo`` runs them."""
    from servopneu.identify.friction import identify_friction, write_friction
    from servopneu.identify.validate import validate_bundle, write_outputs
    from servopneu.identify.valve import identify_valve, write_valve

    out.mkdir(parents=True, exist_ok=True)
    bundle = out / "bundle.json"
    bundle.unlink(missing_ok=True)
    write_valve(identify_valve(logs["valve"]), bundle)
    friction = identify_friction(logs["friction"])
    write_friction(friction, bundle)
    write_outputs(validate_bundle(logs["validate"], bundle), out)


def _timed(fn, clock=time.perf_counter) -> float:
    t0 = clock()
    fn()
    return clock() - t0


def bench_calibration(quick: bool = False) -> list[tuple[str, float]]:
    """The figures of the module docstring, as ``(name, value)``.

    Parameters
    ----------
    quick : bool
        Time the two-rig batch once each (default: best of two).

    Returns
    -------
    list of tuple
        ``(name, seconds or ratio)``.
    """
    import warnings

    from servopneu.datasets import default_dataset
    from servopneu.identify.batch import run_batch
    from servopneu.identify.batch.manifest import RigEntry
    from servopneu.identify.batch.run import RigTask, run_rig
    from servopneu.identify.executor import map_tasks, open_executor

    data = default_dataset()  # generated or found cached: not timed
    logs = {"valve": data.paths("valve-step"), "friction": data.paths("motion") + data.paths("presliding"),
            "validate": data.paths("tracking")}
    repeat = 1 if quick else 2
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        folder = Path(tmp)
        manifest = _manifest(folder, logs, 2, "out")
        run_batch(manifest, 1)  # warm-up: imports and compiled kernels of this process
        cpu: list[float] = []
        demo = _timed(lambda: cpu.append(_timed(lambda: _calibrate(logs, folder / "demo"), time.process_time)))
        jobs1 = min(_timed(lambda: run_batch(manifest, 1)) for _ in range(repeat))
        cold = _timed(lambda: run_batch(manifest, 2))
        with open_executor(2) as pool:
            # each worker imports the pipelines once (a task with no steps), as a long batch amortises it
            idle = RigEntry("warm-up", None, {}, str(folder / "none.json"), str(folder / "none"))
            map_tasks(run_rig, [RigTask(idle, ())] * 4, pool)
            jobs2 = min(_timed(lambda: run_batch(manifest, executor=pool)) for _ in range(repeat))
    return [("calibration_demo_s", demo), ("calibration_demo_cpu_s", cpu[0]), ("batch_2rigs_jobs1_s", jobs1),
            ("batch_2rigs_jobs2_s", jobs2),
            ("batch_2rigs_jobs2_cold_s", cold), ("batch_speedup_2proc", jobs1 / jobs2)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="time each batch once")
    args = parser.parse_args(argv)
    for key, value in bench_calibration(args.quick):
        print(f"{key}: {value:.4g}" if math.isfinite(value) else f"{key}: {value}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
