"""Writers of the workbench's MCAP logs: the workbench layout and ROS 2 style rig logs.

:func:`write_log` writes the workbench layout (``servopneu.log`` version 1: its topics, fields and
metadata records are specified in :mod:`servopneu.identify.logs.layout`, which the log reader
reads); :func:`write_ros2_log` writes what a ROS 2 rig records instead (CDR, one topic per sensor,
each with its own slightly jittered timestamps, no workbench metadata), and :func:`ros2_rig_toml`
the rig file that maps it. The layout's names (``LAYOUT_FORMAT``, ``METADATA_*``,
``ROS2_SIGNALS``, ``MSGDEFS``, ...) are importable from here too.

The data sets write logs with these; ``identify`` reads them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
from mcap.records import Channel, Schema
from mcap.well_known import MessageEncoding, SchemaEncoding

# the layout's names, importable from here as well
from servopneu.identify.logs.layout import (  # noqa: F401
    DEFAULT_START_NS,
    LAYOUT_FORMAT,
    LAYOUT_TOPICS,
    LAYOUT_VERSION,
    METADATA_EXPERIMENT,
    METADATA_LAYOUT,
    METADATA_RIG,
    MSGDEFS,
    ROS2_DEFAULT_UNITS,
    ROS2_SIGNALS,
    LayoutTopic,
    Ros2Signal,
    decode_metadata,
)
from servopneu.identify.logs.mcapwrite import Messages, write_mcap
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number
from servopneu.plant.rig import RigGeometry
from servopneu.plant.signals import SIGNAL_UNITS

from .ros2cdr import encode_messages, message_layout

_DESCRIPTIONS = MappingProxyType(
    {
        "y": "piston position [m], 0 at the chamber-1 end",
        "p1": "chamber 1 pressure [Pa absolute]",
        "p2": "chamber 2 pressure [Pa absolute]",
        "ps": "supply pressure [Pa absolute]",
        "u": "valve command [V] relative to the valve null",
        "y_ref": "reference position [m]",
        "T": "supply air temperature [K]",
    }
)


def encode_metadata(values: Mapping[str, Any], where: str) -> dict[str, str]:
    """JSON-encode each value of a mapping (MCAP metadata holds str -> str only; the inverse is
    :func:`~servopneu.identify.logs.layout.decode_metadata`)."""
    if not isinstance(values, Mapping):
        raise InputError(f"{where}: expected a mapping, found {type(values).__name__}")
    out: dict[str, str] = {}
    for key, value in values.items():
        if not isinstance(key, str):
            raise InputError(f"{where}: keys must be strings, found {key!r}")
        try:
            out[key] = json.dumps(value, default=_json_default, allow_nan=False, sort_keys=True)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}.{key}: expected a JSON-serialisable finite value, found {value!r} ({exc})") from None
    return out


def _json_default(value: Any) -> Any:
    # numpy scalars and arrays show up in experiment descriptions written by the data sets
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def json_schema(layout_topic: LayoutTopic, signals: tuple[str, ...]) -> bytes:
    """The ``jsonschema`` text of one workbench topic carrying ``signals``."""
    properties: dict[str, Any] = {
        "timestamp": {
            "type": "object",
            "title": "time",
            "description": "sample time (equals the message log_time)",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
            },
        }
    }
    for name in signals:
        properties[name] = {"type": "number", "description": _DESCRIPTIONS[name]}
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": layout_topic.schema_name,
        "type": "object",
        "properties": properties,
        "required": ["timestamp", *signals],
    }
    return json.dumps(schema, indent=1).encode()


def _check_frame(frame: pd.DataFrame, where: str, allow_nan: bool = False) -> tuple[np.ndarray, list[str]]:
    """Validate a signal frame; returns t [s] and the signal columns present, in layout order.
    ``allow_nan``: signal values (not t) may be non-finite, as a faulty sensor logs them."""
    if not isinstance(frame, pd.DataFrame):
        raise InputError(f"{where}: expected a pandas DataFrame, found {type(frame).__name__}")
    if "t" not in frame.columns:
        raise InputError(f"{where}: expected a column 't' [s]; found columns {list(map(str, frame.columns))}")
    unknown = [str(c) for c in frame.columns if c != "t" and c not in SIGNAL_UNITS]
    if unknown:
        raise InputError(f"{where}: unknown column {unknown[0]!r}; expected 't' and any of {list(SIGNAL_UNITS)}")
    signals = [name for name in SIGNAL_UNITS if name in frame.columns]
    if not signals:
        raise InputError(f"{where}: no signal columns; expected any of {list(SIGNAL_UNITS)}")
    if len(frame) == 0:
        raise InputError(f"{where}: the frame has no rows")
    t = frame["t"].to_numpy(dtype=float)
    for name in ["t"] if allow_nan else ["t", *signals]:
        values = frame[name].to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(f"{where}: column {name!r} has {int(bad.sum())} non-finite values, first at row {k}")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(f"{where}: column 't' must be strictly increasing; row {k + 1} has t = {t[k + 1]!r} after {t[k]!r}")
    return t, signals


def _times_ns(t: np.ndarray, start_ns: int, where: str) -> np.ndarray:
    """Sample times [s] -> log times [ns since the Unix epoch]."""
    ns = np.round(t * 1e9).astype(np.int64) + np.int64(start_ns)
    if ns[0] < 0:
        raise InputError(f"{where}: t[0] = {t[0]!r} s lies before the epoch (start_ns = {start_ns})")
    if len(ns) > 1 and not np.all(np.diff(ns) > 0):
        raise InputError(f"{where}: sample times closer than 1 ns cannot be logged")
    return ns


def write_log(
    path: str | os.PathLike[str],
    frame: pd.DataFrame,
    rig: RigGeometry,
    experiment: Mapping[str, Any],
    *,
    start_ns: int = DEFAULT_START_NS,
    chunk_size: int = 1024 * 1024,
) -> Path:
    """Write a workbench-layout MCAP log atomically and return its path.

    frame : columns ``t`` [s] (strictly increasing) and any of ``y`` [m], ``p1``, ``p2``,
        ``ps`` [Pa absolute], ``u`` [V], ``y_ref`` [m], ``T`` [K]; all finite.
    rig : the rig the log belongs to (stored as ``servopneu.rig`` metadata).
    experiment : what was run; must have a string ``kind`` (stored as ``servopneu.experiment``).
    start_ns : log time of ``t = 0`` [ns since the Unix epoch].
    chunk_size : uncompressed bytes per chunk [B].
    """
    where = f"log {os.fspath(path)}"
    t, signals = _check_frame(frame, where)
    if not isinstance(rig, RigGeometry):
        raise InputError(f"{where}: rig: expected a RigGeometry, found {type(rig).__name__}")
    if not isinstance(experiment, Mapping) or not isinstance(experiment.get("kind"), str):
        raise InputError(f"{where}: experiment: expected a mapping with a string 'kind', found {experiment!r}")
    experiment_meta = encode_metadata(experiment, f"{where}: experiment")
    ns = _times_ns(t, start_ns, where)
    sec = (ns // 1_000_000_000).tolist()
    nsec = (ns % 1_000_000_000).tolist()
    columns = {name: frame[name].to_numpy(dtype=float).tolist() for name in signals}

    topics = [(lt, tuple(s for s in lt.signals if s in columns)) for lt in LAYOUT_TOPICS]
    topics = [(lt, sigs) for lt, sigs in topics if sigs]
    layout = {
        "format": LAYOUT_FORMAT,
        "version": LAYOUT_VERSION,
        "signals": {s: [lt.topic, s] for lt, sigs in topics for s in sigs},
    }

    schemas = [Schema(id=j + 1, name=lt.schema_name, encoding=SchemaEncoding.JSONSchema, data=json_schema(lt, sigs))
               for j, (lt, sigs) in enumerate(topics)]
    channels = [Channel(id=j + 1, topic=lt.topic, message_encoding=MessageEncoding.JSON, schema_id=j + 1, metadata={})
                for j, (lt, _) in enumerate(topics)]
    # Interleave topics sample by sample, as a recorder would; dumps of a dict keeps
    # the float repr, so values round-trip exactly.
    dumps = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode
    payloads = []
    for k in range(len(ns)):
        stamp = {"sec": sec[k], "nsec": nsec[k]}
        for _, sigs in topics:
            message = {"timestamp": stamp}
            for s in sigs:
                message[s] = columns[s][k]
            payloads.append(dumps(message).encode())
    m = len(topics)
    messages = Messages.from_payloads(np.tile(np.arange(1, m + 1), len(ns)), payloads, np.repeat(ns, m),
                                      np.repeat(np.arange(len(ns)), m))
    metadata = [(METADATA_LAYOUT, encode_metadata(layout, where)),
                (METADATA_RIG, encode_metadata(rig.to_dict(), f"{where}: rig")),
                (METADATA_EXPERIMENT, experiment_meta)]
    return write_mcap(path, messages, schemas=schemas, channels=channels, profile="",
                      library=f"servopneu {LAYOUT_FORMAT}/{LAYOUT_VERSION}", metadata=metadata, chunk_size=chunk_size)


# --- ROS 2 style rig logs -------------------------------------------------------------------

def _ros2_units(units: Mapping[str, tuple[float, float]] | None, where: str) -> dict[str, tuple[float, float]]:
    merged = dict(ROS2_DEFAULT_UNITS)
    for name, pair in (units or {}).items():
        if name not in SIGNAL_UNITS:
            raise InputError(f"{where}: units: unknown signal {name!r}; expected any of {list(SIGNAL_UNITS)}")
        try:
            scale, offset = pair
        except (TypeError, ValueError):
            raise InputError(f"{where}: units[{name!r}]: expected (scale, offset), found {pair!r}") from None
        offset = check_number(f"{where}: units[{name!r}] offset", offset)
        if (scale := check_number(f"{where}: units[{name!r}] scale", scale)) == 0.0:
            raise InputError(f"{where}: units[{name!r}] scale: expected a finite non-zero number, found {scale!r}")
        merged[name] = (scale, offset)
    return merged


def _ros2_topics(topics: Mapping[str, str] | None, where: str) -> dict[str, str]:
    merged = {name: spec.topic for name, spec in ROS2_SIGNALS.items()}
    for name, topic in (topics or {}).items():
        if name not in ROS2_SIGNALS:
            raise InputError(f"{where}: topics: unknown signal {name!r}; expected any of {list(ROS2_SIGNALS)}")
        if not isinstance(topic, str) or not topic:
            raise InputError(f"{where}: topics[{name!r}]: expected a non-empty string, found {topic!r}")
        merged[name] = topic
    if len(set(merged.values())) != len(merged):
        raise InputError(f"{where}: topics: every signal needs its own topic, found {merged}")
    return merged


def _ros2_offsets(offsets_s: Mapping[str, float] | None, signals: list[str], start_ns: int, where: str) -> dict[str, int]:
    out = {}
    for name, value in (offsets_s or {}).items():
        if name not in signals:
            raise InputError(f"{where}: offsets_s: unknown signal {name!r}; expected any of {signals}")
        offset = check_number(f"{where}: offsets_s[{name!r}]", value, "s", lower=-start_ns / 1e9)
        out[name] = int(round(offset * 1e9))
    return out


def _ros2_kept(dropped: Mapping[str, Sequence[int]] | None, signals: list[str], n: int, where: str) -> dict[str, np.ndarray]:
    out = {}
    for name, rows in (dropped or {}).items():
        if name not in signals:
            raise InputError(f"{where}: dropped: unknown signal {name!r}; expected any of {signals}")
        index = np.asarray(rows)
        if index.ndim != 1 or (index.size and (index.dtype.kind not in "iu" or index.min() < 0 or index.max() >= n)):
            raise InputError(f"{where}: dropped[{name!r}]: expected sample indices in 0..{n - 1}, found {rows!r}")
        keep = np.ones(n, dtype=bool)
        keep[index] = False
        out[name] = np.flatnonzero(keep)
    return out


def write_ros2_log(
    path: str | os.PathLike[str],
    frame: pd.DataFrame,
    *,
    topics: Mapping[str, str] | None = None,
    jitter_s: float = 3e-4,
    seed: int = 0,
    units: Mapping[str, tuple[float, float]] | None = None,
    start_ns: int = DEFAULT_START_NS,
    chunk_size: int = 1024 * 1024,
    allow_nan: bool = False,
    offsets_s: Mapping[str, float] | None = None,
    dropped: Mapping[str, Sequence[int]] | None = None,
) -> Path:
    """Write ``frame`` as a ROS 2 rig would record it (CDR, the bytes ``mcap_ros2`` encodes), atomically.

    Each signal goes to its own topic (:data:`ROS2_SIGNALS`; ``topics`` overrides names):
    ``y`` as ``sensor_msgs/msg/JointState`` ``position[0]``, pressures as
    ``sensor_msgs/msg/FluidPressure``, ``u`` and ``y_ref`` as ``std_msgs/msg/Float64``,
    ``T`` as ``sensor_msgs/msg/Temperature`` [degC]. ``header.stamp`` is the sample time
    ``t`` [s] after ``start_ns``; each topic's ``log_time`` lags it by its own seeded uniform
    delay in ``[0, jitter_s)`` [s], as a recorder receiving several publishers would, plus the
    topic's constant offset ``offsets_s`` (a publisher that sends later in the control tick).
    units : per signal ``(scale, offset)`` of the raw unit written, SI = raw * scale + offset
        (default: identity, except T in degC).
    chunk_size : uncompressed bytes per chunk [B].
    allow_nan : let non-finite signal values through (a faulty sensor's log).
    offsets_s : per signal a constant added to every message's log time [s] (default 0;
        negative: the topic arrives before the sample time, ahead of the others).
    dropped : per signal the sample indices (rows of ``frame``) whose messages are not written,
        as a recorder that lost them (the jitter of the other messages stays as without).
    """
    where = f"log {os.fspath(path)}"
    t, signals = _check_frame(frame, where, allow_nan=allow_nan)
    topic_names = _ros2_topics(topics, where)
    unit_map = _ros2_units(units, where)
    jitter_s = check_number(f"{where}: jitter_s", jitter_s, "s", lower=0.0)
    if len(t) > 1 and jitter_s >= float(np.min(np.diff(t))):
        raise InputError(f"{where}: jitter_s = {jitter_s!r} s must stay below the sample interval "
                         f"({float(np.min(np.diff(t))):g} s) or messages would reorder")
    stamp_ns = _times_ns(t, start_ns, where)
    offset_ns = _ros2_offsets(offsets_s, signals, start_ns, where)
    kept = _ros2_kept(dropped, signals, len(t), where)
    rng = np.random.default_rng(seed)
    order_t, order_sig, order_k = [], [], []
    for i, name in enumerate(signals):
        delay = np.floor(rng.uniform(0.0, jitter_s * 1e9, size=len(t))).astype(np.int64)
        k = kept.get(name, np.arange(len(t), dtype=np.int64))
        order_t.append((stamp_ns + delay + offset_ns.get(name, 0))[k])
        order_sig.append(np.full(len(k), i, dtype=np.int64))
        order_k.append(k)
    all_t = np.concatenate(order_t)
    order = np.argsort(all_t, kind="stable")  # a recorder writes in arrival order
    # a topic's sequence counts its own messages as written
    sequence = np.concatenate([np.arange(len(k), dtype=np.int64) for k in order_k])[order]
    sec, nsec = stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000
    blocks = []
    for name in signals:
        scale, offset = unit_map.get(name, (1.0, 0.0))
        si = frame[name].to_numpy(dtype=float)
        blocks.append(encode_messages(message_layout(name), sec, nsec, si if (scale, offset) == (1.0, 0.0)
                                      else (si - offset) / scale))
    messages = Messages.from_blocks(range(1, len(signals) + 1), blocks, np.concatenate(order_sig)[order],
                                    np.concatenate(order_k)[order], all_t[order], sequence=sequence)
    datatypes = sorted({ROS2_SIGNALS[name].datatype for name in signals})
    schemas = [Schema(id=j + 1, name=d, encoding=SchemaEncoding.ROS2, data=MSGDEFS[d].encode())
               for j, d in enumerate(datatypes)]
    channels = [Channel(id=i + 1, topic=topic_names[name], message_encoding=MessageEncoding.CDR,
                        schema_id=datatypes.index(ROS2_SIGNALS[name].datatype) + 1, metadata={})
                for i, name in enumerate(signals)]
    return write_mcap(path, messages, schemas=schemas, channels=channels, profile="ros2",
                      library="servopneu datasets (ROS 2 rig log)", chunk_size=chunk_size)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value))
    return json.dumps(str(value))  # a JSON string is a valid TOML basic string


def ros2_rig_toml(
    signals: tuple[str, ...] | list[str] = ("y", "p1", "p2", "ps", "u", "y_ref"),
    *,
    rig: RigGeometry | None = None,
    topics: Mapping[str, str] | None = None,
    units: Mapping[str, tuple[float, float]] | None = None,
    controller: Mapping[str, Any] | None = None,
    time: str | None = None,
) -> str:
    """Rig-file text (docs/reference/rig-file.md) mapping a log written by :func:`write_ros2_log`
    with the same ``topics`` and ``units``; ``time = "header.stamp"`` maps header times."""
    where = "rig file"
    topic_names = _ros2_topics(topics, where)
    unit_map = _ros2_units(units, where)
    lines = ["# rig file written by servopneu.datasets.logformat.ros2_rig_toml", ""]
    if rig is not None:
        lines.append("[rig]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in rig.to_dict().items()]
        lines.append("")
    for name in signals:
        if name not in ROS2_SIGNALS:
            raise InputError(f"{where}: unknown signal {name!r}; expected any of {list(ROS2_SIGNALS)}")
        spec = ROS2_SIGNALS[name]
        lines += [f"[signals.{name}]", f"topic = {_toml_value(topic_names[name])}", f"field = {_toml_value(spec.field)}"]
        scale, offset = unit_map.get(name, (1.0, 0.0))
        if scale != 1.0:
            lines.append(f"scale = {_toml_value(scale)}")
        if offset != 0.0:
            lines.append(f"offset = {_toml_value(offset)}")
        if time is not None and spec.datatype != "std_msgs/msg/Float64":
            lines.append(f"time = {_toml_value(time)}")
        lines.append("")
    if controller is not None:
        lines.append("[controller]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in controller.items()]
        lines.append("")
    return "\n".join(lines)


def example_signals(t: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Plausible signals at sample times ``t`` [s] (not a simulation): a 0.5 Hz sine trajectory with a
    small tracking error, chamber pressures in antiphase, a supply pressure, a valve command, and
    seeded Gaussian noise from ``rng``.

    Parameters
    ----------
    t : sample times [s].
    rng : the noise generator (seeded by the caller).

    Returns
    -------
    dict
        y, p1, p2, ps, u, y_ref (SI: m, Pa absolute, V) -> float64 arrays like ``t``.
    """
    n = len(t)
    phase = 2 * np.pi * 0.5 * t
    y_ref = 0.5 + 0.3 * np.sin(phase)
    return {
        "y": y_ref - 0.002 * np.cos(phase) + rng.normal(0.0, 1e-5, n),
        "p1": 4.0e5 + 1.5e5 * np.sin(phase + 0.3) + rng.normal(0.0, 300.0, n),
        "p2": 4.0e5 - 1.5e5 * np.sin(phase + 0.3) + rng.normal(0.0, 300.0, n),
        "ps": 7.0e5 + rng.normal(0.0, 500.0, n),
        "u": 2.0 * np.cos(phase) + rng.normal(0.0, 0.01, n),
        "y_ref": y_ref,
    }


def example_frame(duration_s: float = 2.0, rate_hz: float = 1000.0, seed: int = 0) -> pd.DataFrame:
    """A plausible-looking signal frame for format tests and benchmarks (:func:`example_signals`).

    Columns t [s], y, y_ref [m], p1, p2, ps [Pa absolute], u [V]; seeded noise.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    return pd.DataFrame({"t": t, **example_signals(t, rng)})
