"""ROS 2 bags in the SQLite3 storage (``.db3``, the default before ROS 2 Iron), read through
the ``rosbags`` library into the same in-memory form as an MCAP file.

Each split is opened on its own (``rosbags.rosbag2.Reader`` on the ``.db3`` file), so every
message it holds is read: the folder reader of ``rosbags`` matches each connection's QoS in
``metadata.yaml`` against the one in the ``.db3`` and silently drops the messages of a
connection where they differ. Connections of the splits are joined by topic and type.

Message definitions: the one stored in the bag (Iron and later, ``ros2msg``), else one
generated in ROS 2 syntax from a ``rosbags`` type store. The store is the bag's distribution
where ``metadata.yaml`` names it (``ros_distro``, metadata version 8 on), else the release its
metadata version was introduced with, then its neighbours; the first that decodes sample
messages of every connection is used (a type's layout may change between releases). A
connection whose type no store knows is kept with its count and marked undecodable.
Without ``rosbags`` installed the bag is refused with the command that converts it.
"""

from __future__ import annotations

import struct
import tempfile
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from .bagfiles import BagInfo, MessageBuffer, bag_kind, decompress_message, is_zstd, split_bytes
from .container import Channel, McapData, Schema
from .errors import LogError

CONVERT = ("convert it to MCAP: ros2 bag convert -i {bag} -o out.yaml, with out.yaml holding "
           "'output_bags: [{{uri: {bag}_mcap, storage_id: mcap}}]'")

#: the ROS 2 type stores of ``rosbags``, oldest first
DISTROS: tuple[str, ...] = ("dashing", "eloquent", "foxy", "galactic", "humble", "iron", "jazzy", "kilted", "lyrical")
#: the release that introduced each rosbag2 metadata version (rosbag2's version history:
#: 2 field sizes, 3 compression, 4 QoS, 5 per-file metadata, 6 custom data, 7 type hashes,
#: 8 ros_distro, 9 QoS enums); a recorder writes its version until a later release changes it
VERSION_RELEASE = {1: "dashing", 2: "dashing", 3: "eloquent", 4: "foxy", 5: "galactic", 6: "humble", 7: "iron",
                   8: "jazzy", 9: "kilted"}


def read_sqlite_bag(info: BagInfo) -> McapData:
    """A ``.db3`` bag folder as one log (each channel's messages in time order).

    Parameters
    ----------
    info : the bag's ``metadata.yaml`` (storage ``sqlite3``).

    Returns
    -------
    McapData
        Named by the folder; ``file_size`` the splits' total on disk (compressed or not);
        ``undecodable`` names the channels without a usable definition; ``kind`` says where
        the definitions came from.

    Raises
    ------
    LogError
        ``rosbags`` is not installed (the line says how to convert the bag), or it cannot read
        a split (names the folder, the split and what ``rosbags`` said).
    """
    where = f"log {info.folder}"
    try:
        import apsw
        from rosbags.interfaces import MessageDefinitionFormat
        from rosbags.rosbag2 import Reader, ReaderError
    except ImportError:
        raise LogError(f"{where}: a ROS 2 bag in the SQLite3 storage (.db3), which needs the rosbags package "
                       f"(pip install rosbags); or " + CONVERT.format(bag=info.folder)) from None
    out = McapData(path=info.folder, file_size=sum(p.stat().st_size for p in info.splits), profile="ros2",
                   library="rosbags (sqlite3)", complete=True, data_end=True)
    buffer = MessageBuffer()
    keys: dict[tuple[str, str], int] = {}  # (topic, type) -> channel id
    stored: dict[int, str] = {}  # channel id -> ros2msg definition stored in the bag
    formats: dict[int, str] = {}
    compressed = [is_zstd(p) for p in info.splits]
    with tempfile.TemporaryDirectory(prefix="servopneu-bag-") if any(compressed) else nullcontext() as tmp:
        for split, zstd in zip(info.splits, compressed):
            path = _decompressed(info, split, Path(tmp)) if zstd else split
            try:
                with Reader(path) as reader:
                    ids = {}
                    for conn in reader.connections:
                        cid = keys.setdefault((conn.topic, conn.msgtype), len(keys) + 1)
                        ids[conn.id] = cid
                        formats.setdefault(cid, conn.ext.serialization_format)
                        if conn.msgdef.format == MessageDefinitionFormat.MSG and conn.msgdef.data:
                            stored.setdefault(cid, conn.msgdef.data)
                    for conn, timestamp, raw in reader.messages():
                        buffer.add(ids[conn.id], timestamp, decompress_message(info, raw)
                                   if info.compression == "message" else raw)
            except (ReaderError, apsw.Error) as exc:
                raise LogError(f"{where}: split {split.name}: rosbags cannot read it ({exc})") from None
            except UnicodeDecodeError as exc:  # a damaged topic or type name in the database
                raise LogError(f"{where}: split {split.name}: a text column is damaged, not UTF-8 ({exc})") from None
    buffer.fill(out)
    types = {cid: msgtype for (_, msgtype), cid in keys.items()}
    definitions, source = _definitions(out, types, stored, formats, info)
    for (topic, msgtype), cid in keys.items():
        out.schemas[cid] = Schema(cid, msgtype, "ros2msg", definitions.get(cid, "").encode())
        out.channels[cid] = Channel(cid, cid, topic, "cdr", {})
    out.kind = bag_kind(info)
    if source:
        out.notes.append(f"message definitions: {source}")
    return out


