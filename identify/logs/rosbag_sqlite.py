"""ROS 2 bags in the SQLite3 storage (``.db3``, the default before ROS 2 Iron), read through
the ``rosbags`` library into the same in-memory form as an MCAP file.

Each message becomes an MCAP Message record in one buffer (so payloads and publish times are
where :class:`~.container.McapData` expects them); each connection a ``cdr`` channel with its
``ros2msg`` schema: the definition stored in the bag, else the one ``rosbags`` knows for the
type. Without ``rosbags`` installed the bag is refused with the command that converts it.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .container import Channel, ChannelMessages, McapData, Schema, take
from .errors import LogError

CONVERT = ("convert it to MCAP: ros2 bag convert -i {bag} -o out.yaml, with out.yaml holding "
           "'output_bags: [{{uri: {bag}_mcap, storage_id: mcap}}]'")

_HEAD = struct.Struct("<BQHIQQ")  # Message record: opcode, length, channel, sequence, log time, publish time


def read_sqlite_bag(folder: Path) -> McapData:
    """A ``.db3`` bag folder as one log (messages in time order).

    Parameters
    ----------
    folder : the bag folder (``metadata.yaml`` and ``.db3`` files).

    Returns
    -------
    McapData
        Named by the folder; ``file_size`` the ``.db3`` files' total.

    Raises
    ------
    LogError
        ``rosbags`` is not installed (the line says how to convert the bag), or it cannot read
        the bag (names the folder and what ``rosbags`` said).
    """
    where = f"log {folder}"
    try:
        from rosbags.rosbag2 import Reader, ReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise LogError(f"{where}: a ROS 2 bag in the SQLite3 storage (.db3), which needs the rosbags package "
                       f"(pip install rosbags); or " + CONVERT.format(bag=folder)) from None
    out = McapData(path=folder, file_size=sum(p.stat().st_size for p in folder.glob("*.db3")),
                   profile="ros2", library="rosbags (sqlite3)", complete=True, data_end=True)
    typestore = get_typestore(Stores.LATEST)
    records: list[bytes] = []
    offsets: dict[int, list[int]] = {}
    times: dict[int, list[int]] = {}
    pos = 0
    try:
        with Reader(folder) as reader:
            ids = {}
            for k, conn in enumerate(reader.connections, start=1):
                text = getattr(getattr(conn, "msgdef", None), "data", "") or ""
                if not text:
                    try:
                        text = typestore.generate_msgdef(conn.msgtype)[0]
                    except KeyError:
                        raise LogError(f"{where}: topic {conn.topic}: the bag stores no definition of {conn.msgtype} "
                                       f"and rosbags does not know the type; " + CONVERT.format(bag=folder)) from None
                out.schemas[k] = Schema(k, conn.msgtype, "ros2msg", text.encode())
                out.channels[k] = Channel(k, k, conn.topic, "cdr", {})
                ids[conn.id] = k
            for conn, timestamp, raw in reader.messages():
                cid = ids[conn.id]
                record = _HEAD.pack(0x05, 22 + len(raw), cid, 0, timestamp, timestamp) + raw
                offsets.setdefault(cid, []).append(pos)
                times.setdefault(cid, []).append(timestamp)
                records.append(record)
                pos += len(record)
    except ReaderError as exc:
        raise LogError(f"{where}: rosbags cannot read the SQLite3 bag ({exc})") from None
    out.buffer = np.frombuffer(b"".join(records), np.uint8)
    for cid, offs in offsets.items():
        start = np.asarray(offs, dtype=np.int64)
        sizes = take(out.buffer, start + 1, "<u8").astype(np.int64) - 22
        out.messages[cid] = ChannelMessages(np.asarray(times[cid], dtype=np.int64), start + 31, sizes)
    return out
