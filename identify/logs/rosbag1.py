"""ROS 1 bags (``.bag``, format 2.0), read through the ``rosbags`` library into the same
in-memory form as an MCAP file.

Each connection becomes a channel with message encoding ``ros1`` and a ``ros1msg`` schema
holding the definition the bag stores for it (named ``pkg/Type``, as MCAP files converted
from ROS 1 bags name them), so the ROS 1 decoder of the ``mcap`` ecosystem decodes the
messages; the connection's caller id and latching go into the channel metadata. ROS 1 bags
often record one topic on several connections (one per publisher): they stay separate
channels here, and every count and signal is per topic. Log times are the bag's receive
times; a message's own stamp (``header.stamp``, ROS 1 ``secs``/``nsecs``) is read with
``time = "header.stamp"``.
"""

from __future__ import annotations

import struct
from pathlib import Path

from .bagfiles import MessageBuffer
from .container import Channel, McapData, Schema
from .errors import LogError

#: the first bytes of a ROS 1 bag (format 2.0)
ROS1_MAGIC = b"#ROSBAG V"
#: what rosbags' ROS 1 reader raises besides its ReaderError on damaged bytes (found by
#: flipping and cutting bytes of real bags): asserts on index entries, enum and UTF-8 errors,
#: and the chunk decompressors' errors (bz2: OSError, lz4: RuntimeError)
DAMAGE_ERRORS: tuple[type[Exception], ...] = (AssertionError, ValueError, struct.error, IndexError, KeyError, EOFError,
                                              OSError, RuntimeError)


def ros1_name(msgtype: str) -> str:
    """``pkg/msg/Type`` (how ``rosbags`` names every type) as ROS 1 names it: ``pkg/Type``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 and parts[1] == "msg" else msgtype


def read_ros1_bag(path: Path) -> McapData:
    """Every message of a ROS 1 bag, each connection's in time order.

    Parameters
    ----------
    path : the ``.bag`` file.

    Returns
    -------
    McapData
        Named by the file; profile ``ros1``; ``kind`` "ROS 1 bag".

    Raises
    ------
    LogError
        ``rosbags`` is not installed, or cannot read the bag (unindexed: names ``rosbag
        reindex``; encrypted, another version, damaged).
    """
    where = f"log {path}"
    try:
        from rosbags.rosbag1 import Reader, ReaderError
    except ImportError:
        raise LogError(f"{where}: a ROS 1 bag, which needs the rosbags package (pip install rosbags)") from None
    out = McapData(path=path, file_size=path.stat().st_size, profile="ros1", library="rosbags (ROS 1 bag)",
                   complete=True, data_end=True, kind="ROS 1 bag")
    buffer = MessageBuffer()
    schemas: dict[tuple[str, str], int] = {}
    try:
        with Reader(path) as reader:
            ids = {}
            for k, conn in enumerate(reader.connections, start=1):
                name = ros1_name(conn.msgtype)
                sid = schemas.setdefault((name, conn.msgdef.data), len(schemas) + 1)
                out.schemas[sid] = Schema(sid, name, "ros1msg", conn.msgdef.data.encode())
                meta = {key: str(value) for key, value in (("callerid", conn.ext.callerid),
                                                           ("latching", conn.ext.latching)) if value is not None}
                out.channels[k] = Channel(k, sid, conn.topic, "ros1", meta)
                ids[conn.id] = k
            for conn, timestamp, raw in reader.messages():
                buffer.add(ids[conn.id], timestamp, raw)
    except ReaderError as exc:
        text = str(exc)
        if "not indexed" in text:
            raise LogError(f"{where}: the ROS 1 bag is not indexed (its recording was not closed); write its index "
                           f"with: rosbag reindex {path}") from None
        raise LogError(f"{where}: rosbags cannot read the ROS 1 bag ({text})") from None
    except DAMAGE_ERRORS as exc:  # rosbags' own consistency checks and parsers on damaged records
        raise LogError(f"{where}: the ROS 1 bag is damaged: rosbags stops at a record it cannot parse "
                       f"({type(exc).__name__}: {str(exc)[:80] or 'a consistency check failed'})") from None
    buffer.fill(out)
    return out


__all__ = ["ROS1_MAGIC", "read_ros1_bag", "ros1_name"]
