"""Message payloads -> numpy columns, one channel and one field path at a time.

Fast paths decode the fixed layouts a rig log is made of straight from the file buffer with
vectorised gathers: ROS 2 CDR ``std_msgs/msg/Float64`` (and Float32),
``sensor_msgs/msg/FluidPressure`` and ``Temperature``, ``sensor_msgs/msg/JointState`` with
one joint; JSON is parsed in bulk (one ``json.loads`` per channel). Anything else goes
through the generic decoders (``mcap_ros2`` for CDR, ``json`` per message). Every fast
result is spot-checked against the generic decoder, which wins on any disagreement.

CDR (ROS 2, little-endian): a 4-byte encapsulation header (``00 01 00 00``), then fields at
offsets aligned to their size relative to the end of that header; a string is a u32 length
(including the NUL) and the bytes; a sequence a u32 count and the elements.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable, Mapping
from operator import itemgetter
from types import MappingProxyType
from typing import Any

import numpy as np

from servopneu.plant.errors import InputError

from .container import Channel, McapData, Schema, take
from .fieldpath import FieldPath, FieldPathError, list_fields

#: what the generic decoders (``json.loads``, ``mcap_ros2``'s CDR reader) raise on a damaged
#: or mismatched message: the CDR reader raises struct.error / IndexError past the data and
#: RuntimeError on a bad seek; JSON raises ValueError (and UnicodeDecodeError, a ValueError).
#: Anything else (AttributeError, TypeError, ...) is a bug and propagates.
DECODER_ERRORS: tuple[type[Exception], ...] = (struct.error, ValueError, IndexError, KeyError, EOFError, RuntimeError)


class DecodeError(InputError):
    """A message that cannot be decoded, or a field that is not a number."""


def _align(o: np.ndarray, n: int) -> np.ndarray:
    return (o + (n - 1)) // n * n


def _base(name: str) -> str:
    """``pkg/msg/Type`` and ``pkg/Type`` name the same ROS 2 type."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 and parts[1] == "msg" else name


def _cdr_le(buf: np.ndarray, start: np.ndarray) -> bool:
    return bool(np.all(buf[start] == 0) and np.all(buf[start + 1] == 1))


def _stamp_columns(buf: np.ndarray, b: np.ndarray, path: tuple) -> np.ndarray | None:
    """``header.stamp[.sec|.nanosec]`` of a message starting with std_msgs/Header at ``b``."""
    if path == ("header", "stamp", "sec"):
        return take(buf, b, "<i4")
    if path == ("header", "stamp", "nanosec"):
        return take(buf, b + 4, "<u4")
    if path == ("header", "stamp"):
        return take(buf, b, "<i4").astype(np.int64) * 1_000_000_000 + take(buf, b + 4, "<u4")
    return None


def _fast_float(buf: np.ndarray, start: np.ndarray, size: np.ndarray, path: tuple, kind: str) -> np.ndarray | None:
    width = 8 if kind == "<f8" else 4
    if path != ("data",) or np.any(size != 4 + width):
        return None
    return take(buf, start + 4, kind)


def _fast_header_scalar(field: str) -> Callable[..., np.ndarray | None]:
    """Layout ``Header header, float64 <field>, float64 variance`` (FluidPressure, Temperature)."""

    def decode(buf: np.ndarray, start: np.ndarray, size: np.ndarray, path: tuple) -> np.ndarray | None:
        b = start + 4
        if np.any(size < 16):
            return None
        o = _align(12 + take(buf, b + 8, "<u4").astype(np.int64), 8)
        if np.any(o + 16 > size - 4):
            return None
        if path == (field,):
            return take(buf, b + o, "<f8")
        if path == ("variance",):
            return take(buf, b + o + 8, "<f8")
        return _stamp_columns(buf, b, path)

    return decode


def _fast_joint_state(buf: np.ndarray, start: np.ndarray, size: np.ndarray, path: tuple) -> np.ndarray | None:
    """``sensor_msgs/msg/JointState`` with one joint name; ``position|velocity|effort[i]``."""
    b, end = start + 4, size - 4
    if np.any(size < 36):
        return None
    stamp = _stamp_columns(buf, b, path)
    if stamp is not None:
        return stamp
    o = _align(12 + take(buf, b + 8, "<u4").astype(np.int64), 4)
    if np.any(o + 8 > end) or np.any(take(buf, b + o, "<u4") != 1):
        return None
    o = o + 8 + take(buf, b + o + 4, "<u4").astype(np.int64)  # the one name string
    for name in ("position", "velocity", "effort"):
        o = _align(o, 4)
        if np.any(o + 4 > end):
            return None
        count = take(buf, b + o, "<u4").astype(np.int64)
        o = o + 4
        data = np.where(count > 0, _align(o, 8), o)
        if np.any(data + 8 * count > end):
            return None
        if len(path) == 2 and path[0] == name and isinstance(path[1], int):
            if np.any(count <= path[1]):
                return None  # the generic path reports which message is short
            return take(buf, b + data + 8 * path[1], "<f8")
        o = data + 8 * count
    return None


