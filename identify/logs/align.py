"""Putting signals from different topics on one time base.

The base time line is one signal's own time stamps (``y``'s, else the fastest required
signal's): row k of a frame is the base's k-th message, the control tick k. How every other
signal gets onto those rows depends on ``method``:

``"tick"`` (the default): one control tick, one row
    A rig's control loop publishes every signal of a tick within a fraction of a period, each
    topic a little later or earlier than the base. A topic published at the base rate (median
    period within :data:`TICK_RATE_TOLERANCE` of the base's) whose messages keep a steady offset
    from the base's ticks is *paired*: its typical offset d is the circular mean of each message's
    time after the nearest base tick, taken modulo the base period, so |d| < half a period
    (a topic 0.6 ms after the base on a 1 ms tick is taken as 0.4 ms before the next one: log
    times cannot tell them apart); every message then belongs to the base tick nearest to its
    time minus d, so row k holds tick k of every paired signal whatever the jitter about d
    (up to half a period either side of d). Two messages that fall to one tick (jitter across the
    boundary) are parted to the free neighbouring tick on the side they lie; a tick that a topic
    missed (a message lost by the recorder) is filled by linear interpolation between that topic's
    neighbouring ticks, never shifted, unless the hole is a gap (below). A topic is steady when
    its offsets concentrate (mean resultant length at least :data:`TICK_CONCENTRATION`) and every
    block of :data:`RATE_WINDOW` messages keeps its mean offset within :data:`TICK_STEADY` of a
    period of d. Topics at other rates, and those whose offset drifts (another clock), are held
    as with ``"hold"``.
``"hold"``
    The last value at or before each base time (zero-order hold: what a controller running at
    the base rate would have seen once it had read the base).
``"interpolate"``
    Linear interpolation between the samples before and after each base time.

A value older than ``gap_factor`` times its topic's median period is stale (a held value, or
a hole between the neighbours of a missed tick): that row is dropped, and the gap it falls in is
reported, never interpolated across.

``lags`` reports per signal where its values sit in time against the row's (the base's) time
[s]: for a paired topic its messages' signed offsets (``median``, ``min``, ``max``; negative: it
leads the base), ``missing`` ticks filled and ``unpaired`` messages that no row holds; for a held
or interpolated one the age of the value at or before the row (the hold's delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: an interval longer than this many median periods is a gap
GAP_FACTOR = 3.0
#: how other signals are put on the base times: paired tick by tick where a topic is published at
#: the base rate with a steady offset (held otherwise), the last value at or before (zero-order
#: hold), or linear interpolation between the samples around each base time
ALIGN_METHODS = ("tick", "hold", "interpolate")
#: intervals per window when looking for rate changes, and the relative change that counts
RATE_WINDOW = 100
RATE_TOLERANCE = 0.25
#: a topic whose median period is within this relative difference of the base's is published at the base rate
TICK_RATE_TOLERANCE = 0.05
#: the least mean resultant length of a topic's offsets (as phases of the base period) for pairing:
#: 1 for a constant offset, 0.74 for two topics each jittered uniformly over 0.3 periods, 0 for a drifting clock
TICK_CONCENTRATION = 0.5
#: the largest distance of one block's mean offset from the log's for pairing [base periods]
TICK_STEADY = 0.25
#: messages the offset is estimated from at most (a longer log: every k-th)
TICK_SAMPLE = 20_000
#: a message farther than this from the base tick it belongs to [base periods] has none (the base has a gap there)
TICK_REACH = 0.75
#: a paired topic's offset beyond this fraction of a period is close to half a period: which tick its
#: messages belong to is then ambiguous (the reader warns)
TICK_AMBIGUOUS = 0.4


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
    row 0 is free for the frame's time column), ``columns`` views of those rows; ``notes``: one
    line per topic whose tick pairing a user should know of (an offset close to half a period,
    a topic at the base rate that could not be paired).
    """

    base: str
    t_ns: np.ndarray
    columns: dict[str, np.ndarray]
    block: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    gaps: list[dict] = field(default_factory=list)
    lags: dict[str, dict] = field(default_factory=dict)
    trimmed: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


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


