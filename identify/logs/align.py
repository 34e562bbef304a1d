"""Putting signals from different topics on one time base.

The base time line is one signal's own time stamps (``y``'s, else the fastest required
signal's). Every other signal is sampled at the last value at or before each base time
(zero-order hold: what a controller running at the base rate would have seen). A held value
older than ``gap_factor`` times its topic's median period is stale: that row is dropped, and
the gap it falls in is reported, never interpolated across.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: an interval longer than this many median periods is a gap
GAP_FACTOR = 3.0
#: how other signals are put on the base times: the last value at or before (zero-order hold),
#: or linear interpolation between the samples around each base time
ALIGN_METHODS = ("hold", "interpolate")
#: intervals per window when looking for rate changes, and the relative change that counts
RATE_WINDOW = 100
RATE_TOLERANCE = 0.25


@dataclass(frozen=True)
class Stream:
    """One signal as logged: strictly increasing time stamps [ns] and SI values.

    ``period_ns``: median interval between messages [ns] (inf for a single message).
    """

    signal: str
    topic: str
    t_ns: np.ndarray
    values: np.ndarray
    period_ns: float = field(init=False)

    def __post_init__(self) -> None:
        period = float(np.median(np.diff(self.t_ns))) if len(self.t_ns) > 1 else float("inf")
        object.__setattr__(self, "period_ns", period)


@dataclass
class Aligned:
    """Signals on the base time line, with what was dropped and why.

    ``block``: the columns as rows 1.. of one float64 array (in the order of the streams;
    row 0 is free for the frame's time column), ``columns`` views of those rows.
    """

    base: str
    t_ns: np.ndarray
    columns: dict[str, np.ndarray]
    block: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    gaps: list[dict] = field(default_factory=list)
    lags: dict[str, dict] = field(default_factory=dict)
    trimmed: dict[str, int] = field(default_factory=dict)


def find_gaps(t_ns: np.ndarray, period_ns: float, factor: float = GAP_FACTOR) -> np.ndarray:
    """Where a stream has gaps.

    Parameters
    ----------
    t_ns : time stamps [ns], increasing.
    period_ns : the stream's median interval [ns].
    factor : a gap is an interval longer than ``factor`` median intervals.

    Returns
    -------
    numpy.ndarray
        Indices k where ``t[k+1] - t[k]`` exceeds ``factor * period_ns`` (none for fewer
        than 3 stamps).
    """
    if len(t_ns) < 3:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.diff(t_ns) > factor * period_ns)


def rate_changes(t_ns: np.ndarray, period_ns: float, window: int = RATE_WINDOW,
                 tolerance: float = RATE_TOLERANCE) -> list[tuple[int, int, float]]:
    """Stretches where a stream's rate differs from its median rate.

    Parameters
    ----------
    t_ns : time stamps [ns], increasing.
    period_ns : the stream's median interval [ns].
    window : intervals per block whose median is the local interval.
    tolerance : relative difference of the local from the median interval that counts.

    Returns
    -------
    list of tuple
        (first index, last index, local period [ns]) per stretch of consecutive blocks that
        differ; single gaps do not count (a block's median ignores them).
    """
    dt = np.diff(t_ns)
    blocks = len(dt) // window
    if blocks < 2:
        return []
    local = np.median(dt[: blocks * window].reshape(blocks, window), axis=1)
    off = np.abs(local / period_ns - 1.0) > tolerance
    out = []
    k = 0
    while k < blocks:
        if off[k]:
            j = k
            while j + 1 < blocks and off[j + 1]:
                j += 1
            out.append((k * window, min((j + 1) * window, len(t_ns) - 1), float(np.median(local[k:j + 1]))))
            k = j + 1
        else:
            k += 1
    return out


def choose_base(streams: dict[str, Stream], required: tuple[str, ...]) -> str:
    """The signal whose time stamps become the frame's time base.

    Parameters
    ----------
    streams : signal name -> :class:`Stream`.
    required : the signals the caller requires.

    Returns
    -------
    str
        ``y`` if logged, else the required signal with the shortest median period (else any).
    """
    if "y" in streams:
        return "y"
    candidates = [s for s in required if s in streams] or list(streams)
    return min(candidates, key=lambda s: streams[s].period_ns)


def align(streams: dict[str, Stream], base: str, gap_factor: float = GAP_FACTOR, *, release: bool = False,
          method: str = "hold") -> Aligned:
    """Zero-order-hold (or interpolate) every stream onto ``streams[base].t_ns``, dropping stale rows.

    Parameters
    ----------
    streams : signal name -> :class:`Stream` (SI values, time stamps [ns]).
    base : the signal whose time stamps are the time base.
    gap_factor : a gap is an interval longer than this many median intervals; rows in a
        gap of any signal are dropped (not interpolated).
    release : empty each stream's ``values`` once they are copied into the frame's block
        (their time stamps stay): a long log's memory then holds the columns about once.
    method : ``"hold"``: the last value at or before each base time; ``"interpolate"``: linear
        interpolation between the samples before and after it (no hold delay; a row needs a
        sample after it, and the interval around it must not be a gap).

    Returns
    -------
    Aligned
        The base times [ns], one column per signal (rows of ``block``), the gaps and rate changes (times [s]
        relative to the first row kept), the lags of held values and the rows trimmed.
    """
    tb = streams[base].t_ns
    keep = np.ones(len(tb), dtype=bool)
    held: dict[str, np.ndarray] = {}  # index of the value held at each base time (int32 where it fits)
    stale_by: dict[str, np.ndarray] = {}
    for name, s in streams.items():
        if name == base:
            continue
        idx = np.searchsorted(s.t_ns, tb, side="right") - 1
        has = idx >= 0
        np.maximum(idx, 0, out=idx)
        if method == "interpolate":
            after = np.minimum(idx + 1, len(s.t_ns) - 1)
            span = s.t_ns[after] - s.t_ns[idx]
            exact = tb == s.t_ns[idx]
            fresh = has & (exact | ((idx + 1 < len(s.t_ns)) & (span <= gap_factor * s.period_ns)))
            del after, span, exact
        else:
            fresh = has & (tb - s.t_ns[idx] <= gap_factor * s.period_ns)
        keep &= fresh
        held[name] = idx.astype(np.int32) if len(s.t_ns) < 2**31 else idx
        stale_by[name] = ~fresh
        del idx, has, fresh

    # One float64 block for the frame (row 0 is left for the caller's time column), filled a
    # signal at a time: a long log never holds the columns twice.
    rows = int(np.count_nonzero(keep))
    block = np.empty((len(streams) + 1, rows))
    out = Aligned(base=base, t_ns=tb if rows == len(tb) else tb[keep], columns={}, block=block)
    for row, (name, s) in enumerate(streams.items(), start=1):
        if name == base:
            np.compress(keep, s.values, out=block[row])
        elif method == "interpolate":
            _interpolate(s, held[name][keep].astype(np.int64), out.t_ns, block[row])
        else:
            np.take(s.values, held[name][keep], out=block[row])
        out.columns[name] = block[row]
        if release:  # the frozen Stream keeps its stamps; only the copied values go
            object.__setattr__(s, "values", np.empty(0, s.values.dtype))
    if not rows:
        return out
    first, last = int(np.argmax(keep)), len(keep) - 1 - int(np.argmax(keep[::-1]))
    t0 = int(tb[first])
    out.trimmed = {"start": first, "end": len(keep) - 1 - last}
    inner = np.zeros(len(keep), dtype=bool)
    inner[first:last + 1] = True

    def seconds(ns: float) -> float:
        return (ns - t0) / 1e9

    for name, s in streams.items():
        period = s.period_ns
        if name != base:
            stale = stale_by[name]
            lead = int(np.count_nonzero(stale[:first]))
            if first and s.t_ns[0] - tb[0] > gap_factor * period:
                out.gaps.append(_gap("start", name, s.topic, seconds(tb[0]), seconds(s.t_ns[0]), lead, period))
            tail = int(np.count_nonzero(stale[last + 1:]))
            if tail and tb[-1] - s.t_ns[-1] > gap_factor * period:
                out.gaps.append(_gap("end", name, s.topic, seconds(s.t_ns[-1]), seconds(tb[-1]), tail, period))
        for k in find_gaps(s.t_ns, period, gap_factor):
            lo, hi = s.t_ns[k], s.t_ns[k + 1]
            dropped = 0 if name == base else int(np.count_nonzero(stale_by[name] & inner & (tb > lo) & (tb < hi)))
            out.gaps.append(_gap("gap", name, s.topic, seconds(lo), seconds(hi), dropped, period))
        for i, j, local in rate_changes(s.t_ns, period):
            entry = _gap("rate-change", name, s.topic, seconds(s.t_ns[i]), seconds(s.t_ns[j]), 0, period)
            entry["local_period"] = local / 1e9
            out.gaps.append(entry)
        if name == base:
            age = np.zeros(len(out.t_ns), dtype=np.int64)
        else:
            age = out.t_ns - s.t_ns[held.pop(name)[keep]]  # the held value's age at each kept row [ns]
        out.lags[name] = {"topic": s.topic, "median": float(np.median(age)) / 1e9, "max": float(age.max()) / 1e9}
        del age
    out.gaps.sort(key=lambda g: (g["start"], g["signal"]))
    return out


def _interpolate(s: Stream, before: np.ndarray, t_ns: np.ndarray, out: np.ndarray) -> None:
    """Linear interpolation of ``s`` at ``t_ns`` [ns] between samples ``before`` and the next."""
    after = np.minimum(before + 1, len(s.t_ns) - 1)
    t_before = s.t_ns[before]
    span = s.t_ns[after] - t_before  # 0 only where a base time is the stream's last stamp
    weight = np.divide(t_ns - t_before, span, out=np.zeros(len(t_ns)), where=span > 0)
    v_before = s.values[before]
    np.multiply(s.values[after] - v_before, weight, out=out)
    out += v_before


def _gap(kind: str, signal: str, topic: str, start: float, end: float, rows: int, period_ns: float) -> dict:
    return {"kind": kind, "signal": signal, "topic": topic, "start": start, "end": end,
            "duration": end - start, "rows_dropped": rows, "period": period_ns / 1e9}
