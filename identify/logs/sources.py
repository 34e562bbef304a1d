"""What a LOGS argument names, and reading it into one log.

- an MCAP file (a zstd-compressed one, ``.mcap.zstd``, is decompressed first);
- a ROS 1 bag (``.bag``, :mod:`.rosbag1`);
- a ROS 2 bag folder: ``metadata.yaml`` and its splits, in the MCAP storage (``.mcap``,
  ``.mcap.zstd``) or the SQLite3 storage (``.db3``, ``.db3.zstd``, :mod:`.rosbag_sqlite`),
  read as one log named by the folder; a ``metadata.yaml`` named as a file stands for its
  folder. The messages read per topic are compared with ``metadata.yaml``'s counts.

A folder is a bag only when it holds a bag's ``metadata.yaml``. A folder of logs without
one (separate MCAP files, ROS 1 bags, bag folders) is no single log: :func:`log_sources`
lists its logs one by one; a folder of ``.db3`` splits without it (a recorder stopped before
writing it) is refused with the command that writes it (``ros2 bag reindex``).

The MCAP splits of a bag are read one by one (:func:`~.container.read_mcap`) and joined in
time order: channels and schemas are matched by content (topic, encodings, schema), since
each split numbers its own.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .bagfiles import (
    BAG_METADATA,
    BagInfo,
    MessageBuffer,
    bag_kind,
    count_differences,
    decompress_message,
    read_bag_info,
    split_bytes,
)
from .compression import ZSTD_MAGIC, DecompressError, decompress_zstd_file
from .container import Channel, ChannelMessages, Damage, McapData, read_mcap
from .errors import LogError
from .rosbag1 import ROS1_MAGIC, read_ros1_bag
from .rosbag_sqlite import read_sqlite_bag

#: file endings of logs a folder without bag metadata may hold, each read as a log of its own
LOG_SUFFIXES: tuple[str, ...] = (".mcap", ".mcap.zstd", ".bag")

PathLike = str | os.PathLike[str]


def log_path(path: PathLike) -> Path:
    """The log a path names: a bag's ``metadata.yaml`` names its folder.

    Parameters
    ----------
    path : as the user gave it.

    Returns
    -------
    Path
    """
    path = Path(path)
    return path.parent if path.name == BAG_METADATA and path.is_file() else path


def folder_logs(folder: Path) -> list[Path] | None:
    """The logs of a folder that is not a bag, in name order: its MCAP files and ROS 1 bags,
    and the bag folders in it.

    Parameters
    ----------
    folder : a directory.

    Returns
    -------
    list of Path or None
        None if the folder is a bag (holds ``metadata.yaml``), holds ``.db3`` splits (a bag
        without its metadata: the reader says how to rebuild it), or holds no log.
    """
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return None
    names = {p.name for p in entries}
    if BAG_METADATA in names or any(n.endswith((".db3", ".db3.zstd")) for n in names):
        return None
    logs = [p for p in entries if (p.is_file() and p.name.endswith(LOG_SUFFIXES))
            or (p.is_dir() and (p / BAG_METADATA).is_file())]
    return logs or None


def log_sources(paths: Sequence[PathLike]) -> list[PathLike]:
    """The logs that LOGS arguments name: a folder that is not a bag but holds logs stands
    for them (:func:`folder_logs`); a ``metadata.yaml`` for its folder; anything else as
    given (the reader says what is wrong with it).

    Parameters
    ----------
    paths : the arguments.

    Returns
    -------
    list
        The logs, each a path as given or a :class:`~pathlib.Path` inside a given folder.
    """
    out: list[PathLike] = []
    for p in paths:
        path = Path(p)
        logs = folder_logs(path) if path.is_dir() else None
        if logs is not None:
            out += logs
        elif path.name == BAG_METADATA and path.is_file():
            out.append(path.parent)
        else:
            out.append(p)
    return out


def read_source(path: PathLike) -> McapData:
    """Every message of a log: an MCAP file, a ROS 1 bag, or a ROS 2 bag folder joined into one log.

    Parameters
    ----------
    path : an MCAP file (or ``.mcap.zstd``), a ``.bag`` file, a bag folder or its ``metadata.yaml``.

    Returns
    -------
    McapData
        As :func:`~.container.read_mcap`; for a bag folder ``path`` is the folder, ``file_size``
        the splits' total on disk, each damage's detail names its split, and ``warnings``
        names each topic whose count differs from ``metadata.yaml``'s.

    Raises
    ------
    LogError
        As :func:`~.container.read_mcap`; a folder that is no bag (see the module docstring), a
        bag that cannot be read (names the folder, the split and what is wrong).
    """
    path = log_path(path)
    if path.is_dir():
        return read_bag(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError:
        head = b""  # read_mcap says what is wrong with the path
    if head.startswith(ROS1_MAGIC):
        return read_ros1_bag(path)
    if head.startswith(b"SQLite format 3\0"):  # a .db3 split: the bag is its folder
        folder = path.parent
        if (folder / BAG_METADATA).is_file():
            raise LogError(f"log {path}: a split of a ROS 2 bag in the SQLite3 storage: pass its bag folder {folder}")
        raise LogError(f"log {path}: a split of a ROS 2 bag in the SQLite3 storage whose folder has no "
                       f"{BAG_METADATA}: write it with: ros2 bag reindex {folder}, then pass the folder")
    if head.startswith(ZSTD_MAGIC):
        return _read_compressed_mcap(path)
    return read_mcap(path)


def _read_compressed_mcap(path: Path) -> McapData:
    raw = path.read_bytes()
    try:
        data = read_mcap(path, decompress_zstd_file(raw))
    except DecompressError as exc:
        raise LogError(f"log {path}: a zstd-compressed file that does not decompress ({exc})") from None
    data.file_size = len(raw)
    data.kind = "zstd-compressed MCAP file"
    return data


def read_bag(folder: PathLike) -> McapData:
    """A ROS 2 bag folder's splits joined into one log, in time order.

    Parameters
    ----------
    folder : the bag folder.

    Returns
    -------
    McapData
        Named by the folder; see :func:`read_source`.

    Raises
    ------
    LogError
        No ``metadata.yaml`` (see :func:`not_a_bag`), metadata that cannot be used
        (:func:`~.bagfiles.read_bag_info`), a split that cannot be read.
    """
    folder = Path(folder)
    if not (folder / BAG_METADATA).is_file():
        raise not_a_bag(folder)
    info = read_bag_info(folder)
    data = read_sqlite_bag(info) if info.storage == "sqlite3" else _read_mcap_bag(info)
    data.warnings += count_differences(info, data)
    return data


def not_a_bag(folder: Path) -> LogError:
    """The error for a folder without ``metadata.yaml``: what it holds and what to do."""
    where = f"log {folder}"
    try:
        names = sorted(p.name for p in folder.iterdir())
    except OSError as exc:
        return LogError(f"{where}: the folder cannot be listed ({exc.strerror})")
    db3 = [n for n in names if n.endswith((".db3", ".db3.zstd"))]
    if db3:
        return LogError(f"{where}: a ROS 2 bag folder without {BAG_METADATA} ({len(db3)} .db3 split{'s' if len(db3) > 1 else ''}; the recorder "
                        f"stopped before writing it): write it with: ros2 bag reindex {folder}, then pass the folder")
    logs = folder_logs(folder) or []
    if logs:
        shown = ", ".join(p.name for p in logs[:3]) + (f" and {len(logs) - 3} more" if len(logs) > 3 else "")
        return LogError(f"{where}: a folder of {len(logs)} logs without {BAG_METADATA}, not a bag ({shown}): read "
                        f"them one by one (identify and read_log_set list a folder's logs); if they are the splits "
                        f"of one recording, write its {BAG_METADATA} with: ros2 bag reindex {folder}")
    return LogError(f"{where}: is a directory without logs or {BAG_METADATA}; expected an MCAP file, a ROS 1 bag "
                    f"or a ROS 2 bag folder ({BAG_METADATA} and its splits)")


def _read_mcap_bag(info: BagInfo) -> McapData:
    parts = []
    for split in info.splits:
        data = split_bytes(info, split)
        if data.startswith(b"SQLite format 3\0"):
            raise LogError(f"log {info.folder}: {BAG_METADATA} says storage_identifier 'mcap', but split {split.name} "
                           f"is a SQLite3 database; expected an MCAP file")
        parts.append(read_mcap(split, data))
    # time order: splits by their first message (empty splits last, as listed)
    parts.sort(key=lambda d: (d.start_ns() is None, d.start_ns() or 0))
    out = McapData(path=info.folder, file_size=sum(p.stat().st_size for p in info.splits), profile=parts[0].profile,
                   library=parts[0].library, complete=all(d.complete for d in parts),
                   data_end=all(d.data_end for d in parts), kind=bag_kind(info))
    schema_ids: dict[tuple[str, str, bytes], int] = {}
    channel_ids: dict[tuple[Any, ...], int] = {}
    pieces: dict[int, list[ChannelMessages]] = {}
    base = 0
    for d in parts:
        for cid, ch in sorted(d.channels.items()):
            schema = d.schemas.get(ch.schema_id)
            sid = 0
            if schema is not None:
                skey = (schema.name, schema.encoding, schema.data)
                sid = schema_ids.setdefault(skey, len(schema_ids) + 1)
                out.schemas[sid] = replace(schema, id=sid)
            ckey = (ch.topic, ch.message_encoding, sid, tuple(sorted(ch.metadata.items())))
            new = channel_ids.setdefault(ckey, len(channel_ids) + 1)
            out.channels[new] = Channel(new, sid, ch.topic, ch.message_encoding, dict(ch.metadata))
            m = d.messages.get(cid)
            if m is not None and len(m):
                pieces.setdefault(new, []).append(ChannelMessages(m.log_time, m.start + base, m.size))
        out.metadata.update(d.metadata)
        out.damage += [Damage(x.kind, x.offset, f"split {d.path.name}: {x.detail}", x.messages_lost) for x in d.damage]
        base += len(d.buffer)
    out.buffer = np.concatenate([d.buffer for d in parts]) if len(parts) > 1 else parts[0].buffer
    for cid, ms in pieces.items():
        out.messages[cid] = ms[0] if len(ms) == 1 else ChannelMessages(
            np.concatenate([m.log_time for m in ms]), np.concatenate([m.start for m in ms]),
            np.concatenate([m.size for m in ms]))
    if info.compression == "message":
        _decompress_payloads(info, out)
    return out


def _decompress_payloads(info: BagInfo, data: McapData) -> None:
    """Replace each message's zstd data by its content (``compression_mode: message``)."""
    buffer = MessageBuffer()
    for cid, m in data.messages.items():
        publish = data.publish_time(cid)
        for k in range(len(m)):
            buffer.add(cid, int(m.log_time[k]), decompress_message(info, data.payload(cid, k)), int(publish[k]))
    data.messages = {}
    buffer.fill(data)


__all__ = ["BAG_METADATA", "LOG_SUFFIXES", "folder_logs", "log_path", "log_sources", "not_a_bag", "read_bag", "read_source"]
