"""Reading rig logs (MCAP) into one SI frame per file.

Signals come from a rig file's ``[signals.*]`` mapping, or, for logs the workbench wrote
itself, from the layout embedded in the file (``servopneu.layout`` metadata, see
:mod:`servopneu.datasets.logformat`). Each signal is decoded (fast paths for the fixed
layouts, generic decoders otherwise), converted to SI (raw * scale + offset), checked
(time stamps, finiteness, plausibility of the unit), and all are put on one time base
(:mod:`.align`). Every problem is a :class:`LogError` naming the file, the signal and
topic, what was expected and what was found; times in those messages are [s] after the
file's first message.

Signals ``y``, ``p1``, ``p2``, ``u`` are required by default; an optional signal the rig file
maps but a log does not contain (its topic is absent or empty) is simply not in that log's frame
(``attrs["absent"]`` says why): one rig file serves every log of its rig (docs/reference/rig-file.md).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Collection, Sequence
from types import ModuleType
from typing import Any, overload

import numpy as np
import pandas as pd

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import did_you_mean
from servopneu.plant.rig import RigGeometry, check_rig_values

from . import signal_checks
from .align import ALIGN_METHODS, Aligned, Stream, choose_base
from .align import align as align_streams
from .chunked import Fallback, FieldRequest, IndexedLog, open_indexed, read_fields
from .container import McapData
from .decode import ChannelDecoder
from .errors import LogError, LogWarning, escape_control
from .rigfile import REQUIRED_SIGNALS, SIGNAL_NAMES, RigFile, SignalSpec, load_rig_file
from .sources import log_path, log_sources, read_source

PathLike = str | os.PathLike[str]


def as_rig_file(rig: RigFile | PathLike | None) -> RigFile | None:
    """A :class:`RigFile`, loading it if given as a path.

    Parameters
    ----------
    rig : a loaded rig file, a path to one, or None.

    Returns
    -------
    RigFile or None

    Raises
    ------
    RigFileError
        The path names a rig file that is not valid.
    InputError
        ``rig`` is neither.
    """
    if rig is None or isinstance(rig, RigFile):
        return rig
    if isinstance(rig, (str, os.PathLike)):
        return load_rig_file(rig)
    raise InputError(f"rig: expected a RigFile or a path to a rig file, found {type(rig).__name__}")


def split_rig(rig: RigFile | RigGeometry | PathLike | None) -> tuple[RigFile | None, RigGeometry | None]:
    """What a pipeline takes as ``rig``: a rig file (loaded or a path), a bare geometry, or None.

    Parameters
    ----------
    rig : a rig file (:class:`RigFile` or its path), a :class:`RigGeometry`, or None (logs that carry
        their rig, or frames with ``attrs["rig"]``).

    Returns
    -------
    tuple
        ``(rig_file, geometry)``: at most one of them is not None.

    Raises
    ------
    RigFileError
        The path names a rig file that is not valid.
    InputError
        ``rig`` is none of these.
    """
    if isinstance(rig, RigGeometry):
        return None, rig
    if rig is None or isinstance(rig, (RigFile, str, os.PathLike)):
        return as_rig_file(rig), None
    raise InputError(f"rig: expected a rig file (path or RigFile) or a RigGeometry, found {type(rig).__name__}")


def damage_summary(data: McapData | IndexedLog, where: str) -> str | None:
    """One line on what is damaged in a file and what is still readable.

    Parameters
    ----------
    data : the read file.
    where : names the file (``"log PATH"``).

    Returns
    -------
    str or None
        None if the file is intact.
    """
    if not data.damage:
        return None
    first = data.damage[0]
    readable = data.message_count
    more = f" (and {len(data.damage) - 1} more problems)" if len(data.damage) > 1 else ""
    if first.kind == "truncated":
        if data.data_end:
            what = f"{where}: the file is damaged after byte {first.offset} ({first.detail}), in its index " \
                   f"at the end; all {readable} messages are readable"
        else:
            what = f"{where}: the file is truncated: damaged after byte {first.offset} ({first.detail}); " \
                   f"{readable} messages are readable"
    else:
        lost = sum(d.messages_lost or 0 for d in data.damage)
        what = f"{where}: {first.detail}{more}; " + (f"{lost} messages lost, " if lost else "") + \
               f"{readable} messages readable in intact chunks"
        more = ""
    return what + more


def _channel_list(data: McapData | IndexedLog) -> str:
    """The topics of a log with type and count (one entry per topic and type, however many
    channels carry it)."""
    counts: dict[tuple[str, str], int] = {}
    for cid, channel in data.channels.items():
        schema = data.schema_of(cid)
        key = (channel.topic, schema.name if schema else channel.message_encoding)
        counts[key] = counts.get(key, 0) + data.count(cid)
    items = [f"{topic} ({kind}, {n} messages)" for (topic, kind), n in sorted(counts.items())]
    return escape_control(", ".join(items)) if items else "none"


def _logformat() -> ModuleType:
    # the layout spec lives in datasets.logformat, whose package pulls in the controller and
    # numba: imported when a log is read, not when servopneu.identify is
    from servopneu.datasets import logformat

    return logformat


def embedded_layout(metadata: dict[str, dict[str, str]], where: str) -> tuple[dict[str, SignalSpec], dict | None, dict | None] | None:
    """The workbench layout embedded in a log's metadata.

    Parameters
    ----------
    metadata : the log's MCAP metadata records (name -> str map).
    where : names the log in error messages (``"log PATH"``).

    Returns
    -------
    tuple or None
        (signals: name -> :class:`SignalSpec`, rig dict or None, experiment dict or None);
        None if the log has no ``servopneu.layout`` metadata.

    Raises
    ------
    LogError
        The layout metadata is malformed or newer than this reader.
    """
    logformat = _logformat()
    if logformat.METADATA_LAYOUT not in metadata:
        return None
    try:
        return _embedded_layout(metadata, where)
    except InputError as exc:
        raise LogError(str(exc)) from None


def _embedded_layout(metadata: dict[str, dict[str, str]], where: str) -> tuple[dict[str, SignalSpec], dict | None, dict | None]:
    logformat = _logformat()
    layout = logformat.decode_metadata(metadata[logformat.METADATA_LAYOUT], f"{where}: metadata {logformat.METADATA_LAYOUT}")
    if layout.get("format") != logformat.LAYOUT_FORMAT or not isinstance(layout.get("version"), int):
        raise LogError(f"{where}: metadata {logformat.METADATA_LAYOUT}: expected format {logformat.LAYOUT_FORMAT!r} "
                       f"with an integer version, found {layout}")
    if layout["version"] > logformat.LAYOUT_VERSION:
        raise LogError(f"{where}: layout version {layout['version']} is newer than this reader "
                       f"(version {logformat.LAYOUT_VERSION}); update servopneu")
    signals = {}
    for name, pair in dict(layout.get("signals", {})).items():
        if name not in SIGNAL_NAMES or not (isinstance(pair, list) and len(pair) == 2):
            raise LogError(f"{where}: metadata {logformat.METADATA_LAYOUT}: bad signal entry {name!r}: {pair!r}")
        signals[name] = SignalSpec(pair[0], pair[1])
    rig = experiment = None
    if logformat.METADATA_RIG in metadata:
        rig = logformat.decode_metadata(metadata[logformat.METADATA_RIG], f"{where}: metadata {logformat.METADATA_RIG}")
    if logformat.METADATA_EXPERIMENT in metadata:
        experiment = logformat.decode_metadata(metadata[logformat.METADATA_EXPERIMENT],
                                               f"{where}: metadata {logformat.METADATA_EXPERIMENT}")
    return signals, rig, experiment


def signal_mapping(data: McapData | IndexedLog, rigfile: RigFile | None, where: str
                   ) -> tuple[dict[str, SignalSpec], dict[str, float], dict[str, str], dict | None, str]:
    """(signals, rig values, their sources, experiment, where the mapping came from) for one log.

    Parameters
    ----------
    data : the read log.
    rigfile : the rig file, or None (the log must then carry the workbench layout).
    where : names the log in error messages.

    Returns
    -------
    tuple
        (signal name -> :class:`SignalSpec`, rig key -> value [SI] as the rig file's ``[rig]`` and the
        log's own ``servopneu.rig`` record state it (the file's keys win; nothing filled in), rig key ->
        where its value came from, experiment dict or None, a phrase naming where the mapping came from).

    Raises
    ------
    LogError
        No mapping (neither a rig file with ``[signals]`` nor embedded layout), or bad metadata.
    """
    logformat = _logformat()
    embedded = embedded_layout(data.metadata, where)
    experiment = embedded[2] if embedded else None
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    if embedded is not None:
        values = embedded_rig(embedded[1], where)
        sources = dict.fromkeys(values, f"{where}: metadata {logformat.METADATA_RIG}")
    if rigfile is not None:
        values.update(rigfile.rig_values)
        sources.update(dict.fromkeys(rigfile.rig_values, f"rig file {rigfile.path}"))
    if rigfile is not None and rigfile.signals:
        return dict(rigfile.signals), values, sources, experiment, f"rig file {rigfile.path}"
    if embedded is None:
        raise LogError(f"{where}: no signal mapping: the log has no {logformat.METADATA_LAYOUT} metadata (it was not "
                       f"written by the workbench) and no rig file with [signals.*] was given; pass --rig RIG.toml. "
                       f"Topics in the file: {_channel_list(data)}")
    return embedded[0], values, sources, experiment, f"layout {logformat.LAYOUT_FORMAT}/{logformat.LAYOUT_VERSION}"


def embedded_rig(rig_dict: dict | None, where: str) -> dict[str, float]:
    """The rig values of a log's ``servopneu.rig`` metadata.

    Parameters
    ----------
    rig_dict : the decoded metadata, or None.
    where : names the log in error messages.

    Returns
    -------
    dict
        rig key -> value [SI] as the metadata states them (nothing filled in; checked and plausible).

    Raises
    ------
    LogError
        A key or value of the metadata is not valid.
    """
    try:
        return check_rig_values(rig_dict or {}, f"{where}: metadata {_logformat().METADATA_RIG}", LogError)
    except InputError as exc:
        raise LogError(str(exc)) from None


def topic_channels(data: McapData | IndexedLog, topic: str) -> list[int]:
    """The channels carrying a topic.

    Parameters
    ----------
    data : the read log.
    topic : the topic name.

    Returns
    -------
    list of int
        Channel ids, sorted (a topic may have several channels).
    """
    return sorted(cid for cid, ch in data.channels.items() if ch.topic == topic)


def absent_reason(data: McapData | IndexedLog, spec: SignalSpec) -> str | None:
    """Why a mapped signal is not in a log.

    Parameters
    ----------
    data : the read log.
    spec : where the signal lives.

    Returns
    -------
    str or None
        "topic '...' is not in the file" or "topic '...' has no messages"; None if the log
        has messages on the signal's topic.
    """
    cids = topic_channels(data, spec.topic)
    if not cids:
        return f"topic {spec.topic!r} is not in the file"
    if not any(data.count(c) for c in cids):
        return f"topic {spec.topic!r} has no messages"
    return None


#: (values float64, time stamps int64 [ns]) of one channel's messages for a signal, in file order
Fetch = Callable[[int, SignalSpec, str], tuple[np.ndarray, np.ndarray]]


def _stream(data: McapData | IndexedLog, fetch: Fetch, name: str, spec: SignalSpec, where: str) -> Stream:
    """One signal, decoded, in SI, with its time stamps [ns]; checked."""
    label = f"{where}: {name} on {spec.topic}"
    cids = [c for c in topic_channels(data, spec.topic) if data.count(c)]
    times, values = [], []
    for cid in cids:
        v, t = fetch(cid, spec, label)
        values.append(v)
        times.append(t)
    t_ns = np.concatenate(times) if len(times) > 1 else times[0]
    raw = np.concatenate(values) if len(values) > 1 else values[0]
    del times, values
    if len(cids) > 1:  # several channels of one topic: one stream in time order
        order = np.argsort(t_ns, kind="stable")
        t_ns, raw = t_ns[order], raw[order]
    origin = data.start_ns() or 0
    problem = signal_checks.check_times(t_ns, origin) or signal_checks.check_finite(raw, t_ns, origin)
    if problem:
        raise LogError(f"{label}: {problem}")
    return Stream(name, spec.topic, t_ns, spec.to_si(raw))


def _whole_file_fetch(decoder: ChannelDecoder) -> Fetch:
    def fetch(cid: int, spec: SignalSpec, label: str) -> tuple[np.ndarray, np.ndarray]:
        try:
            return decoder.values(cid, spec.path), decoder.stamps(cid, spec.time, spec.time_path)
        except InputError as exc:
            raise LogError(f"{label} ({decoder.describe(cid)}): {exc}") from None

    return fetch


def _chunked_fetch(data: IndexedLog, specs: dict[str, SignalSpec], present: list[str], fast: bool) -> Fetch:
    """Read every column the signals need in one pass over the chunks (raises :class:`Fallback`)."""
    keys: dict[tuple, int] = {}  # a column read once however many signals share it
    requests: list[FieldRequest] = []
    for name in present:
        spec = specs[name]
        for cid in topic_channels(data, spec.topic):
            if data.count(cid):
                for key, request in (((cid, "values", spec.path.text), FieldRequest(cid, "values", path=spec.path)),
                                     ((cid, "stamps", spec.time), FieldRequest(cid, "stamps", spec.time, spec.time_path))):
                    if key not in keys:
                        keys[key] = len(requests)
                        requests.append(request)
    columns = read_fields(data, requests, fast=fast)

    def fetch(cid: int, spec: SignalSpec, label: str) -> tuple[np.ndarray, np.ndarray]:
        return columns[keys[(cid, "values", spec.path.text)]], columns[keys[(cid, "stamps", spec.time)]]

    return fetch


def _report(aligned: Aligned, specs: dict[str, SignalSpec], where: str) -> None:
    by_signal: dict[str, list[dict]] = {}
    for gap in aligned.gaps:
        by_signal.setdefault(gap["signal"], []).append(gap)
    for signal, gaps in by_signal.items():
        topic = gaps[0]["topic"]
        holes = [g for g in gaps if g["kind"] != "rate-change"]
        rates = [g for g in gaps if g["kind"] == "rate-change"]
        if holes:
            longest = max(holes, key=lambda g: g["duration"])
            rows = sum(g["rows_dropped"] for g in holes)
            warnings.warn(LogWarning(
                f"{where}: {signal} on {topic}: {len(holes)} gap(s) longer than 3 median periods "
                f"({holes[0]['period'] * 1e3:.3g} ms), the longest {longest['duration']:.4g} s from t = {longest['start']:.6g} s; "
                f"{rows} rows dropped, not interpolated" + _burst_hint(signal, specs[signal], len(holes))), stacklevel=4)
        if rates:
            r = rates[0]
            warnings.warn(LogWarning(
                f"{where}: {signal} on {topic}: the rate changes: period {r['local_period'] * 1e3:.3g} ms from "
                f"t = {r['start']:.6g} s to {r['end']:.6g} s against a median of {r['period'] * 1e3:.3g} ms"
                + (f" ({len(rates)} stretches)" if len(rates) > 1 else "")), stacklevel=4)


def _burst_hint(signal: str, spec: SignalSpec, gaps: int) -> str:
    # many short "gaps" in log times usually mean batched delivery, not lost samples
    if gaps < 20 or spec.time != "log_time":
        return ""
    return (f"; many gaps in log times often mean messages arrive in bursts: if they carry a header stamp, "
            f"set time = \"header.stamp\" in [signals.{signal}]")


def read_log(path: PathLike, rig: RigFile | PathLike | None = None, *, salvage: bool = False,
             require: Collection[str] = REQUIRED_SIGNALS, fast: bool = True, chunked: bool = True,
             align: str = "tick") -> pd.DataFrame:
    """Read one MCAP log into a frame: column ``t`` [s] and the signals in SI on one time base.

    Parameters
    ----------
    path : the log: an MCAP file, a ROS 1 bag (``.bag``), or a ROS 2 bag folder (``metadata.yaml`` and its
        ``.mcap`` or ``.db3`` splits, read as one log in time order, named by the folder; its
        ``metadata.yaml`` names it too).
    rig : a :class:`RigFile` or its path; its ``[signals.*]`` map the topics (needed unless
        the log was written by the workbench) and its ``[rig]`` wins over embedded metadata.
    salvage : read the readable part of a damaged file (with a :class:`LogWarning`) instead
        of raising :class:`LogError`.
    require : the signals the log must provide (default y, p1, p2, u; validation adds
        ``y_ref``). Any other signal the mapping names is read if the log has it and left
        out of the frame if its topic is not in the log or has no messages.
    fast : use the bulk decoders where the layout allows (False: generic decoders only).
    chunked : read an intact, indexed MCAP file chunk by chunk (:mod:`.chunked`; memory: the
        decoded columns and a few MB, not the file); False, or a bag folder, an unindexed or a
        damaged file: read the whole file at once. Both give the same frame.
    align : how signals on other topics are put on the base signal's times (:mod:`.align`):
        ``"tick"`` (row k holds control tick k of every topic published at the base rate with
        offsets under half a period; other topics held), ``"hold"`` (the last value at or before
        each base time, what a controller at the base rate saw) or ``"interpolate"`` (linear
        between the samples around it; rows without a sample after them are dropped).

    Returns
    -------
    pandas.DataFrame
        Columns ``t`` [s] (0 at the first row) and the signals present, in
        :data:`SIGNAL_NAMES` order: y [m], p1, p2, ps [Pa absolute], u [V], y_ref [m], T [K].
        ``attrs``: ``source`` (path), ``rig`` (the rig values the rig file's ``[rig]`` and the log's
        own record state, key -> SI value; a command resolves the rest with
        :func:`~.rig_resolution.resolve_rig`), ``rig_sources`` (key -> where it came from), ``experiment`` (dict or
        None), ``t0_ns`` (log time of t = 0 [ns]), ``sample_period`` [s], ``gaps`` (list of
        dicts with kind, signal, topic, start/end/duration [s], rows_dropped, period [s]),
        ``lags`` (per signal how it was placed, ``align``, and its ``median``/``min``/``max``
        offset after the row's time when paired, else the age of the held value [s]),
        ``signals`` (mapping used), ``absent`` (mapped optional signal -> why it is not in this
        log), ``base``, ``trimmed``, ``mapping`` (where the mapping came from), ``damage``
        (salvaged problems), ``align`` (the method).

    Raises
    ------
    LogError
        The file is not a readable MCAP log, is damaged (unless ``salvage``), has no mapping,
        lacks a signal of ``require``, or a signal fails its checks (times, finiteness,
        plausibility of its unit); the message names the file, signal, topic and what was found.
    RigFileError
        ``rig`` names a rig file that is not valid.
    """
    path = log_path(path)
    where = f"log {path}"
    rigfile = as_rig_file(rig)
    require = tuple(require)
    unknown = [s for s in require if s not in SIGNAL_NAMES]
    if unknown:
        raise InputError(f"require: unknown signal {unknown[0]!r}{did_you_mean(unknown[0], SIGNAL_NAMES)}; "
                         f"expected any of {', '.join(SIGNAL_NAMES)}")
    if align not in ALIGN_METHODS:
        raise InputError(f"align: expected one of {', '.join(map(repr, ALIGN_METHODS))}, found {align!r}")
    data: McapData | IndexedLog | None = open_indexed(path) if chunked and not path.is_dir() else None
    if data is None:
        data = read_source(path)
    problem = damage_summary(data, where)
    if problem:
        if data.message_count == 0:
            raise LogError(f"{problem}; nothing to salvage")
        if not salvage:
            raise LogError(f"{problem}; pass salvage=True (--salvage) to use them")
        warnings.warn(LogWarning(f"{problem}; salvaging them"), stacklevel=3)
    if data.message_count == 0:
        raise LogError(f"{where}: the log contains no messages (channels: {_channel_list(data)}); expected a recorded log")
    for problem in data.warnings if isinstance(data, McapData) else ():  # e.g. counts that differ from a bag's metadata
        warnings.warn(LogWarning(f"{where}: {problem}"), stacklevel=3)

    specs, rig_values, rig_sources, experiment, source = signal_mapping(data, rigfile, where)
    missing = [s for s in require if s not in specs]
    if missing:
        mapped = [s for s in SIGNAL_NAMES if s in specs]
        raise LogError(f"{where}: no {', '.join(missing)} signal: the {source} maps only {', '.join(mapped) or 'nothing'}; "
                       f"required: {', '.join(require)}")
    absent: dict[str, str] = {}
    for name in SIGNAL_NAMES:
        reason = absent_reason(data, specs[name]) if name in specs else None
        if reason is None:
            continue
        if name in require:
            if topic_channels(data, specs[name].topic):
                raise LogError(f"{where}: {name} on {specs[name].topic}: the topic has no messages; expected a recorded signal")
            raise LogError(f"{where}: signal {name}: {reason}; topics in the file: {_channel_list(data)}")
        absent[name] = reason  # optional and not in this log (e.g. y_ref in a valve test)
    present = [n for n in SIGNAL_NAMES if n in specs and n not in absent]
    if isinstance(data, IndexedLog):
        try:
            fetch = _chunked_fetch(data, specs, present, fast)
        except Fallback:  # damage or a decode error: the whole-file reader says what, as always
            return read_log(path, rigfile, salvage=salvage, require=require, fast=fast, chunked=False, align=align)
    else:
        fetch = _whole_file_fetch(ChannelDecoder(data, fast=fast))
    streams = {name: _stream(data, fetch, name, specs[name], where) for name in present}
    del fetch  # the decoded columns now live in the streams only
    origin = data.start_ns() or 0
    for name, stream in streams.items():
        spec = specs[name]
        problem = signal_checks.check_plausible(name, stream.values, spec.scale, spec.offset, rig_values, stream.t_ns, origin)
        if problem:
            raise LogError(f"{where}: {name} on {spec.topic}: {problem}")

    base = choose_base(streams, require)
    aligned = align_streams(streams, base, release=True, method=align)
    if len(aligned.t_ns) == 0:
        raise LogError(f"{where}: the signals never overlap in time: no base time ({base} on {specs[base].topic}) "
                       f"has a recent value of every other signal; time spans: "
                       + ", ".join(f"{n} {(s.t_ns[0] - origin) / 1e9:.6g}-{(s.t_ns[-1] - origin) / 1e9:.6g} s" for n, s in streams.items()))
    _report(aligned, specs, where)
    for note in aligned.notes:
        warnings.warn(LogWarning(f"{where}: {note}"), stacklevel=3)
    t0 = int(aligned.t_ns[0])
    np.divide(aligned.t_ns - t0, 1e9, out=aligned.block[0])
    # the block's rows are t and the streams in `present` order: the frame wraps it, no copy
    frame = pd.DataFrame(aligned.block.T, columns=["t", *streams], copy=False)
    frame.attrs.update({
        "source": str(path),
        "rig": rig_values,
        "rig_sources": rig_sources,
        "experiment": experiment,
        "t0_ns": t0,
        "sample_period": streams[base].period_ns / 1e9,
        "gaps": aligned.gaps,
        "lags": aligned.lags,
        "base": base,
        "trimmed": aligned.trimmed,
        "mapping": source,
        "signals": {n: _spec_dict(specs[n], streams[n]) for n in streams},
        "absent": absent,
        "damage": [d.detail for d in data.damage],
    })
    frame.attrs["align"] = align
    return frame


def _spec_dict(spec: SignalSpec, stream: Stream) -> dict[str, Any]:
    return {"topic": spec.topic, "field": spec.field, "scale": spec.scale, "offset": spec.offset, "time": spec.time,
            "messages": len(stream.t_ns), "period": stream.period_ns / 1e9}


def read_log_set(paths: Sequence[PathLike], rig: RigFile | PathLike | None = None, *, salvage: bool = False,
                 require: Collection[str] = REQUIRED_SIGNALS, fast: bool = True,
                 align: str = "tick") -> list[pd.DataFrame]:
    """:func:`read_log` for each path, the rig file loaded once.

    Parameters
    ----------
    paths : the logs (MCAP files, bag folders, ROS 1 bags; a single path is taken as a list
        of one); a folder of logs without bag metadata stands for its logs, in name order.
    rig, salvage, require, fast, align : as for :func:`read_log`.

    Returns
    -------
    list of pandas.DataFrame
        One frame per log, in the order given.

    Raises
    ------
    LogError, RigFileError
        As :func:`read_log`, for the first file that fails.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    rigfile = as_rig_file(rig)
    return [read_log(p, rigfile, salvage=salvage, require=require, fast=fast, align=align) for p in log_sources(paths)]


@overload
def read_logs(path_or_paths: PathLike, rig: RigFile | PathLike | None = ..., *, salvage: bool = ...,
              require: Collection[str] = ..., fast: bool = ..., align: str = ...) -> pd.DataFrame: ...
@overload
def read_logs(path_or_paths: Sequence[PathLike], rig: RigFile | PathLike | None = ..., *, salvage: bool = ...,
              require: Collection[str] = ..., fast: bool = ..., align: str = ...) -> list[pd.DataFrame]: ...


def read_logs(path_or_paths: PathLike | Sequence[PathLike], rig: RigFile | PathLike | None = None, *,
              salvage: bool = False, require: Collection[str] = REQUIRED_SIGNALS,
              fast: bool = True, align: str = "tick") -> pd.DataFrame | list[pd.DataFrame]:
    """Read MCAP rig logs: one path gives one frame (:func:`read_log`), a list gives a list.

    Parameters
    ----------
    path_or_paths : one MCAP log or bag folder, or a sequence of them.
    rig, salvage, require, fast, align : as for :func:`read_log`.

    Returns
    -------
    pandas.DataFrame or list of pandas.DataFrame
        See :func:`read_log`.

    Raises
    ------
    LogError, RigFileError
        As :func:`read_log`.
    """
    if isinstance(path_or_paths, (str, os.PathLike)):
        return read_log(path_or_paths, rig, salvage=salvage, require=require, fast=fast, align=align)
    return read_log_set(path_or_paths, rig, salvage=salvage, require=require, fast=fast, align=align)
