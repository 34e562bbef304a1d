"""Benchmark of ``identify plan``'s writing (``scripts/bench.py --only plan``): the default plan of a
paper-rig rig file, and its reference MCAPs through the plan's bulk writer and through ``mcap_ros2``'s
per-message writer (the writer the plan used before)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from servopneu.plant import Bundle


def _best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _reference_mcap_by_mcap_ros2(path: Path, frame, topic: str) -> None:
    """The plan's reference MCAP written message by message through ``mcap_ros2``'s writer (the baseline)."""
    from mcap_ros2.writer import Writer as Ros2Writer

    from servopneu.datasets.logformat import DEFAULT_START_NS
    from servopneu.identify.plan.float64mcap import FLOAT64_MSGDEF

    t_ns = (DEFAULT_START_NS + np.round(frame["t"].to_numpy() * 1e9)).astype(np.int64).tolist()
    columns = [frame[c].to_numpy().tolist() for c in ("y_ref", "v_ref", "a_ref", "j_ref")]
    topics = [topic, f"{topic}/v_ref", f"{topic}/a_ref", f"{topic}/j_ref"]
    with open(path, "wb") as fh:
        writer = Ros2Writer(fh)
        schema = writer.register_msgdef("std_msgs/msg/Float64", FLOAT64_MSGDEF)
        for k, ns in enumerate(t_ns):
            for name, values in zip(topics, columns):
                writer.write_message(name, schema, {"data": values[k]}, log_time=ns, publish_time=ns, sequence=k)
        writer.finish()


def bench_plan(quick: bool) -> list[tuple[str, float]]:
    """``make_plan`` + ``write_plan`` of the default plan of a paper-rig rig file (28 runs, 16 min); the
    reference runs' MCAPs alone with the plan's bulk writer and with ``mcap_ros2``'s per-message writer
    (--quick: the four tracking runs only for both)."""
    import tempfile

    from servopneu.datasets.logformat import ros2_rig_toml
    from servopneu.identify.plan import make_plan, write_plan
    from servopneu.identify.plan.float64mcap import write_float64_topics

    with tempfile.TemporaryDirectory() as tmp:
        rig = Path(tmp) / "rig.toml"
        rig.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=Bundle.paper().rig,
                                     units={"u": (1.0, -5.0)}))
        t0 = time.perf_counter()
        plan = make_plan(rig)
        write_plan(plan, Path(tmp) / "plan")
        total = time.perf_counter() - t0
        runs = [r for r in plan.runs if "y_ref" in r.frame and (not quick or r.experiment == "tracking")]
        messages = 4 * sum(len(r.frame) for r in runs)
        topic = "/rig/reference/position"

        def bulk() -> None:
            for r in runs:
                f = r.frame
                t_ns = 1_700_000_000_000_000_000 + np.round(f["t"].to_numpy() * 1e9).astype(np.int64)
                write_float64_topics(Path(tmp) / "bulk.mcap", t_ns, [topic, f"{topic}/v_ref", f"{topic}/a_ref",
                                     f"{topic}/j_ref"], [f[c].to_numpy() for c in ("y_ref", "v_ref", "a_ref", "j_ref")])

        fast = _best_of(bulk, 1 if quick else 3)
        t0 = time.perf_counter()
        for r in runs:
            _reference_mcap_by_mcap_ros2(Path(tmp) / "mcap_ros2.mcap", r.frame, topic)
        slow = time.perf_counter() - t0
    return [("plan_write_s", total), ("plan_reference_messages", float(messages)), ("plan_reference_mcap_s", fast),
            ("plan_reference_mcap_ros2_s", slow), ("plan_reference_speedup_vs_mcap_ros2", slow / fast)]