_FAST_CDR: Mapping[str, Callable[..., np.ndarray | None]] = MappingProxyType({
    "std_msgs/Float64": lambda buf, s, n, p: _fast_float(buf, s, n, p, "<f8"),
    "std_msgs/Float32": lambda buf, s, n, p: _fast_float(buf, s, n, p, "<f4"),
    "sensor_msgs/FluidPressure": _fast_header_scalar("fluid_pressure"),
    "sensor_msgs/Temperature": _fast_header_scalar("temperature"),
    "sensor_msgs/JointState": _fast_joint_state,
})


def _extract(objects: list[Any], path: FieldPath) -> list[Any]:
    """``path`` applied to every decoded message (fast comprehension for dict paths)."""
    parts = path.parts
    try:
        if len(parts) == 1 and isinstance(parts[0], str) and isinstance(objects[0], dict):
            return list(map(itemgetter(parts[0]), objects))
        if len(parts) == 2 and isinstance(objects[0], dict) and all(isinstance(p, str) for p in parts):
            a, b = parts
            return [o[a][b] for o in objects]
    except (KeyError, TypeError, IndexError):
        pass  # resolve each message to say which one lacks the field
    return [_resolve(path, obj, k) for k, obj in enumerate(objects)]


def _resolve(path: FieldPath, obj: Any, k: int) -> Any:
    try:
        return path.resolve(obj)
    except FieldPathError as exc:
        raise FieldPathError(f"field {path.text!r}: {exc} in message {k}; the message has fields "
                             f"{', '.join(list_fields(obj))}") from None


def _as_float(values: list[Any], path: FieldPath) -> np.ndarray:
    bad = next((v for v in values if not isinstance(v, (int, float, np.number))), None)
    if bad is None:
        return np.asarray(values, dtype=np.float64)
    hint = f"; add an index, e.g. {path.text}[0]" if isinstance(bad, (list, tuple)) else ""
    raise DecodeError(f"field {path.text!r} is {type(bad).__name__} ({str(bad)[:40]}), expected a number{hint}")


def stamp_ns(value: Any, path: FieldPath) -> int:
    """A decoded stamp as integer nanoseconds.

    Parameters
    ----------
    value : the stamp field of a decoded message (object or dict).
    path : its field path (for the message).

    Returns
    -------
    int
        [ns]

    Raises
    ------
    DecodeError
        It is not a stamp with ``sec`` and ``nanosec`` (or ``secs``/``nsecs``, or
        ``seconds``/``nanos``), e.g. a plain number of seconds.
    """
    def get(name: str) -> Any:
        return value[name] if isinstance(value, dict) else getattr(value, name)

    try:
        # ROS 2 sec/nanosec, ROS 1 secs/nsecs, protobuf Timestamp seconds/nanos
        for sec_name, nsec_names in (("sec", ("nanosec", "nsec")), ("secs", ("nsecs",)), ("seconds", ("nanos",))):
            try:
                sec = get(sec_name)
            except (KeyError, AttributeError):
                continue
            for name in nsec_names:
                try:
                    return int(sec) * 1_000_000_000 + int(get(name))
                except (KeyError, AttributeError):
                    continue
        raise KeyError("sec")
    except (KeyError, AttributeError, TypeError, ValueError):
        raise DecodeError(f"time {path.text!r}: expected a stamp with sec and nanosec (or secs and nsecs, or "
                          f"seconds and nanos), "
                          f"found {str(value)[:60]}") from None


#: the ``mcap`` decoder factories tried for encodings other than JSON: (module, what it
#: decodes), in order; a factory whose package is not installed is skipped
DECODER_FACTORIES: tuple[tuple[str, str], ...] = (
    ("mcap_ros2.decoder", "'cdr' with a 'ros2msg' schema"),
    ("mcap_ros1.decoder", "'ros1' with a 'ros1msg' schema"),
    ("mcap_protobuf.decoder", "'protobuf' with a 'protobuf' schema"),
)


