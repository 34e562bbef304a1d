"""What a LOGS argument names: an MCAP file, or a ROS 2 bag folder (``ros2 bag record -s
mcap``: ``metadata.yaml`` and one or more ``.mcap`` split files), read as one log.

The splits of a bag are read one by one (:func:`~.container.read_mcap`) and joined in time
order: channels and schemas are matched by content (topic, encodings, schema), since each
split numbers its own; the joined log is named by the folder.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .container import Channel, ChannelMessages, Damage, McapData, Schema, read_mcap
from .errors import LogError
from .rosbag_sqlite import read_sqlite_bag

BAG_METADATA = "metadata.yaml"



class _Sqlite(Exception):
    """Internal: the folder is a bag in the SQLite3 storage."""


def read_source(path: str | os.PathLike[str]) -> McapData:
    """Every message of a log: an MCAP file, or a ROS 2 bag folder joined into one log.

    Parameters
    ----------
    path : an MCAP file or a bag folder.

    Returns
    -------
    McapData
        As :func:`~.container.read_mcap`; for a folder, ``path`` is the folder, ``file_size``
        the splits' total, and each damage's detail names its split.

    Raises
    ------
    LogError
        As :func:`~.container.read_mcap`; a folder that is no bag (no ``.mcap`` split, a split
        listed in ``metadata.yaml`` missing), a SQLite3 bag that ``rosbags`` cannot read.
    """
    path = Path(path)
    if not path.is_dir():
        return read_mcap(path)
    return read_bag(path)


def bag_splits(folder: Path) -> list[Path]:
    """The ``.mcap`` split files of a ROS 2 bag folder (as ``metadata.yaml`` lists them, else
    every ``*.mcap`` in the folder, e.g. of a recording that was cut off).

    Parameters
    ----------
    folder : the bag folder.

    Returns
    -------
    list of Path

    Raises
    ------
    LogError
        A listed split missing, no split at all, unreadable metadata.
    _Sqlite
        The bag is in the SQLite3 storage (:func:`read_bag` reads it through ``rosbags``).
    """
    where = f"log {folder}"
    meta_path = folder / BAG_METADATA
    info: dict[str, Any] = {}
    if meta_path.is_file():
        import yaml

        try:
            doc = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError, OSError) as exc:
            raise LogError(f"{where}: {BAG_METADATA} is not readable YAML ({str(exc).splitlines()[0]})") from None
        info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
        if not isinstance(info, dict):
            raise LogError(f"{where}: {BAG_METADATA}: expected a rosbag2_bagfile_information mapping, found "
                           f"{type(doc).__name__}")
    storage = str(info.get("storage_identifier", ""))
    listed = [str(p) for p in info.get("relative_file_paths") or []]
    if storage == "sqlite3" or any(p.endswith(".db3") for p in listed) or (not listed and any(folder.glob("*.db3"))):
        raise _Sqlite()
    if storage and storage != "mcap":
        raise LogError(f"{where}: {BAG_METADATA}: storage_identifier {storage!r}; expected 'mcap'")
    if listed:
        splits = [folder / p for p in listed]
        missing = [p for p in splits if not p.is_file()]
        if missing:
            raise LogError(f"{where}: {BAG_METADATA} lists the split {missing[0].name}, which is not in the folder")
        return splits
    splits = sorted(folder.glob("*.mcap"))
    if not splits:
        raise LogError(f"{where}: is a directory without .mcap files; expected an MCAP file or a ROS 2 bag "
                       f"folder ({BAG_METADATA} and .mcap splits)")
    return splits


def read_bag(folder: str | os.PathLike[str]) -> McapData:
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
        See :func:`bag_splits` and :func:`~.container.read_mcap`.
    """
    folder = Path(folder)
    try:
        splits = bag_splits(folder)
    except _Sqlite:
        return read_sqlite_bag(folder)
    parts = [read_mcap(p) for p in splits]
    # time order: splits by their first message (empty splits last, as listed)
    parts.sort(key=lambda d: (d.start_ns() is None, d.start_ns() or 0))
    out = McapData(path=folder, file_size=sum(d.file_size for d in parts), profile=parts[0].profile,
                   library=parts[0].library, complete=all(d.complete for d in parts),
                   data_end=all(d.data_end for d in parts))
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
    return out


__all__ = ["BAG_METADATA", "bag_splits", "read_bag", "read_source"]
