"""Benchmarks: prints ``name: value`` lines, ratios against baselines measured in the same run.

    python scripts/bench.py            # everything
    python scripts/bench.py --quick    # shorter baselines

closed_loop_ms                 one 16 s closed-loop run of the paper-polynomial trajectory, after warm-up
closed_loop_realtime_factor    simulated seconds per wall-clock second of that run (target >= 1000)
scipy_baseline_realtime_factor the same loop with the plant integrated by scipy.integrate.solve_ivp (RK45)
                               between the 1 kHz control ticks (the plain SciPy way)
speedup_vs_scipy               ratio of the two
scipy_max_position_difference_mm  how far the baseline's trajectory is from ours (same model, same accuracy)
friction_identify_s            identify_friction on ~2.5 min of 1 kHz paper-rig logs, reading included (target < 60 s)
friction_identify_jobs2_s      the same with jobs=2 (the two sigma1 starts on 2 processes, pool start-up
                               included); friction_speedup_2proc the ratio (the fit must be the serial one)
log_read_*                     reading a 100 s, 1 kHz, six-topic ROS 2 MCAP log (scripts/bench_logs.py)
log_read_speedup_vs_mcap_ros2  ... against looping over mcap's iter_decoded_messages (mcap_ros2 decoder), same file
log_read_speedup_vs_mcap_raw   ... against looping over mcap's raw iter_messages (no decoding), same file
longlog_<N>s_*                 a generated N s (3600; --quick: 600), 1 kHz, six-topic ROS 2 log (21.6M messages
                               for the hour), same script: write_seconds, messages, file_mb; read_seconds and
                               peak_mb (peak RSS, VmHWM, of a fresh process reading it chunk by chunk, minus that of one
                               that only imports); decoded_mb (the frame's columns + an int64 stamp per message);
                               peak_over_decoded (target <= 2), peak_over_frame; whole_file_read_seconds and
                               whole_file_peak_mb: the same log read the old way (whole file at once)
log_inspect_json_seconds       `identify inspect --json` of that log (from its summary), same script
log_read_bag_seconds           reading it as a ROS 2 bag folder of three .mcap splits, same script
log_read_db3_bag_seconds       ... as a ROS 2 SQLite3 bag (.db3, written by rosbags), same script
log_read_ros1_bag_seconds      ... as a ROS 1 bag (written by rosbags), same script (one run each)
log_write_ros2_seconds         writing a six-topic 1 kHz ROS 2 log (20 s; 100 s without --quick) with write_ros2_log
                               (bulk); _mcap_ros2_seconds the same messages through mcap_ros2's per-message writer,
                               log_write_speedup_vs_mcap_ros2 their ratio (scripts/bench_logs.py)
dataset_default_generate_s     generating the default data set (paper rig, all experiments, quick) into a new folder
dataset_default_reuse_s        finding it again there (manifest read, every file's sha256 checked)
valve_identify_s               wall time of `identify valve` (read, fit both families, summary) on the default
                               data set's valve logs, in-process, after one warm-up run
startup_help_s                 wall time of `identify --help` (median of runs interleaved with the baseline's)
startup_baseline_s             wall time of `python -c "import numpy, pandas, mcap.reader"` (the same way)
startup_ratio                  their ratio (target <= 1.5)
validate_log_s                 validate_bundle on one 16 s tracking log (replay, counterfactual, k-step), after warm-up
validate_report_s              writing report.html, metrics.json and the CSV for it
plan_write_s                   make_plan + write_plan of the default plan of a paper-rig rig file (28 runs, 16 min)
plan_reference_mcap_s          the reference runs' MCAPs (4 Float64 topics at 1 kHz) with the plan's bulk writer;
                               _mcap_ros2_s the same through mcap_ros2's per-message writer, _speedup_vs_mcap_ros2
                               their ratio, plan_reference_messages how many (--quick: the tracking runs only;
                               scripts/bench_plan.py)
montecarlo_runs_per_s_1proc    a 32-run Monte Carlo validation of one 16 s tracking log, runs per second in
                               this process (scripts/bench_montecarlo.py)
montecarlo_runs_per_s_2proc    the same on 2 local processes, pool started (_startup: start-up included)
montecarlo_speedup_2proc       their ratio (target >= 1.6; _startup: start-up included), same script
calibration_demo_s             valve + friction + validate of the default data set, in-process (scripts/bench_calibration.py)
batch_2rigs_jobs*_s, batch_speedup_2proc  `run_batch` of two rigs on 1 and 2 processes, same script
align_tick_s, align_hold_s     putting six 1 kHz topics of 1M messages each (--quick: 200k; offsets -0.3 to
                               +0.4 ms, 0.3 ms jitter) on the base's ticks: paired (the default) and held;
                               align_tick_over_hold their ratio
export_step_ns_<family>        one servopneu_step of the exported C (identify export), -O2, per valve family
                               (perondi_guenther, iso6358), over a 16 s paper-polynomial run (scripts/bench_export.py);
                               export_step_period_fraction_<family> the same against the 1 ms period
export_<fn>_per_step_<family>  libm calls per step (exp, expm1, atan, sqrt, pow), counted by a build with counting
                               wrappers; export_libm_calls_max_<family> the most in one step, same script
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from servopneu.controller import CascadeController, closed_loop
from servopneu.controller import _kernel as ck
from servopneu.controller.references import PaperPolynomial
from servopneu.plant import Bundle
from servopneu.plant.friction import bristle_rate, friction_force, stribeck


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def scipy_closed_loop(bundle: Bundle, controller: CascadeController, t_end: float, dt: float = 1e-3) -> np.ndarray:
    """The closed loop with the plant (eqs 4-9) integrated by solve_ivp(RK45) between control ticks.

    The controller law is the package's compiled ``cascade_law`` (as in ``closed_loop``), so the
    comparison isolates the plant integration. Returns y at the ticks.
    """
    rig, fr, valve = bundle.rig, bundle.friction, bundle.valve
    A, L, M = rig.piston_area, rig.stroke, rig.moving_mass
    r = rig.heat_capacity_ratio
    rRT = r * rig.gas_constant * rig.temperature

    def rhs(_t, x, u):
        y, v, p1, p2, z = x
        g = stribeck(v, fr.Fc, fr.Fs, fr.vs)
        dz = bristle_rate(z, v, fr.sigma0, g)
        fa = friction_force(z, dz, v, fr.sigma0, fr.sigma1, fr.sigma2)
        V1, V2 = A * y + rig.dead_volume_1, A * (L - y) + rig.dead_volume_2
        q1 = valve.mass_flow(1, p1, u)
        q2 = valve.mass_flow(2, p2, u)
        return [v, (A * (p1 - p2) - fa) / M, (-r * p1 * A * v + rRT * q1) / V1, (r * p2 * A * v + rRT * q2) / V2, dz]

    n = int(round(t_end / dt))
    ref = PaperPolynomial().evaluate(np.arange(n) * dt)
    ctrl = controller.kernel_params()[0]  # the controller's record, fields by name
    nominal_valve = controller.bundle.valve.kernel
    p_mid = 0.5 * (rig.supply_pressure + rig.atmospheric_pressure)
    x = np.array([ref[0, 0], 0.0, p_mid, p_mid, 0.0])
    alpha = dt / (controller.velocity_filter_tau + dt)
    v_hat, z_hat, y_prev = 0.0, 0.0, x[0]
    ys = np.empty(n)
    for i in range(n):
        ys[i] = x[0]
        v_hat += alpha * ((x[0] - y_prev) / dt - v_hat)
        y_prev = x[0]
        law = ck.cascade_law(x[0], x[2], x[3], v_hat, z_hat, ref[0, i], ref[1, i], ref[2, i], ref[3, i], ctrl,
                             nominal_valve)
        u = law.u
        sigma0 = ctrl["sigma0"]
        z_hat = ck.observer_update(z_hat, law.m * sigma0 / law.g, v_hat - sigma0 * ctrl["K"] * law.s, dt)
        sol = solve_ivp(rhs, (0.0, dt), x, method="RK45", args=(u,), rtol=1e-6,
                        atol=[1e-8, 1e-7, 1.0, 1.0, 1e-10])
        x = sol.y[:, -1]
    return ys


def bench_closed_loop(quick: bool) -> list[tuple[str, float]]:
    bundle = Bundle.paper()
    controller = CascadeController(bundle)
    t_end = 16.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        closed_loop(bundle, controller, "paper-polynomial", t_end)  # warm-up (compile or load cache)
        t_fast = best_of(lambda: closed_loop(bundle, controller, "paper-polynomial", t_end, check_stability=False), 20)
        fast = closed_loop(bundle, controller, "paper-polynomial", t_end, check_stability=False)
    t_base_end = 0.3 if quick else 1.0
    t0 = time.perf_counter()
    y_base = scipy_closed_loop(bundle, controller, t_base_end)
    t_base = time.perf_counter() - t0
    rt_fast = t_end / t_fast
    rt_base = t_base_end / t_base
    diff = float(np.max(np.abs(y_base - fast["y"].to_numpy()[: y_base.size])))
    return [
        ("closed_loop_ms", 1e3 * t_fast),
        ("closed_loop_realtime_factor", rt_fast),
        ("scipy_baseline_realtime_factor", rt_base),
        ("speedup_vs_scipy", rt_fast / rt_base),
        ("scipy_max_position_difference_mm", 1e3 * diff),
    ]


def bench_logs(quick: bool) -> list[tuple[str, float]]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        from bench_logs import bench_log_reading, bench_log_writing, bench_long_log
    except ImportError:
        return []
    return (bench_log_reading(duration_s=20.0 if quick else 100.0) + bench_log_writing(20.0 if quick else 100.0)
            + bench_long_log(600.0 if quick else 3600.0))


def bench_montecarlo(quick: bool) -> list[tuple[str, float]]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_montecarlo import bench_montecarlo as run

    return run(quick)


def bench_calibration(quick: bool) -> list[tuple[str, float]]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_calibration import bench_calibration as run

    return run(quick)


def bench_dataset(quick: bool) -> list[tuple[str, float]]:
    """The default data set generated into a temporary folder, then found there again."""
    import tempfile

    from servopneu.datasets import default_dataset

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        default_dataset(tmp)
        generated = time.perf_counter() - t0
        reused = best_of(lambda: default_dataset(tmp), 1 if quick else 3)
    return [("dataset_default_generate_s", generated), ("dataset_default_reuse_s", reused)]


def bench_plan(quick: bool) -> list[tuple[str, float]]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_plan import bench_plan as run

    return run(quick)


def bench_valve(quick: bool) -> list[tuple[str, float]]:
    """Wall time of ``identify valve`` on the default data set's valve-step logs (generated or cached)."""
    import contextlib
    import io

    from servopneu.datasets import default_dataset
    from servopneu.identify.cli import main as identify

    logs = [str(p) for p in default_dataset().paths("valve-step")]
    with contextlib.redirect_stdout(io.StringIO()):
        identify(["valve", *logs])  # warm-up: imports, compiled kernels
        seconds = best_of(lambda: identify(["valve", *logs]), 1 if quick else 3)
    return [("valve_identify_s", seconds)]