def _decompressed(info: BagInfo, split: Path, tmp: Path) -> Path:
    """A file-compressed split (``.db3.zstd``) written out decompressed (SQLite reads files)."""
    path = tmp / (split.name.removesuffix(".zstd").removesuffix(".db3") + ".db3")  # rosbags picks the storage by suffix
    path.write_bytes(split_bytes(info, split))
    return path


def _definitions(out: McapData, types: dict[int, str], stored: dict[int, str], formats: dict[int, str],
                 info: BagInfo) -> tuple[dict[int, str], str]:
    """(channel id -> ros2msg definition, a phrase saying where they came from); channels
    left without one get their reason in ``out.undecodable``."""
    from rosbags.typesys import Stores, get_typestore

    definitions: dict[int, str] = {}
    need, broken = [], []
    for cid, msgtype in types.items():
        if formats.get(cid, "cdr") != "cdr":
            out.undecodable[cid] = f"serialization format {formats[cid]!r}; this reader decodes cdr"
        elif cid in stored and _stored_trial(stored[cid], out, cid, msgtype) == "ok":
            definitions[cid] = stored[cid]
        else:
            need.append(cid)
            if cid in stored:  # a definition stored that does not fit its own messages
                broken.append(msgtype)
    stored_note = "stored in the bag" + (f" (not those of {', '.join(broken)}: incomplete or not fitting their messages)"
                                         if broken else "") if definitions or broken else ""
    if not need:
        return definitions, stored_note

    order = _release_order(info)
    results: dict[str, dict[int, str]] = {}  # release -> channel id -> "ok" | "unknown" | "fails"
    stores: dict[str, Any] = {}
    for release in order:
        stores[release] = get_typestore(Stores[f"ROS2_{release.upper()}"])
        results[release] = {cid: _trial(stores[release], out, cid, types[cid]) for cid in need}
        if all(r == "ok" for r in results[release].values()):
            break
    # the release that decodes the most connections, the closest on a tie
    chosen = max(results, key=lambda r: (sum(v == "ok" for v in results[r].values()), -order.index(r)))
    others = []
    for cid in need:
        release = next((r for r in [chosen, *results] if results[r][cid] == "ok"), None)
        if release is None:
            fails = [r for r in results if results[r][cid] == "fails"]
            out.undecodable[cid] = (
                f"its messages do not decode with the {types[cid]} definition of rosbags' ROS 2 "
                f"{', '.join(r.capitalize() for r in fails)} types" if fails else
                f"the bag stores no definition of {types[cid]} and rosbags does not know the type")
            continue
        if release != chosen:
            others.append(f"{types[cid]} from {release.capitalize()}")
        definitions[cid] = stores[release].generate_msgdef(types[cid], ros_version=2)[0]
    if not any(cid in definitions for cid in need):
        return definitions, stored_note
    named = order[0] == info.ros_distro.lower()
    said = ("the distribution metadata.yaml names" if named and chosen == order[0] else
            f"the release closest to {order[0].capitalize()} ({'named in metadata.yaml' if named else f'metadata version {info.version}'})"
            f" whose definitions decode the messages")
    source = f"generated from rosbags' ROS 2 {chosen.capitalize()} types ({said})"
    if others:
        source += f"; {', '.join(others)}"
    return definitions, f"{stored_note}; others {source}" if stored_note else source


def _release_order(info: BagInfo) -> list[str]:
    """The releases to try: the one ``metadata.yaml`` names, else the one its version was
    introduced with; then its neighbours, later ones first (a version stays in use after the
    release that introduced it)."""
    named = info.ros_distro.lower()
    start = named if named in DISTROS else "kilted" if named == "rolling" else VERSION_RELEASE.get(info.version, "humble")
    i0 = DISTROS.index(start)
    return sorted(DISTROS, key=lambda r: (abs(DISTROS.index(r) - i0), DISTROS.index(r) < i0))


def _stored_trial(text: str, data: McapData, cid: int, msgtype: str) -> str:
    """Whether a definition stored in the bag (``ros2msg``, dependencies after ``MSG:``
    lines) decodes the channel's messages: "ok" or "fails" (also when it does not parse or
    names a type it does not define)."""
    from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    try:
        store.register(get_types_from_msg(text, msgtype))
        store.get_msgdef(msgtype)  # every type it names is defined
    except (TypesysError, KeyError, ValueError):
        return "fails"
    return "ok" if _trial(store, data, cid, msgtype) == "ok" else "fails"


def _trial(store: Any, data: McapData, cid: int, msgtype: str) -> str:
    """Whether a store's definition of a type decodes a channel's first, middle and last
    message exactly (rosbags checks that the whole message is used): "ok", "unknown" (the
    store lacks the type) or "fails"."""
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    if msgtype not in store.fielddefs:
        return "unknown"
    n = data.count(cid)
    try:
        for k in sorted({0, n // 2, n - 1} if n else set()):
            store.deserialize_cdr(data.payload(cid, k), msgtype)
    except TypesysError:
        return "unknown"  # a field's type the store lacks
    except (SerdeError, struct.error, ValueError, IndexError):  # the layout does not fit these messages
        return "fails"
    return "ok"


__all__ = ["CONVERT", "read_sqlite_bag"]
