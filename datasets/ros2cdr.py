"""The CDR bytes of the ROS 2 messages a rig log carries, encoded with numpy for many messages at once.

Every message of a signal has the same layout (:data:`~servopneu.identify.logs.layout.ROS2_SIGNALS`:
``sensor_msgs/msg/JointState`` with one joint, ``FluidPressure``, ``Temperature``, ``std_msgs/msg/Float64``);
only the stamp and the value change, so one template per signal and three strided writes encode a
whole column. The bytes are what ``mcap_ros2`` encodes for the same message (little-endian plain CDR,
tests/datasets/test_longlog.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servopneu.identify.logs.layout import ROS2_SIGNALS


@dataclass(frozen=True)
class MessageLayout:
    """A signal's CDR message: the template bytes and where the stamp and the value go [byte]."""

    template: np.ndarray  # uint8, one message
    stamp: int | None  # offset of header.stamp.sec (nanosec follows), None: no header
    value: int  # offset of the float64 value


def _cdr_string(text: str) -> bytes:
    raw = text.encode() + b"\0"
    return len(raw).to_bytes(4, "little") + raw


def _pad(buf: bytearray, n: int) -> None:
    # CDR aligns a field to its size, counted from after the 4-byte encapsulation header
    while (len(buf) - 4) % n:
        buf.append(0)


def message_layout(name: str) -> MessageLayout:
    """The CDR (little-endian) layout of signal ``name``'s message type (its ``ros2msg`` schema in
    :data:`~servopneu.identify.logs.layout.MSGDEFS`)."""
    spec = ROS2_SIGNALS[name]
    buf = bytearray(b"\x00\x01\x00\x00")
    if spec.datatype == "std_msgs/msg/Float64":
        buf += bytes(8)
        return MessageLayout(np.frombuffer(bytes(buf), np.uint8), None, 4)
    buf += bytes(8) + _cdr_string(spec.frame_id)  # header: stamp {sec, nanosec}, frame_id
    if spec.datatype == "sensor_msgs/msg/JointState":
        _pad(buf, 4)
        buf += (1).to_bytes(4, "little") + _cdr_string("piston")  # name: ["piston"]
        _pad(buf, 4)
        buf += (1).to_bytes(4, "little")  # position: one value
        _pad(buf, 8)
        value = len(buf)
        buf += bytes(8) + bytes(4) + bytes(4)  # the value, empty velocity and effort
        return MessageLayout(np.frombuffer(bytes(buf), np.uint8), 4, value)
    _pad(buf, 8)  # FluidPressure / Temperature: value, variance (0)
    value = len(buf)
    buf += bytes(16)
    return MessageLayout(np.frombuffer(bytes(buf), np.uint8), 4, value)


def encode_messages(layout: MessageLayout, sec: np.ndarray, nanosec: np.ndarray, values: np.ndarray) -> np.ndarray:
    """One message per row, stamp ``sec``/``nanosec`` and float64 ``values``: (n, message size) uint8."""
    block = np.tile(layout.template, (len(values), 1))
    if layout.stamp is not None:
        block[:, layout.stamp:layout.stamp + 4].view("<i4")[:, 0] = sec
        block[:, layout.stamp + 4:layout.stamp + 8].view("<u4")[:, 0] = nanosec
    block[:, layout.value:layout.value + 8].view("<f8")[:, 0] = values
    return block
