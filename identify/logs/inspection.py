"""``identify inspect``: what is in each log, and which signals map where.

Per file: size, profile, metadata (layout, experiment), every topic with schema, encoding,
message count, rate and time span (from the summary index, fast, once it passes cheap
consistency checks against itself: else from a full scan, saying why), then the signal mapping
(from the rig file or the embedded layout) with a check that each mapped field exists in
the topic's first message, and what is missing. ``check=True`` also reads each log in full
(:func:`~.reader.read_log`) and reports rows, rate and gaps, or the error.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from servopneu.plant.errors import InputError
from servopneu.plant.json_values import json_ready

from .decode import DECODER_ERRORS, make_decoder, stamp_ns
from .errors import LogError, LogWarning, escape_control
from .fieldpath import list_fields
from .reader import PathLike, as_rig_file, damage_summary, embedded_layout, embedded_rig, read_log
from .rig_resolution import stated_summary
from .rigfile import REQUIRED_SIGNALS, SIGNAL_NAMES, RigFile, SignalSpec
from .sources import log_path, log_sources, read_source
from .summary import ChunkDamage, Overview, first_payload, overview_of, read_overview
from .summary_check import check_summary

_OPTIONAL_FALLBACK = MappingProxyType({
    "ps": "the rig's supply_pressure is used",
    "y_ref": "validation replays need it",
    "T": "the rig's temperature is used",
})


def _size(n: int) -> str:
    for unit, factor in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= factor:
            return f"{n / factor:.3g} {unit}"
    return f"{n} B"


def _table(rows: list[list[str]], indent: str = "  ") -> list[str]:
    rows = [[escape_control(c) for c in r] for r in rows]  # topic names come from the file
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return [indent + "  ".join(c.ljust(w) if k < len(r) - 1 else c for k, (c, w) in enumerate(zip(r, widths))).rstrip()
            for r in rows]


def _field_status(overview: Overview, spec: SignalSpec) -> str:
    topics = [t for t in overview.topics if t.channel.topic == spec.topic]
    if not topics:
        return "MISSING: topic not in the file"
    count = sum(t.count for t in topics)
    if count == 0:
        return "MISSING: the topic has no messages"
    topic = min((t for t in topics if t.count), key=lambda t: t.first_ns if t.first_ns is not None else 0)
    if topic.undecodable:
        return f"UNDECODABLE: {topic.undecodable}"
    try:
        payload = first_payload(overview, topic.channel.id)
        if payload is None:
            return f"ok? ({count} messages; field not checked: no index)"
        message = make_decoder(topic.channel, topic.schema)(payload)
    except ChunkDamage:
        raise  # the file is damaged, not the signal: inspect_log scans it
    except InputError as exc:  # the report already names the log
        return f"UNREADABLE: {str(exc).removeprefix(f'log {overview.path}: ')}"
    except DECODER_ERRORS as exc:  # a decoder failing on the first message is what we report here
        return f"UNREADABLE: first message does not decode ({exc})"
    try:
        value = spec.path.resolve(message)
    except InputError as exc:
        return f"MISSING FIELD: {exc}; fields: {', '.join(list_fields(message))}"
    if not isinstance(value, (int, float)):
        return f"NOT A NUMBER: {spec.field} is {type(value).__name__}; fields: {', '.join(list_fields(message))}"
    if spec.time_path is not None:  # the reader takes this signal's times from the message
        try:
            stamp_ns(spec.time_path.resolve(message), spec.time_path)
        except InputError as exc:
            return f"UNUSABLE TIME: {exc}"
    rate = f", {topic.rate_hz:.4g} Hz" if topic.rate_hz and len(topics) == 1 else ""
    return f"ok ({count} messages{rate})"


def _mapping(overview: Overview, rigfile: RigFile | None, where: str) -> tuple[dict[str, SignalSpec] | None, str, list[str]]:
    """(signals or None, what mapped them, notes on rig and experiment)."""
    notes = []
    embedded = embedded_layout(overview.metadata, where)
    if embedded is not None:
        _, rig_dict, experiment = embedded
        if experiment:
            notes.append("experiment: " + _experiment_summary(experiment))
        if rigfile is None or "rig" not in rigfile.sections:
            notes.append(f"rig: embedded ({stated_summary(embedded_rig(rig_dict, where))})")
    if rigfile is not None and ("rig" in rigfile.sections or embedded is None):
        notes.append(f"rig: from rig file {rigfile.path} ({stated_summary(rigfile.rig_values)})")
    if rigfile is not None and rigfile.signals:
        return dict(rigfile.signals), f"rig file {rigfile.path}", notes
    if embedded is not None:
        return embedded[0], "the embedded servopneu.log layout", notes
    return None, "", notes


def _experiment_summary(experiment: dict) -> str:
    """One readable line: the scalar fields, and lists or tables only by their size (the full
    record is in ``read_logs(...).attrs["experiment"]``)."""
    parts = []
    for key, value in experiment.items():
        if isinstance(value, dict):
            parts.append(f"{key}: {{{len(value)} keys}}")
        elif isinstance(value, list) and (len(value) > 4 or any(isinstance(v, (dict, list)) for v in value)):
            parts.append(f"{key}: [{len(value)} entries]")
        else:
            parts.append(f"{key}={value}")
    return ", ".join(parts)


#: the ``format`` of the ``identify inspect --json`` document (docs/reference/inspect-json.md)
JSON_FORMAT = "servopneu.inspect/1"


class Report(str):
    """An inspection report: the text, plus ``problems`` — what stops the log from being used
    (required signals that do not map, a failed ``--check``); the command exits 2 if any —
    and ``logs``, the per-log entries of the ``--json`` document (:meth:`document`)."""

    problems: tuple[str, ...] = ()
    logs: tuple[dict[str, Any], ...] = ()

    @classmethod
    def of(cls, lines: list[str], problems: list[str], logs: Sequence[dict[str, Any]] = ()) -> Report:
        report = cls("\n".join(lines))
        report.problems = tuple(problems)
        report.logs = tuple(logs)
        return report

    def document(self) -> dict[str, Any]:
        """The ``identify inspect --json`` document.

        Returns
        -------
        dict
            ``{"format": "servopneu.inspect/1", "logs": [{"path", "size", "messages",
            "topics": [{"topic", "schema", "schema_encoding", "message_encoding",
            "messages", "first_log_time", "last_log_time", "undecodable"}], "signals",
            "problems", "warnings"}]}``: times are the file's integer log times [ns],
            ``schema`` is None (null) for a schemaless channel, ``path`` as given; one entry
            per topic (its channels counted together); ``undecodable`` says why a topic's
            messages cannot be decoded (None: nothing known against them); ``warnings`` what
            the reader found amiss (a count that differs from a bag's metadata.yaml); JSON values
            only (:func:`~servopneu.plant.json_values.json_ready`).
        """
        return json_ready({"format": JSON_FORMAT, "logs": [dict(log) for log in self.logs]}, "inspect")


def _topics_json(overview: Overview) -> list[dict[str, Any]]:
    return [{"topic": t.channel.topic,
             "schema": t.schema.name if t.schema is not None else None,
             "schema_encoding": t.schema.encoding if t.schema is not None else None,
             "message_encoding": t.channel.message_encoding,
             "messages": t.count, "first_log_time": t.first_ns, "last_log_time": t.last_ns,
             "undecodable": t.undecodable}
            for t in sorted(overview.topics, key=lambda t: (t.channel.topic, t.channel.id))]


def failed_log_json(path: PathLike, error: str) -> dict[str, Any]:
    """The ``--json`` entry of a log that cannot be inspected at all.

    Parameters
    ----------
    path : the log, as given.
    error : the one-line error.

    Returns
    -------
    dict
        ``messages`` None, no topics, signals or warnings, ``problems`` ``[error]``.
    """
    try:
        size: int | None = os.path.getsize(path)
    except OSError:
        size = None
    return {"path": str(path), "size": size, "messages": None, "topics": [], "signals": {}, "problems": [error],
            "warnings": []}


def _overview(path: Path) -> tuple[Overview, str]:
    """The file's overview, and why its summary index was not used ("" if it was, or if
    there is none): a summary that contradicts itself is not reported from, the file is
    scanned instead."""
    found, bounds = check_summary(path)
    if not found:
        overview = read_overview(path)
        if overview.source != "summary" or bounds is None:
            return overview, ""
        lo, hi = bounds
        found = [f"{t.channel.topic}: message index log times {t.first_ns}-{t.last_ns} ns outside the chunks' "
                 f"{lo}-{hi} ns" for t in overview.topics
                 if t.first_ns is not None and t.last_ns is not None and (t.first_ns < lo or t.last_ns > hi)]
        if not found:
            return overview, ""
    more = f" (and {len(found) - 2} more)" if len(found) > 2 else ""
    return overview_of(read_source(path)), "; ".join(found[:2]) + more


def inspect_log(path: PathLike, rig: RigFile | PathLike | None = None, *, salvage: bool = False,
                check: bool = False) -> Report:
    """The report of one log (see the module docstring).

    Parameters
    ----------
    path : the MCAP log, or a ROS 2 bag folder (its splits read as one log).
    rig : a :class:`RigFile` or its path (maps the signals of logs the workbench did not write).
    salvage : report the readable part of a damaged file instead of raising.
    check : also read the log in full (:func:`~.reader.read_log`) and report rows, rate, gaps
        or the error.

    Returns
    -------
    Report
        The text; ``problems`` lists what stops the log from being used (a required signal
        that does not map or read, a failed check). A mapped optional signal the log lacks is
        noted as "not in this log" and is no problem.

    Raises
    ------
    LogError
        The file is not a readable MCAP log, or is damaged and ``salvage`` is False.
    RigFileError
        ``rig`` names a rig file that is not valid.
    """
    given = str(path)
    path = log_path(path)
    rigfile = as_rig_file(rig)
    overview, inconsistent = _overview(path)
    try:
        return _inspect(given, path, overview, inconsistent, rigfile, salvage, check)
    except ChunkDamage as exc:
        if overview.data is not None:
            raise  # cannot happen: a scanned overview reads no chunk again
        # the summary pointed at a damaged chunk: the full scan says what is damaged and readable
        reason = str(exc).removeprefix(f"log {path}: ")
        return _inspect(given, path, overview_of(read_source(path)), reason, rigfile, salvage, check)


def _inspect(given: str, path: Path, overview: Overview, inconsistent: str, rigfile: RigFile | None, salvage: bool,
             check: bool) -> Report:
    where = f"log {path}"
    entry: dict[str, Any] = {"path": given, "size": overview.file_size, "messages": overview.message_count,
                             "topics": _topics_json(overview), "signals": {}, "problems": [], "warnings": []}
    if overview.data is not None:
        problem = damage_summary(overview.data, where)
        if problem and not salvage:
            raise LogError(f"{problem}; pass --salvage to inspect the readable part")
    lines = [f"{where}: {overview.kind}, {_size(overview.file_size)}, profile {overview.profile or '-'!r}, "
             f"library {overview.library or '-'!r}"]
    start, end = overview.start_ns(), overview.end_ns()
    span = f", {(end - start) / 1e9:.6g} s" if start is not None and end is not None else ""
    how = ("read from the summary index, chunks not verified: --check reads them" if overview.source == "summary"
           else f"summary index inconsistent: {inconsistent}; read by a full scan" if inconsistent
           else "read in full" if not overview.kind.endswith("MCAP file")  # bags have no summary to use
           else "read by a full scan: the file has no usable summary index")
    topic_names = {t.channel.topic for t in overview.topics}
    lines.append(f"  {overview.message_count} messages on {len(topic_names)} topic{'s' if len(topic_names) != 1 else ''}"
                 f"{span} ({how})")
    if overview.data is not None:
        lines += [f"  {note}" for note in overview.data.notes]
    if overview.data is not None and overview.data.damage:
        lines.append(f"  DAMAGED: {damage_summary(overview.data, where)[len(where) + 2:]}")
    entry["warnings"] = list(overview.data.warnings) if overview.data is not None else []
    lines += [f"  WARNING: {w}" for w in entry["warnings"]]
    signals, source, notes = _mapping(overview, rigfile, where)
    lines += [f"  {note}" for note in notes]

    rows = [["topic", "schema", "encoding", "messages", "rate [Hz]", "span [s]"]]
    for t in sorted(overview.topics, key=lambda t: t.channel.topic):
        rate = f"{t.rate_hz:.4g}" if t.rate_hz else "-"
        tspan = (f"{(t.first_ns - start) / 1e9:.3f}-{(t.last_ns - start) / 1e9:.3f}"
                 if t.first_ns is not None and start is not None else "-")
        schema = f"{t.schema.name} ({'UNDECODABLE' if t.undecodable else t.schema.encoding})" if t.schema is not None else "-"
        rows.append([t.channel.topic, schema, t.channel.message_encoding, str(t.count), rate, tspan])
    lines += _table(rows)
    lines += [f"  {t.channel.topic}: undecodable: {t.undecodable}" for t in overview.topics if t.undecodable]

    if signals is None:
        lines.append("  signals: no mapping: the log has no servopneu.layout metadata; pass --rig RIG.toml with [signals.*]")
        # listing the topics to write a rig file from is what inspect is for
        return Report.of([escape_control(x) for x in lines], [], [entry])
    lines.append(f"  signals (mapped by {source}):")
    rows, missing = [], []
    for name in SIGNAL_NAMES:
        spec = signals.get(name)
        if spec is None:
            status = "required, NOT MAPPED" if name in REQUIRED_SIGNALS else \
                f"not mapped (optional{'; ' + _OPTIONAL_FALLBACK[name] if name in _OPTIONAL_FALLBACK else ''})"
            rows.append([name, "-", "", status])
            entry["signals"][name] = {"topic": None, "field": None, "required": name in REQUIRED_SIGNALS,
                                      "ok": name not in REQUIRED_SIGNALS, "status": status}
            if name in REQUIRED_SIGNALS:
                missing.append(f"{name} (not mapped)")
            continue
        units = "".join(f" {k} = {v:g}" for k, v in (("scale", spec.scale), ("offset", spec.offset)) if v != (k == "scale"))
        time = f" time = {spec.time}" if spec.time != "log_time" else ""
        status = _field_status(overview, spec)
        if status.startswith("MISSING:") and name not in REQUIRED_SIGNALS:
            # one rig file serves every log of its rig: e.g. no y_ref in a valve test
            status = f"not in this log ({status.split(': ', 1)[1]}; optional)"
        rows.append([name, spec.topic, f"{spec.field}{units}{time}", status])
        entry["signals"][name] = {"topic": spec.topic, "field": spec.field, "scale": spec.scale, "offset": spec.offset,
                                  "time": spec.time, "required": name in REQUIRED_SIGNALS,
                                  "ok": status.startswith(("ok", "not in this log")), "status": status}
        if not status.startswith(("ok", "not in this log")):
            missing.append(f"{name} ({status.split(':')[0].lower()})")
    lines += _table(rows, indent="    ")
    mapped = {s.topic for s in signals.values()}
    unused = sorted({t.channel.topic for t in overview.topics} - mapped)
    lines.append(f"  missing: {', '.join(missing) if missing else 'nothing required'}")
    if unused:
        lines.append(f"  topics not mapped to a signal: {', '.join(unused)}")
    problems = [f"{where}: required signals not readable: {', '.join(missing)}"] if missing else []
    if check:
        result, *more = _check(path, rigfile, salvage)
        lines.append("  " + result)
        lines += [f"    warning: {w}" for w in more]
        if result.startswith("check: FAILED"):
            problems.append(f"{where}: {result}")
    entry["problems"] = list(problems)
    return Report.of([escape_control(x) for x in lines], problems, [entry])


def _check(path: Path, rigfile: RigFile | None, salvage: bool) -> list[str]:
    """The check's line, then the reader's warnings (without the log's name: the report gives it)."""
    prefix = f"log {path}: "
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        try:
            frame = read_log(path, rigfile, salvage=salvage)
        except InputError as exc:
            return [f"check: FAILED: {str(exc).removeprefix(prefix)}"]
    gaps = frame.attrs["gaps"]
    span = float(frame["t"].iloc[-1])
    rate = f" at {(len(frame) - 1) / span:.4g} Hz" if span > 0 else ""
    text = (f"check: ok: {len(frame)} rows{rate} (base {frame.attrs['base']}, median period "
            f"{frame.attrs['sample_period'] * 1e3:.4g} ms), t = 0-{span:.6g} s, {len(gaps)} gap/rate reports")
    return [text] + [str(w.message).removeprefix(prefix) for w in caught if issubclass(w.category, LogWarning)]


def inspect_logs(paths: PathLike | Sequence[PathLike], rig: RigFile | PathLike | None = None, *,
                 salvage: bool = False, check: bool = False, keep_going: bool = False) -> Report:
    """The reports of several logs, separated by blank lines (``identify inspect``).

    Parameters
    ----------
    paths : one MCAP log (or ROS 2 bag folder) or a sequence of them.
    rig, salvage, check : as for :func:`inspect_log` (the rig file is loaded once).
    keep_going : a log that cannot be inspected (a :class:`LogError`) becomes a report with
        that one line as its problem instead of raising (``--json``: every log gets an entry).

    Returns
    -------
    Report
        All reports; ``problems`` collects theirs; :meth:`Report.document` is the ``--json``
        document.

    Raises
    ------
    LogError, RigFileError
        As :func:`inspect_log`, for the first file that fails (a LogError only without
        ``keep_going``).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    rigfile = as_rig_file(rig)
    reports = []
    for p in log_sources(paths):  # a folder of logs that is no bag: each of its logs
        try:
            reports.append(inspect_log(p, rigfile, salvage=salvage, check=check))
        except LogError as exc:
            if not keep_going:
                raise
            reports.append(Report.of([escape_control(str(exc))], [str(exc)], [failed_log_json(p, str(exc))]))
    return Report.of(["\n\n".join(reports)], [p for r in reports for p in r.problems],
                     [log for r in reports for log in r.logs])


__all__ = ["JSON_FORMAT", "Report", "failed_log_json", "inspect_log", "inspect_logs"]