def make_decoder(channel: Channel, schema: Schema | None) -> Callable[[bytes], Any]:
    """The generic decoder for a channel: ``json.loads``, else the first ``mcap`` decoder
    factory (:data:`DECODER_FACTORIES`) that decodes its encoding.

    Decoded protobuf messages become plain dicts and lists (every field, defaults included),
    so field paths read them as they read JSON; ROS 1 and ROS 2 messages are objects whose
    attributes are their fields.

    Parameters
    ----------
    channel : the channel (its message encoding).
    schema : its schema, or None.

    Returns
    -------
    callable
        Message data (bytes) -> decoded message; it raises one of :data:`DECODER_ERRORS`
        on a damaged message.

    Raises
    ------
    DecodeError
        No factory decodes the encoding, or the schema cannot be parsed.
    """
    if channel.message_encoding == "json":
        return json.loads
    import importlib

    from mcap.records import Schema as McapSchema

    record = None if schema is None else McapSchema(id=schema.id, data=schema.data, encoding=schema.encoding, name=schema.name)
    for module, _ in DECODER_FACTORIES:
        try:
            factory = importlib.import_module(module).DecoderFactory()
        except ImportError:  # that encoding's package is not installed
            continue
        try:
            decoder = factory.decoder_for(channel.message_encoding, record)
        except Exception as exc:  # the schema parsers raise assorted errors
            raise DecodeError(f"schema {schema.name if schema else None!r} ({schema.encoding if schema else 'none'}) "
                              f"cannot be parsed ({type(exc).__name__}: {exc})") from None
        if decoder is not None:
            return _guarded(decoder, module == "mcap_protobuf.decoder")
    found = f"{channel.message_encoding!r}" + (f" with schema encoding {schema.encoding!r}" if schema else " without a schema")
    expected = ", ".join(what for _, what in DECODER_FACTORIES)
    raise DecodeError(f"message encoding {found} is not supported; expected 'json', {expected}")


def _guarded(decoder: Callable[[bytes], Any], protobuf: bool) -> Callable[[bytes], Any]:
    """``decoder`` raising ValueError for damaged data (the factories' own error types vary)."""
    if not protobuf:
        def decode(data: bytes) -> Any:
            try:
                return decoder(data)
            except DECODER_ERRORS:
                raise
            except Exception as exc:  # genpy's DeserializationError and kin: a damaged message
                if type(exc).__module__.split(".")[0] in ("builtins",):
                    raise  # TypeError, AttributeError, ...: a bug
                raise ValueError(f"{type(exc).__name__}: {exc}") from None
        return decode
    from google.protobuf.message import DecodeError as ProtobufDecodeError

    def decode_protobuf(data: bytes) -> Any:
        try:
            return _proto_plain(decoder(data))
        except ProtobufDecodeError as exc:
            raise ValueError(f"protobuf: {exc}") from None

    return decode_protobuf


def _proto_plain(message: Any) -> Any:
    """A protobuf message as dicts and lists, every field present (proto3 omits defaults on
    the wire: a 0.0 is still a value)."""
    out = {}
    for fd in message.DESCRIPTOR.fields:
        value = getattr(message, fd.name)
        if fd.message_type is not None:
            if fd.message_type.GetOptions().map_entry:
                out[fd.name] = {k: _proto_plain(v) if hasattr(v, "DESCRIPTOR") else v for k, v in value.items()}
            elif _is_repeated(fd):
                out[fd.name] = [_proto_plain(v) for v in value]
            else:
                out[fd.name] = _proto_plain(value)
        else:
            out[fd.name] = list(value) if _is_repeated(fd) else value
    return out


def _is_repeated(fd: Any) -> bool:
    repeated = getattr(fd, "is_repeated", None)  # protobuf >= 5.x; label is deprecated there
    return bool(repeated) if repeated is not None else fd.label == fd.LABEL_REPEATED