def tick_offset(t_ns: np.ndarray, base_ns: np.ndarray, period_ns: float, base_period_ns: float) -> tuple[int | None, str]:
    """A topic's steady offset from the base's ticks, if it has one.

    Parameters
    ----------
    t_ns : the topic's time stamps [ns], increasing.
    base_ns : the base's time stamps [ns], increasing.
    period_ns, base_period_ns : the topic's and the base's median interval [ns].

    Returns
    -------
    tuple
        ``(offset [ns], "")``: the circular mean of the messages' times after their nearest base
        tick, in (-period/2, period/2] of the base period; or ``(None, why)`` for a topic that
        is not published at the base rate or whose offset is not steady (module docstring).
    """
    if (len(t_ns) < 2 or len(base_ns) < 2 or not math.isfinite(base_period_ns) or base_period_ns <= 0
            or abs(period_ns / base_period_ns - 1.0) > TICK_RATE_TOLERANCE):
        return None, ""  # another rate (or no rate): held, as the rule says
    t = t_ns[:: max(1, len(t_ns) // TICK_SAMPLE)]
    j = np.clip(np.searchsorted(base_ns, t), 1, len(base_ns) - 1)
    nearest = np.where(t - base_ns[j - 1] <= base_ns[j] - t, j - 1, j)
    phase = (t - base_ns[nearest]).astype(np.float64) * (2.0 * math.pi / base_period_ns)
    c, s = np.cos(phase), np.sin(phase)
    resultant = math.hypot(float(c.mean()), float(s.mean()))
    if resultant < TICK_CONCENTRATION:
        return None, (f"its messages keep no steady offset from the base's ticks (mean resultant length "
                      f"{resultant:.2f} < {TICK_CONCENTRATION:g})")
    centre = math.atan2(float(s.mean()), float(c.mean()))
    blocks = len(phase) // RATE_WINDOW
    if blocks >= 2:
        n = blocks * RATE_WINDOW
        local = np.arctan2(s[:n].reshape(blocks, RATE_WINDOW).mean(axis=1), c[:n].reshape(blocks, RATE_WINDOW).mean(axis=1))
        drift = np.abs(np.angle(np.exp(1j * (local - centre)))) / (2.0 * math.pi)
        if drift.max() > TICK_STEADY:
            return None, (f"its offset from the base's ticks drifts by up to {drift.max():.2f} periods "
                          f"(another clock?)")
    return int(round(centre / (2.0 * math.pi) * base_period_ns)), ""


def pair_ticks(t_ns: np.ndarray, base_ns: np.ndarray, offset_ns: int, base_period_ns: float) -> np.ndarray:
    """Which message of a topic belongs to each base tick.

    Parameters
    ----------
    t_ns : the topic's time stamps [ns], increasing.
    base_ns : the base's time stamps [ns], increasing (the ticks).
    offset_ns : the topic's offset from the ticks (:func:`tick_offset`) [ns].
    base_period_ns : the base's median interval [ns].

    Returns
    -------
    numpy.ndarray
        Per base tick the index of its message, -1 where the topic has none. A message belongs
        to the tick nearest its time minus the offset; of several on one tick the nearest stays,
        the nearest of those before it moves to the tick before if that is free, the nearest
        after it to the tick after; the others, and messages more than :data:`TICK_REACH`
        periods from any tick, belong to none.
    """
    x = t_ns - np.int64(offset_ns)
    n = len(base_ns)
    tick = np.clip(np.searchsorted(base_ns, x), 1, n - 1)  # base_ns[tick - 1] < x <= base_ns[tick] inside
    residual = np.abs(x - base_ns[tick])
    before = np.abs(x - base_ns[tick - 1])
    tick -= before <= residual
    np.minimum(residual, before, out=residual)
    del x, before
    near = residual <= TICK_REACH * base_period_ns
    if near.all():
        index = np.arange(len(tick))
    else:
        index = np.flatnonzero(near)
        tick, residual = tick[index], residual[index]
    del near
    shared = np.flatnonzero(np.diff(tick) == 0)  # message i and i + 1 on one tick
    kept = np.ones(len(index), dtype=bool)
    if len(shared):
        # runs of consecutive shared positions are groups [a, b] of messages on one tick
        breaks = np.flatnonzero(np.diff(shared) > 1)
        firsts = np.concatenate([[shared[0]], shared[breaks + 1]])
        lasts = np.concatenate([shared[breaks], [shared[-1]]]) + 1
        last_b, last_tick = -2, -1
        for a, b in zip(firsts.tolist(), lasts.tolist()):
            c = int(tick[a])
            before = last_tick if a - 1 == last_b else (int(tick[a - 1]) if a > 0 else -1)
            after = int(tick[b + 1]) if b + 1 < len(tick) else n
            best = a + int(np.argmin(residual[a:b + 1]))
            kept[a:b + 1] = False
            kept[best] = True
            top = c
            if best > a and c - 1 > before:
                tick[best - 1], kept[best - 1] = c - 1, True
            if best < b and c + 1 < after:
                tick[best + 1], kept[best + 1] = c + 1, True
                top = c + 1
            last_b, last_tick = b, top
    out = np.full(n, -1, dtype=np.int32 if len(t_ns) < 2**31 else np.int64)
    if len(shared):
        out[tick[kept]] = index[kept]
    else:
        out[tick] = index
    return out


@dataclass
class _Placed:
    """How one non-base stream lands on the base ticks (internal to :func:`align`)."""

    index: np.ndarray           # per base tick the message held or paired (>= 0 where fresh)
    fresh: np.ndarray           # bool per base tick
    method: str                 # "tick", "hold" or "interpolate"
    reason: str = ""            # why a stream at the base rate was held under "tick"
    filled: np.ndarray | None = None   # base ticks filled between paired neighbours (tick)
    unpaired: int = 0


def _place(s: Stream, tb: np.ndarray, base_period_ns: float, gap_factor: float, method: str) -> _Placed:
    reason = ""
    if method == "tick":
        offset, reason = tick_offset(s.t_ns, tb, s.period_ns, base_period_ns)
        if offset is not None:
            return _paired(s, pair_ticks(s.t_ns, tb, offset, base_period_ns), gap_factor)
        method = "hold"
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
    return _Placed(idx.astype(np.int32) if len(s.t_ns) < 2**31 else idx, fresh, method, reason)


def _paired(s: Stream, pairs: np.ndarray, gap_factor: float) -> _Placed:
    """Ticks paired with their messages; a missed tick between two paired ones is filled unless the
    topic's interval across it is a gap."""
    fresh = pairs >= 0
    at = np.flatnonzero(fresh)
    miss = np.flatnonzero(~fresh)
    j = np.searchsorted(at, miss)
    inside = (j > 0) & (j < len(at))
    miss, j = miss[inside], j[inside]
    before, after = pairs[at[j - 1]], pairs[at[j]]
    fill = s.t_ns[after] - s.t_ns[before] <= gap_factor * s.period_ns
    filled = miss[fill]
    pairs[filled] = before[fill]  # the value is interpolated when the frame is filled
    fresh[filled] = True
    unpaired = len(s.t_ns) - len(at)
    return _Placed(pairs, fresh, "tick", filled=filled, unpaired=unpaired)


def align(streams: dict[str, Stream], base: str, gap_factor: float = GAP_FACTOR, *, release: bool = False,
          method: str = "tick") -> Aligned:
    """Put every stream on ``streams[base].t_ns`` (paired, held or interpolated), dropping stale rows.

    Parameters
    ----------
    streams : signal name -> :class:`Stream` (SI values, time stamps [ns]).
    base : the signal whose time stamps are the time base.
    gap_factor : a gap is an interval longer than this many median intervals; rows in a
        gap of any signal are dropped (not interpolated).
    release : empty each stream's ``values`` once they are copied into the frame's block
        (their time stamps stay): a long log's memory then holds the columns about once.
    method : ``"tick"``: topics at the base rate with a steady offset paired tick by tick, the
        others held; ``"hold"``: the last value at or before each base time; ``"interpolate"``:
        linear interpolation between the samples before and after it (no hold delay; a row needs
        a sample after it, and the interval around it must not be a gap). The module docstring
        states the rules.

    Returns
    -------
    Aligned
        The base times [ns], one column per signal (rows of ``block``), the gaps and rate changes (times [s]
        relative to the first row kept), the lags (how each signal was placed and its offsets or
        hold ages) and the rows trimmed.
    """
    tb = streams[base].t_ns
    base_period = streams[base].period_ns
    keep = np.ones(len(tb), dtype=bool)
    placed: dict[str, _Placed] = {}
    for name, s in streams.items():
        if name != base:
            placed[name] = _place(s, tb, base_period, gap_factor, method)
            keep &= placed[name].fresh

    # One float64 block for the frame (row 0 is left for the caller's time column), filled a
    # signal at a time: a long log never holds the columns twice.
    rows = int(np.count_nonzero(keep))
    block = np.empty((len(streams) + 1, rows))
    out = Aligned(base=base, t_ns=tb if rows == len(tb) else tb[keep], columns={}, block=block)
    position = np.cumsum(keep) - 1 if rows != len(tb) else None  # frame row of each kept base tick
    filled_rows: dict[str, np.ndarray] = {}
    for row, (name, s) in enumerate(streams.items(), start=1):
        if name == base:
            np.compress(keep, s.values, out=block[row])
        elif placed[name].method == "interpolate":
            _interpolate(s, placed[name].index[keep].astype(np.int64), out.t_ns, block[row])
        else:
            np.take(s.values, placed[name].index[keep], out=block[row])
            if placed[name].filled is not None and len(placed[name].filled):
                filled_rows[name] = _fill(s, placed[name], tb, keep, position, block[row])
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
            stale = ~placed[name].fresh
            lead = int(np.count_nonzero(stale[:first]))
            if first and s.t_ns[0] - tb[0] > gap_factor * period:
                out.gaps.append(_gap("start", name, s.topic, seconds(tb[0]), seconds(s.t_ns[0]), lead, period))
            tail = int(np.count_nonzero(stale[last + 1:]))
            if tail and tb[-1] - s.t_ns[-1] > gap_factor * period:
                out.gaps.append(_gap("end", name, s.topic, seconds(s.t_ns[-1]), seconds(tb[-1]), tail, period))
        for k in find_gaps(s.t_ns, period, gap_factor):
            lo, hi = s.t_ns[k], s.t_ns[k + 1]
            dropped = 0 if name == base else int(np.count_nonzero(~placed[name].fresh & inner & (tb > lo) & (tb < hi)))
            out.gaps.append(_gap("gap", name, s.topic, seconds(lo), seconds(hi), dropped, period))
        for i, j, local in rate_changes(s.t_ns, period):
            entry = _gap("rate-change", name, s.topic, seconds(s.t_ns[i]), seconds(s.t_ns[j]), 0, period)
            entry["local_period"] = local / 1e9
            out.gaps.append(entry)
        out.lags[name] = _lag(s, None if name == base else placed.pop(name), keep, out.t_ns, filled_rows.get(name))
        out.notes += _notes(name, out.lags[name], base, base_period)
    out.gaps.sort(key=lambda g: (g["start"], g["signal"]))
    return out


def _notes(name: str, lag: dict, base: str, base_period_ns: float) -> list[str]:
    where = f"{name} on {lag['topic']}"
    if lag["align"] == "hold" and lag.get("reason"):
        return [f"{where}: published at {base}'s rate, but {lag['reason']}: held (the last value at or before "
                f"each row), not paired with {base}'s ticks"]
    if lag["align"] == "tick" and abs(lag["median"]) * 1e9 > TICK_AMBIGUOUS * base_period_ns:
        side = "after" if lag["median"] > 0 else "before"
        other = "before" if lag["median"] > 0 else "after"
        return [f"{where}: its messages arrive {abs(lag['median']) * 1e3:.3g} ms {side} {base}'s, close to half the "
                f"{base_period_ns / 1e6:.3g} ms period: the log times cannot tell which tick they belong to; each is "
                f"paired with the nearer tick (the one {abs(lag['median']) * 1e3:.3g} ms {other} it). If the topics carry "
                f"their sample time, map time = \"header.stamp\" for them"]
    return []


def _fill(s: Stream, p: _Placed, tb: np.ndarray, keep: np.ndarray, position: np.ndarray | None,
          column: np.ndarray) -> np.ndarray:
    """Linear interpolation, on the base's tick times, across the ticks a paired topic missed;
    returns their frame rows."""
    ticks = p.filled[keep[p.filled]]
    mask = p.index >= 0
    mask[p.filled] = False
    paired = np.flatnonzero(mask)
    del mask
    j = np.searchsorted(paired, ticks)
    before, after = paired[j - 1], paired[j]  # both exist: a filled tick lies between paired ones
    weight = (tb[ticks] - tb[before]) / (tb[after] - tb[before])
    v0, v1 = s.values[p.index[before]], s.values[p.index[after]]
    frame_rows = ticks if position is None else position[ticks]
    column[frame_rows] = v0 + (v1 - v0) * weight
    return frame_rows


def _lag(s: Stream, p: _Placed | None, keep: np.ndarray, t_ns: np.ndarray, filled: np.ndarray | None) -> dict:
    """What ``Aligned.lags`` says of one signal (module docstring) [s]."""
    if p is None:
        return {"topic": s.topic, "align": "base", "median": 0.0, "min": 0.0, "max": 0.0}
    entry: dict = {"topic": s.topic, "align": p.method}
    if p.method == "tick":  # the paired message's time after the row's
        age = s.t_ns[p.index[keep]] - t_ns
        if filled is not None and len(filled):
            age = np.delete(age, filled)
        entry.update(missing=int(len(filled)) if filled is not None else 0, unpaired=p.unpaired)
    else:  # the held (interpolated: the earlier) value's age at each kept row
        age = t_ns - s.t_ns[p.index[keep]]
    if p.reason:
        entry["reason"] = p.reason
    entry.update(median=float(np.median(age)) / 1e9 if len(age) else 0.0,
                 min=float(age.min()) / 1e9 if len(age) else 0.0, max=float(age.max()) / 1e9 if len(age) else 0.0)
    return entry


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
