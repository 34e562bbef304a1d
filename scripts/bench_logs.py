"""Benchmark: reading a 100 s, 1 kHz, six-topic ROS 2 rig log (600k messages).

Compares :func:`servopneu.identify.read_logs` (decode, map, check, align: the whole job)
with only looping over ``mcap``'s ``iter_decoded_messages`` with the ``mcap_ros2`` decoder
on the same file, in the same run. Run ``python scripts/bench_logs.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from servopneu.datasets.logformat import example_frame, ros2_rig_toml, write_ros2_log
from servopneu.identify import read_logs
from servopneu.identify.logs import inspect_logs

SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")


def _generic_loop(path: Path) -> int:
    count = 0
    with open(path, "rb") as fh:
        for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            count += 1
    return count


def bench_log_reading(duration_s: float = 100.0) -> list[tuple[str, float]]:
    """Write the log to a temporary directory, time both readers on it.

    Returns [("log_read_seconds", t_fast [s]), ("log_read_speedup_vs_mcap_ros2", t_generic / t_fast),
    ("log_inspect_json_seconds", the ``inspect --json`` document from the summary [s]),
    ("log_read_bag_seconds", the same log as a ROS 2 bag folder of three splits [s])].
    """
    with tempfile.TemporaryDirectory() as tmp:
        frame = example_frame(duration_s, 1000.0, seed=1)
        log = write_ros2_log(Path(tmp) / "rig.mcap", frame, seed=1)
        rig = Path(tmp) / "rig.toml"
        rig.write_text(ros2_rig_toml(SIGNALS))
        read_logs(log, rig)  # warm up imports and caches outside the timing
        t_fast = min(_timed(lambda: read_logs(log, rig)) for _ in range(3))
        start = time.perf_counter()
        count = _generic_loop(log)
        t_generic = time.perf_counter() - start
        assert count == 6 * round(duration_s * 1000.0), count
        t_inspect = min(_timed(lambda: inspect_logs(log, rig).document()) for _ in range(3))
        bag = Path(tmp) / "bag"
        bag.mkdir()
        third = len(frame) // 3
        for k, lo in enumerate(range(0, 3 * third, third)):
            part = frame.iloc[lo:lo + third if k < 2 else len(frame)].reset_index(drop=True)
            write_ros2_log(bag / f"bag_{k}.mcap", part, seed=1)
        t_bag = min(_timed(lambda: read_logs(bag, rig)) for _ in range(3))
    return [("log_read_seconds", t_fast), ("log_read_speedup_vs_mcap_ros2", t_generic / t_fast),
            ("log_inspect_json_seconds", t_inspect), ("log_read_bag_seconds", t_bag)]


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    for name, value in bench_log_reading():
        print(f"{name}: {value:.4g}")