class ChannelDecoder:
    """Decodes the channels of one :class:`McapData` (decoded messages cached per channel).

    ``decoders``: a channel id -> generic decoder cache to share between instances (one per
    slice of a file read chunk by chunk, :mod:`.chunked`), so a schema is parsed once.
    """

    def __init__(self, data: McapData, *, fast: bool = True,
                 decoders: dict[int, Callable[[bytes], Any]] | None = None) -> None:
        self.data = data
        self.fast = fast
        self._objects: dict[int, list[Any]] = {}
        self._compact: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._decoders: dict[int, Callable[[bytes], Any]] = {} if decoders is None else decoders

    def describe(self, channel_id: int) -> str:
        schema = self.data.schema_of(channel_id)
        return schema.name if schema is not None and schema.name else self.data.channels[channel_id].message_encoding

    def _decoder(self, channel_id: int) -> Callable[[bytes], Any]:
        decoder = self._decoders.get(channel_id)
        if decoder is None and channel_id in self.data.undecodable:
            raise DecodeError(f"its messages cannot be decoded: {self.data.undecodable[channel_id]}")
        if decoder is None:
            decoder = make_decoder(self.data.channels[channel_id], self.data.schema_of(channel_id))
            self._decoders[channel_id] = decoder
        return decoder

    def decode_one(self, channel_id: int, k: int) -> Any:
        """Message ``k`` (file order) of a channel through the generic decoder.

        Raises
        ------
        DecodeError
            The message does not decode (names the message and its log time [ns]).
        """
        try:
            return self._decoder(channel_id)(self.data.payload(channel_id, k))
        except DecodeError:
            raise
        except DECODER_ERRORS as exc:
            t = self.data.messages[channel_id].log_time[k]
            raise DecodeError(f"message {k} (log time {t} ns) cannot be decoded as {self.describe(channel_id)} ({exc})") from None

    def objects(self, channel_id: int) -> list[Any]:
        """Every message of a channel, decoded (bulk JSON, else one by one)."""
        if channel_id in self._objects:
            return self._objects[channel_id]
        m = self.data.messages[channel_id]
        objects = None
        if self.data.channels[channel_id].message_encoding == "json" and self.fast:
            buf = memoryview(self.data.buffer)
            try:
                objects = json.loads(b"[" + b",".join(buf[s:s + n] for s, n in zip(m.start.tolist(), m.size.tolist())) + b"]")
            except ValueError:
                objects = None  # find the bad message one by one
        if objects is None or len(objects) != len(m):
            objects = [self.decode_one(channel_id, k) for k in range(len(m))]
        self._objects[channel_id] = objects
        return objects

    def _fast(self, channel_id: int, path: FieldPath, as_stamp: bool = False) -> np.ndarray | None:
        if not self.fast:
            return None
        channel, schema = self.data.channels[channel_id], self.data.schema_of(channel_id)
        if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
            return None
        decoder = _FAST_CDR.get(_base(schema.name))
        m = self.data.messages[channel_id]
        if decoder is None or len(m) == 0:
            return None
        buf, start, size = self._compacted(channel_id)
        if not _cdr_le(buf, start):
            return None
        values = decoder(buf, start, size, path.parts)
        if values is None:
            return None
        # A same-named type with another definition would decode to garbage: compare a few
        # messages with the generic decoder (exactly) before trusting the layout.
        for k in sorted({0, len(m) // 2, len(m) - 1}):
            try:
                ref = path.resolve(self.decode_one(channel_id, k))
                if as_stamp:
                    ref = stamp_ns(ref, path)
                if not isinstance(ref, (int, float)) or not (ref == values[k] or (math.isnan(ref) and math.isnan(values[k]))):
                    return None
            except InputError:
                return None
        return values

    def _compacted(self, channel_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(buffer, starts, sizes) of a channel's payloads; equal-sized payloads are first
        copied next to each other (one gather), so the field gathers run sequentially."""
        if channel_id not in self._compact:
            m = self.data.messages[channel_id]
            size = int(m.size[0])
            if size > 0 and np.all(m.size == size):
                block = take(self.data.buffer, m.start, np.dtype((np.void, size)))
                starts = np.arange(len(m), dtype=np.int64) * size
                self._compact[channel_id] = (block.view(np.uint8), starts, m.size)
            else:
                self._compact[channel_id] = (self.data.buffer, m.start, m.size)
        return self._compact[channel_id]

    def values(self, channel_id: int, path: FieldPath) -> np.ndarray:
        """The field ``path`` of every message of a channel.

        Parameters
        ----------
        channel_id : the channel.
        path : the field.

        Returns
        -------
        numpy.ndarray
            float64, raw (logged) units, file order.

        Raises
        ------
        DecodeError, FieldPathError
            A message does not decode, lacks the field, or its value is not a number.
        """
        values = self._fast(channel_id, path)
        if values is not None:
            return values.astype(np.float64, copy=False)
        return _as_float(_extract(self.objects(channel_id), path), path)

    def stamps(self, channel_id: int, time: str, path: FieldPath | None) -> np.ndarray:
        """Time stamps of every message of a channel.

        Parameters
        ----------
        channel_id : the channel.
        time : ``"log_time"``, ``"publish_time"``, or the text of a stamp field path.
        path : the parsed stamp field path (None for log or publish time).

        Returns
        -------
        numpy.ndarray
            int64 [ns], file order.

        Raises
        ------
        DecodeError, FieldPathError
            A message does not decode or its stamp is not ``{sec, nanosec}``.
        """
        m = self.data.messages[channel_id]
        if path is None:
            return self.data.publish_time(channel_id) if time == "publish_time" else m.log_time
        fast = self._fast(channel_id, path, as_stamp=True) if path.parts == ("header", "stamp") else None
        if fast is not None:
            return fast.astype(np.int64)
        return np.asarray([stamp_ns(v, path) for v in _extract(self.objects(channel_id), path)], dtype=np.int64)