def bench_startup(quick: bool) -> list[tuple[str, float]]:
    """``identify --help`` against importing what any subcommand needs (numpy, pandas, mcap),
    each a fresh interpreter, runs interleaved so both see the same machine load."""
    script = Path(sys.executable).with_name("identify")
    help_cmd = [str(script), "--help"] if script.exists() else [sys.executable, "-m", "servopneu.identify", "--help"]
    base_cmd = [sys.executable, "-c", "import numpy, pandas, mcap.reader"]

    def wall(cmd: list[str]) -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0

    wall(help_cmd), wall(base_cmd)  # warm the file cache and the .pyc files
    helps, bases = [], []
    for _ in range(3 if quick else 5):
        helps.append(wall(help_cmd))
        bases.append(wall(base_cmd))
    help_s, base_s = statistics.median(helps), statistics.median(bases)
    return [("startup_help_s", help_s), ("startup_baseline_s", base_s), ("startup_ratio", help_s / base_s)]


def bench_friction(quick: bool) -> list[tuple[str, float]]:
    """A full friction calibration (``identify_friction``, reading included) on about 2.5 minutes of
    1 kHz workbench logs of the paper's rig: motion runs at 7 speeds and one presliding run."""
    import tempfile

    from servopneu.datasets import motion_runs, paper_rig, presliding_runs
    from servopneu.datasets.logformat import write_log
    from servopneu.identify.friction import identify_friction

    rig = paper_rig()
    runs = motion_runs(rig, (0.008, 0.016, 0.03, 0.06, 0.12, 0.24, 0.45), 5, cruise_time=2.0, hold=0.5, lead=0.3)
    runs += presliding_runs(rig, amplitudes=(0.01,), frequencies=(0.25,), seed=5, cycles=1.5)
    with tempfile.TemporaryDirectory() as tmp:
        paths = [write_log(Path(tmp) / f"{r.name}.mcap", r.frame, rig.geometry, r.experiment) for r in runs]
        t0 = time.perf_counter()
        fit = identify_friction(paths)
        elapsed = time.perf_counter() - t0
        t0 = time.perf_counter()
        fit2 = identify_friction(paths, jobs=2)   # the two sigma1 starts on 2 processes
        elapsed2 = time.perf_counter() - t0
    assert fit2.friction == fit.friction, "2 processes must give the serial fit"
    truth = rig.truth.friction
    worst = max(abs(getattr(fit.friction, n) / getattr(truth, n) - 1) for n in fit.names)
    return [("friction_identify_s", elapsed), ("friction_identify_jobs2_s", elapsed2),
            ("friction_speedup_2proc", elapsed / elapsed2), ("friction_log_seconds", sum(r.duration for r in runs)),
            ("friction_windows", float(len(fit.windows))), ("friction_worst_relative_error", worst)]


