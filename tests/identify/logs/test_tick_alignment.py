"""One control tick, one row: read_log's default alignment pairs the topics published at the base
rate, so row k holds tick k of every signal, checked against the simulator's own samples of a
data set's run written as ROS 2 logs with topic offsets, jitter and a lost message."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from log_fixtures import json_rig_text, rig_toml, write_json_streams

from servopneu.datasets import tracking_runs
from servopneu.datasets.logformat import DEFAULT_START_NS, ros2_rig_toml, write_ros2_log
from servopneu.identify import LogWarning, read_logs
from servopneu.identify.logs.align import Stream, align, pair_ticks, tick_offset
from servopneu.identify.logs.chunked import open_indexed
from servopneu.identify.logs.reader import read_log

PRESSURES = ("p1", "p2", "ps")
#: per case: the writer's per-topic offsets [s], its jitter [s] (every topic's log time lags its
#: stamp by a uniform delay in [0, jitter)), and messages it loses {signal: [sample index]}
CASES = {
    "pressures 0.25 ms late": ({s: 2.5e-4 for s in PRESSURES}, 0.0, {}),
    "pressures and command 0.4 ms late": ({"p1": 4e-4, "p2": 4e-4, "ps": 4e-4, "u": 4e-4}, 0.0, {}),
    "pressures 0.3 ms ahead": ({s: -3e-4 for s in PRESSURES}, 0.0, {}),
    "each topic its own offset, jitter +-0.1 ms": ({"p1": 1.5e-4, "p2": 2.5e-4, "ps": 3.5e-4, "u": -2e-4,
                                                    "y_ref": 1e-4}, 2e-4, {}),
    "one pressure message lost": ({s: 2.5e-4 for s in PRESSURES}, 0.0, {"p1": [701]}),
}


@pytest.fixture(scope="module")
def run():
    """A closed-loop run of the paper's rig (the simulator's samples at 1 kHz, sensor noise included)."""
    return tracking_runs("paper", references=("paper-sine",), compensation=(True,), duration=1.5, seed=5)[0]


@pytest.fixture(scope="module")
def rig_file(run, tmp_path_factory):
    return rig_toml(tmp_path_factory.mktemp("tick-rig"), ros2_rig_toml(tuple(c for c in run.frame.columns if c != "t")))


def _write(run, path, offsets, jitter, dropped, seed=4):
    return write_ros2_log(path, run.frame, offsets_s=offsets, jitter_s=jitter, dropped=dropped, seed=seed)


def _ticks(frame: pd.DataFrame, run) -> np.ndarray:
    """The sample index of each row, from its time (y carries no offset in these logs)."""
    t = (frame.attrs["t0_ns"] - DEFAULT_START_NS) / 1e9 + frame["t"].to_numpy()
    k = np.round(t / 1e-3).astype(int)
    assert np.all(np.abs(t - run.frame["t"].to_numpy()[k]) < 3e-4)  # y's log time is within its jitter of its tick
    return k


@pytest.mark.parametrize("case", list(CASES))
def test_row_k_holds_tick_k_of_every_signal(case, run, rig_file, tmp_path):
    offsets, jitter, dropped = CASES[case]
    log = _write(run, tmp_path / "log.mcap", offsets, jitter, dropped)
    frame = read_logs(log, rig_file)
    k = _ticks(frame, run)
    assert len(frame) == len(run.frame) and np.array_equal(k, np.arange(len(run.frame)))
    lost = {(s, i) for s, rows in dropped.items() for i in rows}
    for name in ("y", "p1", "p2", "ps", "u", "y_ref"):
        truth = run.frame[name].to_numpy()
        rows = np.array([i for i in range(len(k)) if (name, k[i]) not in lost])
        np.testing.assert_array_equal(frame[name].to_numpy()[rows], truth[k[rows]], err_msg=f"{case}: {name}")
        lag = frame.attrs["lags"][name]
        if name == "y":
            assert lag["align"] == "base"
            continue
        assert lag["align"] == "tick"
        # what lags reports after pairing: the messages' offsets after the row's time [s]
        spread = 2 * jitter
        assert lag["median"] == pytest.approx(offsets.get(name, 0.0), abs=jitter / 4 + 1e-9), (case, name, lag)
        assert lag["min"] >= offsets.get(name, 0.0) - spread - 1e-9 and lag["max"] <= offsets.get(name, 0.0) + spread + 1e-9
    for name, rows in dropped.items():
        assert frame.attrs["lags"][name]["missing"] == len(rows)
        for i in rows:  # the lost tick is interpolated between its neighbours, the others stay in place
            truth = run.frame[name].to_numpy()
            assert frame[name].iloc[i] == pytest.approx(0.5 * (truth[i - 1] + truth[i + 1]), rel=1e-12)


def test_the_hold_puts_late_pressures_one_tick_late(run, rig_file, tmp_path):
    """What the default replaces: held on y's times, pressures 0.25 ms after y are tick k-1's."""
    log = _write(run, tmp_path / "late.mcap", {s: 2.5e-4 for s in PRESSURES}, 0.0, {})
    held = read_logs(log, rig_file, align="hold")
    k = _ticks(held, run)
    np.testing.assert_array_equal(held["p1"].to_numpy(), run.frame["p1"].to_numpy()[k - 1])
    np.testing.assert_array_equal(held["u"].to_numpy(), run.frame["u"].to_numpy()[k])
    assert held.attrs["lags"]["p1"]["median"] == pytest.approx(7.5e-4)


def test_a_lost_position_message_drops_its_row_and_shifts_nothing(run, rig_file, tmp_path):
    log = _write(run, tmp_path / "y-lost.mcap", {s: 2.5e-4 for s in PRESSURES}, 1e-4, {"y": [400]})
    frame = read_logs(log, rig_file)
    k = _ticks(frame, run)
    np.testing.assert_array_equal(k, np.delete(np.arange(len(run.frame)), 400))
    for name in ("p1", "p2", "u"):
        np.testing.assert_array_equal(frame[name].to_numpy(), run.frame[name].to_numpy()[k], err_msg=name)
    assert frame.attrs["lags"]["p1"]["unpaired"] == 1  # tick 400's pressure has no row


def test_chunked_and_whole_file_reads_give_the_same_frame(run, rig_file, tmp_path):
    offsets, jitter, dropped = CASES["each topic its own offset, jitter +-0.1 ms"]
    log = write_ros2_log(tmp_path / "chunks.mcap", run.frame, offsets_s=offsets, jitter_s=jitter,
                         dropped={"p2": [10, 11], "u": [900]}, seed=8, chunk_size=16 * 1024)
    assert open_indexed(log) is not None and len(open_indexed(log).chunks) > 4  # the chunked path is taken
    chunked = read_logs(log, rig_file)
    whole = read_logs(log, rig_file, fast=False)
    whole_file = read_log(log, rig_file, chunked=False)
    for other in (whole, whole_file):
        pd.testing.assert_frame_equal(chunked, other)
        assert chunked.attrs["lags"] == other.attrs["lags"] and chunked.attrs["gaps"] == other.attrs["gaps"]
    assert chunked.attrs["lags"]["p2"]["missing"] == 2 and chunked.attrs["lags"]["u"]["missing"] == 1


def test_an_offset_near_half_a_period_is_paired_and_warned(run, rig_file, tmp_path):
    log = _write(run, tmp_path / "near.mcap", {"p1": 4.6e-4}, 0.0, {})
    with pytest.warns(LogWarning, match=r"p1 on /rig/chamber1/pressure: its messages arrive 0\.46 ms after y's, close to "
                                        r"half the 1 ms period"):
        frame = read_logs(log, rig_file)
    np.testing.assert_array_equal(frame["p1"].to_numpy(), run.frame["p1"].to_numpy()[_ticks(frame, run)])


def test_jitter_across_half_a_period_pairs_every_message_alike(run, rig_file, tmp_path):
    """0.4-0.6 ms after y: the log cannot say which tick, but one answer holds for the whole log
    (every row one and the same shift), never a mix of two."""
    rng = np.random.default_rng(17)
    stamp = DEFAULT_START_NS + np.round(run.frame["t"].to_numpy() * 1e9).astype(np.int64)
    delay = np.round(rng.uniform(4e5, 6e5, len(stamp))).astype(np.int64)
    streams = {f"/x/{n}": (stamp.tolist(), [{"v": v} for v in run.frame[n].tolist()]) for n in ("y", "p2", "u")}
    streams["/x/p1"] = ((stamp + delay).tolist(), [{"v": v} for v in run.frame["p1"].tolist()])
    path = write_json_streams(tmp_path / "half.mcap", streams)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        frame = read_logs(path, rig_toml(tmp_path, json_rig_text(("y", "p1", "p2", "u"))))
    k = _ticks(frame, run)
    truth = run.frame["p1"].to_numpy()
    shifts = [s for s in (0, 1) if np.array_equal(frame["p1"].to_numpy()[1:-1], truth[k[1:-1] - s])]
    assert len(shifts) == 1


def test_topics_at_other_rates_or_on_another_clock_are_held(tmp_path):
    """u at 500 Hz is held (no warning: the rule says so); p2 at 1 kHz of another clock (0.05 %
    fast: its offset sweeps 1.5 periods over the log) is held with a warning saying why."""
    n = 3000
    base = DEFAULT_START_NS + 1_000_000 * np.arange(n, dtype=np.int64)
    t = {"y": base, "p1": base + 200_000, "p2": DEFAULT_START_NS + np.round(999_500.0 * np.arange(n)).astype(np.int64),
         "u": base[::2] + 300_000}
    values = {"y": 0.2, "p1": 3e5, "p2": 4e5, "u": 1.0}
    streams = {f"/x/{s}": (ts.tolist(), [{"v": values[s] + 1e-5 * i} for i in range(len(ts))]) for s, ts in t.items()}
    path = write_json_streams(tmp_path / "rates.mcap", streams)
    with pytest.warns(LogWarning, match=r"p2 on /x/p2: published at y's rate, but its messages keep no steady offset"):
        frame = read_logs(path, rig_toml(tmp_path, json_rig_text(("y", "p1", "p2", "u"))))
    lags = frame.attrs["lags"]
    assert lags["p1"]["align"] == "tick" and lags["p1"]["median"] == pytest.approx(2e-4)
    assert lags["u"]["align"] == "hold" and "reason" not in lags["u"]
    assert lags["p2"]["align"] == "hold" and "steady" in lags["p2"]["reason"]
    assert 0 <= lags["u"]["min"] and lags["u"]["max"] <= 2e-3  # a held value's age


def test_two_messages_on_one_tick_are_parted():
    """Tick 5's message arrives 0.6 periods late (nearer tick 6), tick 12's 0.55 early (nearer
    tick 11): each shares a tick with that tick's own message and goes to the free tick on its
    side; tick 16's message is lost and filled between its neighbours; nothing shifts."""
    period = 1_000_000
    tb = DEFAULT_START_NS + np.arange(20, dtype=np.int64) * period
    ts = tb + 50_000
    ts[5] = tb[5] + 600_000
    ts[12] = tb[12] - 550_000
    ts, values = np.delete(ts, 16), np.delete(np.arange(20.0), 16)
    assert np.all(np.diff(ts) > 0)
    offset, why = tick_offset(ts, tb, float(np.median(np.diff(ts))), float(period))
    assert why == "" and offset == pytest.approx(50_000, abs=50_000)
    pairs = pair_ticks(ts, tb, offset, float(period))
    np.testing.assert_array_equal(pairs, [*range(16), -1, *range(16, 19)])
    aligned = align({"y": Stream("y", "/y", tb, np.arange(20.0)), "p": Stream("p", "/p", ts, values)}, "y")
    np.testing.assert_array_equal(aligned.columns["p"], np.arange(20.0))  # tick 16 filled: (15 + 17) / 2
    assert aligned.lags["p"]["missing"] == 1 and aligned.lags["p"]["unpaired"] == 0
    assert aligned.lags["p"]["max"] == pytest.approx(6e-4) and aligned.lags["p"]["min"] == pytest.approx(-5.5e-4)
