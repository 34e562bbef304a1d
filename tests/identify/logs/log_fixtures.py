"""Shared helpers and constants of the log tests (small synthetic logs, every RNG seeded).

A uniquely named module (not ``conftest``), so that ``from log_fixtures import ...`` cannot pick up
another test folder's conftest.py; the fixtures themselves are in this folder's conftest.py."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mcap.writer import CompressionType, IndexType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from servopneu.datasets.logformat import DEFAULT_START_NS

DURATION = 3.0
RATE = 1000.0
SIGNALS = ("y", "p1", "p2", "ps", "u", "y_ref")

POINT_STAMPED = """std_msgs/Header header
geometry_msgs/Point point
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def rig_toml(tmp_path: Path, text: str, name: str = "rig.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def write_ros2_streams(path: Path, streams: list[tuple[str, str, str, list[int], list[Any]]],
                       in_time_order: bool = True) -> Path:
    """A ROS 2 log from explicit streams: (topic, datatype, msgdef, log times [ns], messages),
    written in log-time order (else sample by sample, whatever the times say)."""
    events = [(t, k, i) for k, (_, _, _, times, _) in enumerate(streams) for i, t in enumerate(times)]
    events.sort(key=(lambda e: e) if in_time_order else (lambda e: (e[2], e[1])))
    with open(path, "wb") as fh:
        writer = Ros2Writer(fh)
        schemas = {}
        for topic, datatype, msgdef, _, _ in streams:
            if datatype not in schemas:
                schemas[datatype] = writer.register_msgdef(datatype, msgdef)
        for t, k, i in events:
            topic, datatype, _, _, messages = streams[k]
            writer.write_message(topic, schemas[datatype], messages[i], log_time=t, publish_time=t)
        writer.finish()
    return path


def write_json_streams(path: Path, streams: dict[str, tuple[list[int], list[dict]]], *,
                       compression: CompressionType = CompressionType.ZSTD, chunked: bool = True,
                       indexed: bool = True, chunk_size: int = 64 * 1024, publish_lead_ns: int = 0) -> Path:
    """A JSON-encoded log from explicit streams: topic -> (log times [ns], messages);
    publish times lead log times by ``publish_lead_ns``."""
    events = sorted((t, topic, i) for topic, (times, _) in streams.items() for i, t in enumerate(times))
    with open(path, "wb") as fh:
        writer = Writer(fh, compression=compression, use_chunking=chunked, chunk_size=chunk_size,
                        index_types=IndexType.ALL if indexed else IndexType.NONE)
        writer.start()
        ids = {}
        for topic in streams:
            schema = writer.register_schema(topic.strip("/"), "jsonschema", b'{"type": "object"}')
            ids[topic] = writer.register_channel(topic, "json", schema)
        for t, topic, i in events:
            writer.add_message(ids[topic], t, json.dumps(streams[topic][1][i]).encode(), t - publish_lead_ns)
        writer.finish()
    return path


def frame_streams(frame: pd.DataFrame, drop: dict[str, tuple[float, float]] | None = None) -> dict[str, tuple[list[int], list[dict]]]:
    """One JSON topic per signal (/x/<name>, field "v"), optionally without messages of a
    signal in a time window [s]."""
    ns = (np.round(frame["t"].to_numpy() * 1e9).astype(np.int64) + DEFAULT_START_NS)
    out = {}
    for name in SIGNALS:
        keep = np.ones(len(frame), bool)
        if drop and name in drop:
            lo, hi = drop[name]
            keep &= ~((frame["t"] > lo) & (frame["t"] < hi)).to_numpy()
        out[f"/x/{name}"] = (ns[keep].tolist(), [{"v": v} for v in frame[name].to_numpy()[keep].tolist()])
    return out


def json_rig_text(signals: tuple[str, ...] = SIGNALS, **overrides: str) -> str:
    lines = []
    for name in signals:
        lines += [f"[signals.{name}]", f'topic = "/x/{name}"', 'field = "v"']
        if name in overrides:
            lines.append(overrides[name])
    return "\n".join(lines) + "\n"
