"""What a ROS 2 bag folder's ``metadata.yaml`` says, and the pieces every bag reader shares:
the splits (file-compressed ones decompressed), the counts to compare with what was read,
and a message buffer in the in-memory form of an MCAP file.

rosbag2 writes ``metadata.yaml`` when a recording ends (``ros2 bag reindex`` rebuilds it). It
lists the splits (``relative_file_paths``), the storage (``storage_identifier``: ``mcap`` or
``sqlite3``), the compression (``compression_mode`` ``file``: each split is a zstd file,
``.mcap.zstd`` / ``.db3.zstd``; ``message``: each message's data is zstd), the messages per
topic (``topics_with_message_count``) and, from metadata version 8, ``ros_distro``.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from types import MappingProxyType

import numpy as np

from .compression import ZSTD_MAGIC, DecompressError, decompress_zstd_file
from .container import ChannelMessages, McapData, take
from .errors import LogError

BAG_METADATA = "metadata.yaml"

#: split file endings of each storage, file-compressed ones included
STORAGE_SUFFIXES: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "mcap": (".mcap", ".mcap.zstd"),
    "sqlite3": (".db3", ".db3.zstd"),
})

_HEAD = struct.Struct("<BQHIQQ")  # Message record: opcode, length, channel, sequence, log time, publish time


@dataclass(frozen=True)
class BagInfo:
    """A bag folder's ``metadata.yaml``: format ``version``, ``storage`` (``"mcap"`` or
    ``"sqlite3"``), the ``splits`` it lists (paths in the folder), ``compression``
    (``""``, ``"file"`` or ``"message"``; always zstd), ``ros_distro`` (``""`` if not
    recorded) and ``topic_counts`` (topic -> messages the recorder wrote)."""

    folder: Path
    version: int
    storage: str
    splits: tuple[Path, ...]
    compression: str = ""
    ros_distro: str = ""
    topic_counts: Mapping[str, int] = field(default_factory=dict)


def read_bag_info(folder: Path) -> BagInfo:
    """Parse a bag folder's ``metadata.yaml``.

    Parameters
    ----------
    folder : the bag folder (holding ``metadata.yaml``).

    Returns
    -------
    BagInfo

    Raises
    ------
    LogError
        Unreadable YAML, no ``rosbag2_bagfile_information`` mapping, a storage or
        compression this reader does not read, a listed split missing, no split at all.
    """
    where = f"log {folder}: {BAG_METADATA}"
    import yaml

    try:
        doc = yaml.safe_load((folder / BAG_METADATA).read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as exc:
        raise LogError(f"{where} is not readable YAML ({str(exc).splitlines()[0]})") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogError(f"{where}: expected a rosbag2_bagfile_information mapping, found {type(doc).__name__}")
    for key in ("relative_file_paths", "topics_with_message_count"):
        if not isinstance(info.get(key) or [], list):
            raise LogError(f"{where}: {key}: expected a list, found {type(info[key]).__name__}")
    listed = [str(p) for p in info.get("relative_file_paths") or []]
    storage = str(info.get("storage_identifier") or "")
    if not storage:  # old bags may leave it out: the splits say which
        storage = next((s for s, ends in STORAGE_SUFFIXES.items() for p in listed if p.endswith(ends)), "")
    if storage not in STORAGE_SUFFIXES:
        raise LogError(f"{where}: storage_identifier {storage!r}; expected 'mcap' or 'sqlite3'")
    mode = str(info.get("compression_mode") or "").lower()
    mode = "" if mode == "none" else mode
    compression_format = str(info.get("compression_format") or "")
    if mode not in ("", "file", "message"):
        raise LogError(f"{where}: compression_mode {info.get('compression_mode')!r}; expected FILE, MESSAGE or none")
    if mode and compression_format != "zstd":
        raise LogError(f"{where}: compression_format {compression_format!r}; this reader decompresses zstd only "
                       f"(decompress the bag with: ros2 bag convert)")
    splits = []
    for name in listed:
        # bags before metadata version 4 list paths with the folder's name in front
        path = folder / name if (folder / name).is_file() else folder / PurePath(name).name
        if not path.is_file():
            raise LogError(f"{where} lists the split {PurePath(name).name}, which is not in the folder")
        splits.append(path)
    if not splits:
        splits = sorted(p for p in folder.iterdir() if p.name.endswith(STORAGE_SUFFIXES[storage]) and p.is_file())
    if not splits:
        raise LogError(f"log {folder}: a ROS 2 bag ({storage} storage) without split files "
                       f"({' or '.join(STORAGE_SUFFIXES[storage])}) in the folder")
    counts: dict[str, int] = {}
    for entry in info.get("topics_with_message_count") or []:
        try:
            counts[str(entry["topic_metadata"]["name"])] = int(entry["message_count"])
        except (KeyError, TypeError, ValueError):
            raise LogError(f"{where}: a topics_with_message_count entry without topic_metadata.name and "
                           f"message_count: {str(entry)[:80]}") from None
    try:
        version = int(info.get("version", 0))
    except (TypeError, ValueError):
        raise LogError(f"{where}: version {info.get('version')!r}; expected an integer") from None
    return BagInfo(folder, version, storage, tuple(splits), mode, str(info.get("ros_distro") or ""),
                   MappingProxyType(counts))


def is_zstd(path: Path) -> bool:
    """Whether a file starts with a zstd frame (a file-compressed split; MCAP and SQLite
    files start with their own magic)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == ZSTD_MAGIC
    except OSError:
        return False


