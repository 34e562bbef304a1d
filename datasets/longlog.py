"""Long ROS 2 rig logs for ingest benchmarks, written piece by piece in bounded memory.

:func:`write_long_ros2_log` writes what :func:`~servopneu.datasets.logformat.write_ros2_log`
writes (same topics, message types, schemas and rig file, :func:`long_log_rig_toml`), but for
any duration: an hour at 1 kHz on six topics is 21.6 million messages, which the frame-based
writer would need in memory (and in Python lists) at once. Here a piece of ``piece_s`` seconds
is synthesised, CDR-encoded with numpy (:mod:`.ros2cdr`) and written as chunks of its own
(:func:`~servopneu.identify.logs.mcapwrite.write_mcap`), then dropped.

The signals are plausible, not simulated (no plant): a 0.5 Hz sine trajectory with a small
tracking error, chamber pressures in antiphase, a supply pressure, a valve command, and
seeded Gaussian noise, as :func:`~servopneu.datasets.logformat.example_frame`. Each topic's
log time lags the sample stamp by its own seeded delay in ``[0, jitter_s)``, as a recorder
receiving several publishers would; messages are written in log-time order.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from mcap.records import Channel, Schema

from servopneu.identify.logs.mcapwrite import COMPRESSIONS, Messages, write_mcap
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number

from .logformat import DEFAULT_START_NS, MSGDEFS, ROS2_SIGNALS, example_signals, ros2_rig_toml
from .ros2cdr import encode_messages, message_layout

#: the six signals (and topics) of a long log, in writing order
LONG_LOG_SIGNALS: tuple[str, ...] = ("y", "p1", "p2", "ps", "u", "y_ref")



#: the synthetic signals at sample times ``t`` [s] with noise from ``rng`` (one generator for the example
#: frame and the long log): signal name (:data:`LONG_LOG_SIGNALS`) -> float64 array like ``t``
long_log_signals = example_signals


def write_long_ros2_log(
    path: str | os.PathLike[str],
    duration_s: float = 3600.0,
    rate_hz: float = 1000.0,
    *,
    seed: int = 0,
    piece_s: float = 10.0,
    jitter_s: float = 3e-4,
    compression: str = "zstd",
    chunk_size: int = 1024 * 1024,
    start_ns: int = DEFAULT_START_NS,
) -> Path:
    """Write a long six-topic ROS 2 rig log piece by piece (memory: one piece), atomically.

    Parameters
    ----------
    path : the MCAP file to write.
    duration_s : length of the log [s] (samples at ``k / rate_hz``, k = 0 .. duration * rate - 1).
    rate_hz : sample rate of every topic [Hz].
    seed : seeds the noise and the log-time delays (piece ``i`` uses ``default_rng([seed, i])``).
    piece_s : samples synthesised and written at a time [s].
    jitter_s : each message's log time lags its stamp by a delay in ``[0, jitter_s)`` [s];
        below the sample interval, so that messages never reorder.
    compression : chunk compression, ``"zstd"``, ``"lz4"`` or ``"none"``.
    chunk_size : uncompressed bytes per chunk [B].
    start_ns : log time of ``t = 0`` [ns since the Unix epoch].

    Returns
    -------
    Path
        ``path``; the file maps with :func:`long_log_rig_toml` and carries
        ``duration_s * rate_hz`` messages on each of the six topics.

    Raises
    ------
    InputError
        A parameter out of range or an unknown compression.
    """
    where = f"log {os.fspath(path)}"
    rate_hz = check_number(f"{where}: rate_hz", rate_hz, "Hz", lower=0.0, lower_open=True, upper=1e6)
    duration_s = check_number(f"{where}: duration_s", duration_s, "s", lower=0.0, lower_open=True)
    piece_s = check_number(f"{where}: piece_s", piece_s, "s", lower=0.0, lower_open=True)
    jitter_s = check_number(f"{where}: jitter_s", jitter_s, "s", lower=0.0, upper=1.0 / rate_hz, upper_open=True)
    if compression not in COMPRESSIONS:
        raise InputError(f"{where}: compression: expected one of {', '.join(COMPRESSIONS)}, found {compression!r}")
    total = int(round(duration_s * rate_hz))
    per_piece = max(1, int(round(piece_s * rate_hz)))
    layouts = {name: message_layout(name) for name in LONG_LOG_SIGNALS}
    period_ns = 1e9 / rate_hz

    datatypes = sorted({ROS2_SIGNALS[s].datatype for s in LONG_LOG_SIGNALS})
    schemas = [Schema(id=j + 1, name=d, encoding="ros2msg", data=MSGDEFS[d].encode()) for j, d in enumerate(datatypes)]
    channels = [Channel(id=i + 1, topic=ROS2_SIGNALS[s].topic, message_encoding="cdr",
                        schema_id=datatypes.index(ROS2_SIGNALS[s].datatype) + 1, metadata={})
                for i, s in enumerate(LONG_LOG_SIGNALS)]

    def pieces() -> Iterator[Messages]:
        for piece, k0 in enumerate(range(0, total, per_piece)):
            k = np.arange(k0, min(k0 + per_piece, total), dtype=np.int64)
            rng = np.random.default_rng([seed, piece])
            values = long_log_signals(k / rate_hz, rng)
            stamp_ns = np.round(k * period_ns).astype(np.int64) + np.int64(start_ns)
            sec, nanosec = stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000
            log_ns = [stamp_ns + np.floor(rng.uniform(0.0, jitter_s * 1e9, len(k))).astype(np.int64)
                      for _ in LONG_LOG_SIGNALS]
            blocks = [encode_messages(layouts[name], sec, nanosec, values[name]) for name in LONG_LOG_SIGNALS]
            times = np.concatenate(log_ns)
            order = np.argsort(times, kind="stable")  # a recorder writes in arrival order
            yield Messages.from_blocks(range(1, len(channels) + 1), blocks, order // len(k), order % len(k),
                                       times[order], sequence=k0 + order % len(k))

    return write_mcap(path, pieces(), schemas=schemas, channels=channels, profile="ros2",
                      library="servopneu longlog", compression=compression, chunk_size=chunk_size)


def long_log_rig_toml() -> str:
    """The rig-file text mapping a log of :func:`write_long_ros2_log` (the six ROS 2 topics).

    Returns
    -------
    str
        TOML text with one ``[signals.*]`` table per signal of :data:`LONG_LOG_SIGNALS`.
    """
    return ros2_rig_toml(LONG_LOG_SIGNALS)