def bench_validate(quick: bool) -> list[tuple[str, float]]:
    """``validate_bundle`` on one 16 s paper-polynomial tracking log of the paper rig (workbench
    format, generated into a temporary folder), and writing its report."""
    import tempfile

    from servopneu.datasets import tracking_runs
    from servopneu.datasets.logformat import write_log
    from servopneu.identify.validate import validate_bundle, write_outputs

    with tempfile.TemporaryDirectory() as tmp:
        run = tracking_runs("paper", references=("paper-polynomial",), compensation=(True,),
                            duration=8.0 if quick else 16.0)[0]
        log = write_log(Path(tmp) / f"{run.name}.mcap", run.frame, Bundle.paper().rig, run.experiment)
        validate_bundle([log], Bundle.paper())   # warm-up: compiles nothing new, loads scipy/matplotlib
        seconds = best_of(lambda: validate_bundle([log], Bundle.paper()), 1 if quick else 3)
        validation = validate_bundle([log], Bundle.paper())
        report = best_of(lambda: write_outputs(validation, Path(tmp) / "out"), 1)
    return [("validate_log_s", seconds), ("validate_report_s", report)]


def bench_align(quick: bool) -> list[tuple[str, float]]:
    from servopneu.identify.logs.align import Stream, align

    n = 200_000 if quick else 1_000_000
    rng = np.random.default_rng(0)
    ticks = 1_700_000_000_000_000_000 + 1_000_000 * np.arange(n, dtype=np.int64)
    offsets = {"y": 0, "p1": 250_000, "p2": 250_000, "ps": 250_000, "u": 400_000, "y_ref": -300_000}
    stamps = {s: ticks + off + rng.integers(0, 300_000, n) for s, off in offsets.items()}
    values = {s: rng.normal(size=n) for s in offsets}

    def run(method: str) -> None:
        align({s: Stream(s, f"/{s}", stamps[s], values[s]) for s in offsets}, "y", method=method)

    tick, hold = best_of(lambda: run("tick"), 3), best_of(lambda: run("hold"), 3)
    return [("align_tick_s", tick), ("align_hold_s", hold), ("align_tick_over_hold", tick / hold)]


def bench_export(quick: bool) -> list[tuple[str, float]]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_export import bench_export as run

    return run(quick)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="shorter baselines")
    groups = {"closed_loop": bench_closed_loop, "logs": bench_logs, "startup": bench_startup,
              "valve": bench_valve, "plan": bench_plan, "dataset": bench_dataset,
              "friction": bench_friction, "validate": bench_validate, "montecarlo": bench_montecarlo,
              "calibration": bench_calibration, "align": bench_align, "export": bench_export}
    parser.add_argument("--only", choices=list(groups), help="run one group")
    args = parser.parse_args(argv)
    for name, fn in groups.items():
        if args.only and name != args.only:
            continue
        for key, value in fn(args.quick):
            print(f"{key}: {value:.4g}" if math.isfinite(value) else f"{key}: {value}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
