"""Long ROS 2 logs written piece by piece: the bytes ROS 2 would write, read back exactly."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic

from servopneu.datasets.logformat import DEFAULT_START_NS, MSGDEFS, ROS2_SIGNALS
from servopneu.datasets.longlog import LONG_LOG_SIGNALS, long_log_rig_toml, long_log_signals, write_long_ros2_log
from servopneu.datasets.ros2cdr import encode_messages, message_layout
from servopneu.identify import read_logs
from servopneu.plant.errors import InputError


def ros2_message(spec, sec: int, nanosec: int, value: float) -> dict:
    """The message as a ROS 2 node fills it in (the dict mcap_ros2's encoder takes)."""
    header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": spec.frame_id}
    if spec.datatype == "sensor_msgs/msg/JointState":
        return {"header": header, "name": ["piston"], "position": [value], "velocity": [], "effort": []}
    if spec.datatype == "sensor_msgs/msg/FluidPressure":
        return {"header": header, "fluid_pressure": value, "variance": 0.0}
    if spec.datatype == "sensor_msgs/msg/Temperature":
        return {"header": header, "temperature": value, "variance": 0.0}
    return {"data": value}


@pytest.mark.parametrize("name", [*LONG_LOG_SIGNALS, "T"])
def test_cdr_bytes_are_what_mcap_ros2_encodes(name):
    """The numpy-encoded messages equal mcap_ros2's own encoding of the same message, byte for byte."""
    spec = ROS2_SIGNALS[name]
    encode = serialize_dynamic(spec.datatype, MSGDEFS[spec.datatype])[spec.datatype]
    sec = np.array([1_700_000_000, 1_700_000_001], np.int64)
    nanosec = np.array([0, 999_999_999], np.int64)
    values = np.array([0.123456789, -4.5e5])
    block = encode_messages(message_layout(name), sec, nanosec, values)
    for k in range(2):
        expected = encode(ros2_message(spec, int(sec[k]), int(nanosec[k]), float(values[k])))
        assert block[k].tobytes() == bytes(expected)


def test_short_log_reads_back_exactly(tmp_path):
    """4 s at 1 kHz in pieces of 1.5 s: 4000 messages per topic, in log-time order, mapped by
    the rig file; the base signal y equals the synthesised values exactly, sample by sample."""
    seed, rate = 7, 1000.0
    log = write_long_ros2_log(tmp_path / "long.mcap", 4.0, rate, seed=seed, piece_s=1.5)
    with open(log, "rb") as fh:
        summary = make_reader(fh).get_summary()
        times = [m.log_time for _, _, m in make_reader(fh).iter_messages(log_time_order=False)]
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {ROS2_SIGNALS[s].topic: 4000 for s in LONG_LOG_SIGNALS}
    assert times == sorted(times)  # written in arrival order, across pieces too
    rig = tmp_path / "rig.toml"
    rig.write_text(long_log_rig_toml())
    frame = read_logs(log, rig)
    assert list(frame.columns) == ["t", *LONG_LOG_SIGNALS]
    expected = np.concatenate([long_log_signals(np.arange(lo, min(lo + 1500, 4000)) / rate,
                                                np.random.default_rng([seed, piece]))["y"]
                               for piece, lo in enumerate(range(0, 4000, 1500))])
    start = frame.attrs["trimmed"]["start"]
    np.testing.assert_array_equal(frame["y"].to_numpy(), expected[start:start + len(frame)])
    assert start < 3 and len(frame) > 3990
    # every topic lags its stamp by less than the jitter (0.3 ms): held values at most one period old
    assert all(lag["max"] < 1e-3 + 3e-4 for lag in frame.attrs["lags"].values())
    assert frame.attrs["t0_ns"] - DEFAULT_START_NS < 3e5 + start * 1e6


def test_bad_arguments_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="compression"):
        write_long_ros2_log(tmp_path / "x.mcap", 1.0, compression="gzip")
    with pytest.raises(InputError, match="jitter_s"):
        write_long_ros2_log(tmp_path / "x.mcap", 1.0, jitter_s=2e-3)
    assert not (tmp_path / "x.mcap").exists()
