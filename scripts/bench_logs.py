"""Benchmark: reading a 100 s, 1 kHz, six-topic ROS 2 rig log (600k messages), and a long one; writing one.

Compares :func:`servopneu.identify.read_logs` (decode, map, check, align: the whole job)
with only looping over ``mcap``'s ``iter_decoded_messages`` with the ``mcap_ros2`` decoder,
and over its raw ``iter_messages`` (no decoding), on the same file, in the same run.

The long log (:func:`bench_long_log`; an hour, or 10 min with ``--quick``) is written piece by
piece (:mod:`servopneu.datasets.longlog`) and read in a fresh process, chunk by chunk and then
the whole file at once (``chunked=False``, the old way); each child reports its peak RSS
(``VmHWM`` of /proc/self/status: ``getrusage``'s ``ru_maxrss`` would include the forking
parent's, Linux keeps it across ``execve``), from which the peak of a child that only imports
what reading needs is subtracted. "Decoded" is what a reader must hold at the end: the frame's
columns plus one int64 time stamp per message read. Run ``python scripts/bench_logs.py [--quick]``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from servopneu.datasets.logformat import example_frame, ros2_rig_toml, write_ros2_log
from servopneu.datasets.longlog import long_log_rig_toml, write_long_ros2_log
from servopneu.identify import read_logs
from servopneu.identify.logs import inspect_logs

SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")


def _generic_loop(path: Path) -> int:
    count = 0
    with open(path, "rb") as fh:
        for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            count += 1
    return count


def _raw_loop(path: Path) -> int:
    count = 0
    with open(path, "rb") as fh:
        for _ in make_reader(fh).iter_messages():
            count += 1
    return count


def bench_log_reading(duration_s: float = 100.0) -> list[tuple[str, float]]:
    """Write the log to a temporary directory, time the readers on it.

    Returns [("log_read_seconds", t_fast [s]), ("log_read_speedup_vs_mcap_ros2", t_generic / t_fast),
    ("log_read_speedup_vs_mcap_raw", t_raw / t_fast: ``iter_messages`` without decoding),
    ("log_inspect_json_seconds", the ``inspect --json`` document from the summary [s]),
    ("log_read_bag_seconds", the same log as a ROS 2 bag folder of three splits [s]),
    ("log_read_db3_bag_seconds", ... as a SQLite3 bag [s]), ("log_read_ros1_bag_seconds", ... as a ROS 1 bag [s])].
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
        start = time.perf_counter()
        count = _raw_loop(log)
        t_raw = time.perf_counter() - start
        assert count == 6 * round(duration_s * 1000.0), count
        t_inspect = min(_timed(lambda: inspect_logs(log, rig).document()) for _ in range(3))
        bag = Path(tmp) / "bag"
        bag.mkdir()
        third = len(frame) // 3
        for k, lo in enumerate(range(0, 3 * third, third)):
            part = frame.iloc[lo:lo + third if k < 2 else len(frame)].reset_index(drop=True)
            write_ros2_log(bag / f"bag_{k}.mcap", part, seed=1)
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n"
                                           "  relative_file_paths: [bag_0.mcap, bag_1.mcap, bag_2.mcap]\n")
        t_bag = min(_timed(lambda: read_logs(bag, rig)) for _ in range(3))
        db3, ros1 = _rosbags_copies(log, Path(tmp))
        t_db3, t_ros1 = _timed(lambda: read_logs(db3, rig)), _timed(lambda: read_logs(ros1, rig))
    return [("log_read_seconds", t_fast), ("log_read_speedup_vs_mcap_ros2", t_generic / t_fast),
            ("log_read_speedup_vs_mcap_raw", t_raw / t_fast),
            ("log_inspect_json_seconds", t_inspect), ("log_read_bag_seconds", t_bag),
            ("log_read_db3_bag_seconds", t_db3), ("log_read_ros1_bag_seconds", t_ros1)]