def split_bytes(info: BagInfo, split: Path) -> bytes:
    """The content of one split: the file itself, or decompressed if it is a zstd file
    (``compression_mode: file``, ``.mcap.zstd`` / ``.db3.zstd``).

    Parameters
    ----------
    info : the bag.
    split : one of ``info.splits``.

    Returns
    -------
    bytes

    Raises
    ------
    LogError
        The split cannot be read, or its zstd data is damaged.
    """
    try:
        data = split.read_bytes()
    except OSError as exc:
        raise LogError(f"log {info.folder}: split {split.name} cannot be read ({exc.strerror})") from None
    if data[:4] != ZSTD_MAGIC:
        return data
    try:
        return decompress_zstd_file(data)
    except DecompressError as exc:
        raise LogError(f"log {info.folder}: split {split.name} (zstd-compressed file) does not decompress: "
                       f"{exc}") from None


def decompress_message(info: BagInfo, data: bytes) -> bytes:
    """One message's data of a bag recorded with ``compression_mode: message`` (zstd).

    Raises
    ------
    LogError
        The data does not decompress.
    """
    try:
        return decompress_zstd_file(data)
    except DecompressError as exc:
        raise LogError(f"log {info.folder}: a message (zstd, compression_mode MESSAGE) does not decompress: "
                       f"{exc}") from None


def count_differences(info: BagInfo, data: McapData) -> list[str]:
    """Topics whose messages read differ from the count in ``metadata.yaml``.

    Parameters
    ----------
    info : the bag's metadata.
    data : what was read from its splits.

    Returns
    -------
    list of str
        One sentence per topic that differs (empty: every count agrees).
    """
    read: dict[str, int] = {}
    for cid, channel in data.channels.items():
        read[channel.topic] = read.get(channel.topic, 0) + data.count(cid)
    return [f"topic {topic}: {BAG_METADATA} counts {expected} messages, the {info.storage} splits hold "
            f"{read.get(topic, 0)}" for topic, expected in info.topic_counts.items() if read.get(topic, 0) != expected]


class MessageBuffer:
    """Messages read through another library, gathered as MCAP Message records in one
    buffer, so that payloads, log and publish times are where :class:`McapData` expects them."""

    def __init__(self) -> None:
        self._records: list[bytes] = []
        self._offsets: dict[int, list[int]] = {}
        self._times: dict[int, list[int]] = {}
        self._pos = 0

    def add(self, channel_id: int, log_time: int, data: bytes | memoryview, publish_time: int | None = None) -> None:
        """Append one message of a channel (log and publish time [ns]; publish time defaults to the log time)."""
        record = _HEAD.pack(0x05, 22 + len(data), channel_id, 0, log_time,
                            log_time if publish_time is None else publish_time) + bytes(data)
        self._offsets.setdefault(channel_id, []).append(self._pos)
        self._times.setdefault(channel_id, []).append(log_time)
        self._records.append(record)
        self._pos += len(record)

    def fill(self, out: McapData) -> None:
        """Put the messages into ``out`` (its buffer and per-channel message columns, each
        channel's in log-time order, as the bag libraries yield a bag's messages)."""
        out.buffer = np.frombuffer(b"".join(self._records), np.uint8)
        self._records = []
        for cid, offsets in self._offsets.items():
            start = np.asarray(offsets, dtype=np.int64)
            times = np.asarray(self._times[cid], dtype=np.int64)
            if len(times) > 1 and np.any(np.diff(times) < 0):  # splits out of order
                order = np.argsort(times, kind="stable")
                start, times = start[order], times[order]
            sizes = take(out.buffer, start + 1, "<u8").astype(np.int64) - 22
            out.messages[cid] = ChannelMessages(times, start + 31, sizes)


def bag_kind(info: BagInfo) -> str:
    """What the bag is, for reports: "ROS 2 bag, mcap storage, 5 splits, zstd-compressed files".

    Parameters
    ----------
    info : the bag's metadata.
    """
    parts = ["ROS 2 bag", f"{info.storage} storage", f"{len(info.splits)} split{'s' if len(info.splits) != 1 else ''}"]
    if info.compression:
        parts.append(f"zstd-compressed {'files' if info.compression == 'file' else 'messages'}")
    if info.ros_distro:
        parts.append(f"recorded on {info.ros_distro}")
    return ", ".join(parts)


__all__ = ["BAG_METADATA", "STORAGE_SUFFIXES", "BagInfo", "MessageBuffer", "bag_kind", "count_differences", "decompress_message",
           "is_zstd", "read_bag_info", "split_bytes"]
