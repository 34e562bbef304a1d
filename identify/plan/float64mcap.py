"""Sampled commands as ROS 2 ``std_msgs/msg/Float64`` topics in one MCAP file, written in bulk.

A 15-minute plan is millions of messages (four topics at 1 kHz for every reference run); every
message has the same layout (a Float64 is the 4-byte CDR encapsulation header and one little-endian
double), so the payloads are one numpy array and :func:`~servopneu.identify.logs.mcapwrite.write_mcap`
lays out the records.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from mcap.records import Channel, Schema

from servopneu.identify.logs.layout import MSGDEFS
from servopneu.identify.logs.mcapwrite import Messages, write_mcap

#: the ros2msg definition of std_msgs/msg/Float64
FLOAT64_MSGDEF = MSGDEFS["std_msgs/msg/Float64"]
#: little-endian plain CDR: the encapsulation header 00 01 00 00, then the double
_CDR_LE = b"\x00\x01\x00\x00"


def write_float64_topics(path: str | os.PathLike[str], log_time_ns: np.ndarray, topics: Sequence[str],
                         columns: Sequence[np.ndarray], *, library: str = "servopneu plan") -> Path:
    """Write ``columns[i]`` as ``std_msgs/msg/Float64`` messages on ``topics[i]``, one message per
    topic at every ``log_time_ns[k]`` (log time = publish time, sequence k), atomically.

    Parameters
    ----------
    path : str or PathLike
        The MCAP file.
    log_time_ns : numpy.ndarray
        Non-decreasing integer times [ns since the Unix epoch].
    topics : sequence of str
        One topic per column, distinct.
    columns : sequence of numpy.ndarray
        Float values, each as long as ``log_time_ns``.
    library : str
        The MCAP header's library field.

    Returns
    -------
    Path
        ``path``; messages in time order, within a sample in the order of ``topics``.

    Raises
    ------
    ValueError
        Columns of another length than the times, times that decrease, or repeated topics (a bug
        of the caller: the plan builds them).
    """
    times = np.asarray(log_time_ns, dtype=np.int64)
    values = [np.asarray(c, dtype="<f8") for c in columns]
    if len(set(topics)) != len(topics) or len(topics) != len(values) or any(v.shape != times.shape for v in values):
        raise ValueError("write_float64_topics: expected one column per distinct topic, each as long as the times")
    if times.size and (times[0] < 0 or np.any(np.diff(times) < 0)):
        raise ValueError("write_float64_topics: expected non-negative, non-decreasing log times")
    header = np.frombuffer(_CDR_LE, np.uint8)
    blocks = [np.concatenate([np.broadcast_to(header, (v.size, 4)), v.view(np.uint8).reshape(-1, 8)], axis=1)
              for v in values]
    n, m = times.size, len(values)
    messages = Messages.from_blocks(range(1, m + 1), blocks, np.tile(np.arange(m), n), np.repeat(np.arange(n), m),
                                    np.repeat(times, m))
    schema = Schema(id=1, name="std_msgs/msg/Float64", encoding="ros2msg", data=FLOAT64_MSGDEF.encode())
    channels = [Channel(id=i + 1, topic=t, message_encoding="cdr", schema_id=1, metadata={})
                for i, t in enumerate(topics)]
    return write_mcap(path, messages, schemas=[schema], channels=channels, profile="ros2", library=library)