def _ros2_log_by_mcap_ros2(path: Path, frame, seed: int) -> None:
    """The frame written message by message through ``mcap_ros2``'s writer (the baseline): the messages
    :func:`write_ros2_log` writes (topics, types, stamps; log times in time order), encoded one by one."""
    import numpy as np
    from mcap_ros2.writer import Writer as Ros2Writer

    from servopneu.datasets.logformat import DEFAULT_START_NS, MSGDEFS, ROS2_SIGNALS

    rng = np.random.default_rng(seed)
    stamp = np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS
    order = []
    for i in range(len(SIGNALS)):
        log_ns = stamp + np.floor(rng.uniform(0.0, 3e5, len(stamp))).astype(np.int64)
        order += [(int(t), i, k) for k, t in enumerate(log_ns)]
    order.sort()
    values = [frame[name].to_numpy().tolist() for name in SIGNALS]
    with open(path, "wb") as fh:
        writer = Ros2Writer(fh)
        schemas = {d: writer.register_msgdef(d, MSGDEFS[d]) for d in {ROS2_SIGNALS[n].datatype for n in SIGNALS}}
        for t, i, k in order:
            spec = ROS2_SIGNALS[SIGNALS[i]]
            header = {"stamp": {"sec": int(stamp[k] // 10**9), "nanosec": int(stamp[k] % 10**9)},
                      "frame_id": spec.frame_id}
            value = values[i][k]
            message = ({"header": header, "name": ["piston"], "position": [value], "velocity": [], "effort": []}
                       if spec.datatype == "sensor_msgs/msg/JointState" else
                       {"header": header, "fluid_pressure": value, "variance": 0.0}
                       if spec.datatype == "sensor_msgs/msg/FluidPressure" else {"data": value})
            writer.write_message(spec.topic, schemas[spec.datatype], message, log_time=t, publish_time=t, sequence=k)
        writer.finish()


def bench_log_writing(duration_s: float = 100.0) -> list[tuple[str, float]]:
    """:func:`write_ros2_log` (messages laid out in bulk) against the same messages through ``mcap_ros2``'s
    per-message writer, on a six-topic 1 kHz frame of ``duration_s``.

    Returns [("log_write_ros2_seconds", t_bulk [s]), ("log_write_ros2_mcap_ros2_seconds", t_baseline [s]),
    ("log_write_speedup_vs_mcap_ros2", t_baseline / t_bulk)].
    """
    with tempfile.TemporaryDirectory() as tmp:
        frame = example_frame(duration_s, 1000.0, seed=1)
        t_bulk = min(_timed(lambda: write_ros2_log(Path(tmp) / "bulk.mcap", frame, seed=1)) for _ in range(3))
        t_base = _timed(lambda: _ros2_log_by_mcap_ros2(Path(tmp) / "mcap_ros2.mcap", frame, seed=1))
    return [("log_write_ros2_seconds", t_bulk), ("log_write_ros2_mcap_ros2_seconds", t_base),
            ("log_write_speedup_vs_mcap_ros2", t_base / t_bulk)]


def _rosbags_copies(log: Path, tmp: Path) -> tuple[Path, Path]:
    """The log's messages as a ROS 2 SQLite3 bag and as a ROS 1 bag (CDR converted to ROS 1),
    both written by rosbags."""
    from rosbags.rosbag1 import Writer as Ros1Writer
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ros1, ros2 = get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)
    db3, bag = tmp / "db3_bag", tmp / "rig.bag"
    with open(log, "rb") as fh, Writer(db3, version=8, storage_plugin=StoragePlugin.SQLITE3) as w2, Ros1Writer(bag) as w1:
        connections: dict[str, tuple] = {}
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if channel.topic not in connections:
                connections[channel.topic] = (w2.add_connection(channel.topic, schema.name, typestore=ros2),
                                              w1.add_connection(channel.topic, schema.name, typestore=ros1))
            c2, c1 = connections[channel.topic]
            w2.write(c2, message.log_time, message.data)
            w1.write(c1, message.log_time, ros2.cdr_to_ros1(message.data, schema.name))
    return db3, bag


#: a child process: import what reading needs, read (unless "imports"), report peak RSS [byte] as JSON
_CHILD = """
import json, resource, sys, time
import mcap_ros2.decoder, zstandard, lz4.frame
import servopneu.datasets.logformat
from servopneu.identify.logs.reader import read_log
out = {}
if sys.argv[1] != "imports":
    start = time.perf_counter()
    frame = read_log(sys.argv[2], sys.argv[3], chunked=sys.argv[1] == "chunked")
    out["seconds"] = time.perf_counter() - start
    out["frame_bytes"] = int(frame.memory_usage(index=False).sum())
    out["stamp_bytes"] = 8 * sum(s["messages"] for s in frame.attrs["signals"].values())
    out["rows"] = len(frame)
# VmHWM: this process image's peak RSS; ru_maxrss would also count the forking parent's
# (Linux keeps the maximum across execve)
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")]
out["peak_rss"] = int(hwm[0].split()[1]) * 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps(out))
"""


def _child(mode: str, log: Path, rig: Path) -> dict:
    result = subprocess.run([sys.executable, "-c", _CHILD, mode, str(log), str(rig)], check=True,
                            capture_output=True, text=True)
    return json.loads(result.stdout.splitlines()[-1])


def bench_long_log(duration_s: float = 3600.0, whole_file: bool = True) -> list[tuple[str, float]]:
    """Write a long six-topic 1 kHz ROS 2 log, read it in fresh processes, report time and memory.

    Returns ``longlog_<N>s_*`` figures (N: the log's duration [s]): ``write_seconds``,
    ``messages``, ``file_mb``, ``read_seconds``, ``peak_mb`` (peak RSS above the import-only
    child [MB]), ``decoded_mb``, ``peak_over_decoded`` (target <= 2), ``peak_over_frame`` (against
    the frame's columns alone) and, if ``whole_file``, ``whole_file_read_seconds`` and
    ``whole_file_peak_mb`` for the whole-file reader on the same log.
    """
    name = f"longlog_{duration_s:.0f}s"
    mb = 1e-6
    with tempfile.TemporaryDirectory() as tmp:
        log, rig = Path(tmp) / "long.mcap", Path(tmp) / "rig.toml"
        rig.write_text(long_log_rig_toml())
        t_write = _timed(lambda: write_long_ros2_log(log, duration_s, seed=1))
        base = _child("imports", log, rig)["peak_rss"]
        new = _child("chunked", log, rig)
        decoded = new["frame_bytes"] + new["stamp_bytes"]
        peak = new["peak_rss"] - base
        out = [(f"{name}_write_seconds", t_write), (f"{name}_messages", new["stamp_bytes"] / 8),
               (f"{name}_file_mb", log.stat().st_size * mb), (f"{name}_read_seconds", new["seconds"]),
               (f"{name}_peak_mb", peak * mb), (f"{name}_decoded_mb", decoded * mb),
               (f"{name}_peak_over_decoded", peak / decoded), (f"{name}_peak_over_frame", peak / new["frame_bytes"])]
        if whole_file:
            old = _child("whole", log, rig)
            out += [(f"{name}_whole_file_read_seconds", old["seconds"]),
                    (f"{name}_whole_file_peak_mb", (old["peak_rss"] - base) * mb)]
    return out


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    quick = "--quick" in sys.argv[1:]
    for name, value in (bench_log_reading(20.0 if quick else 100.0) + bench_log_writing(20.0 if quick else 100.0)
                        + bench_long_log(600.0 if quick else 3600.0)):
        print(f"{name}: {value:.4g}", flush=True)
