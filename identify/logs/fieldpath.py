"""Field paths into decoded messages: names, dots and ``[index]``, e.g. ``position[0]``,
``header.stamp.sec``, ``data``.

A path is parsed once into a tuple of accessors (``str`` for a field or key, ``int`` for an
index) and then applied to every decoded message (attribute objects from ``mcap_ros2`` or
JSON dicts).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from servopneu.plant.errors import InputError

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INDEX = re.compile(r"\[([0-9]+)\]")


class FieldPathError(InputError):
    """A field path with bad syntax, or one that a message does not have."""


@dataclass(frozen=True)
class FieldPath:
    """A parsed field path: ``text`` as written, ``parts`` the accessors."""

    text: str
    parts: tuple[str | int, ...]

    @classmethod
    def parse(cls, text: str) -> FieldPath:
        """Parse a field path such as ``position[0]`` or ``header.stamp``.

        Parameters
        ----------
        text : names, dots and ``[index]``.

        Returns
        -------
        FieldPath

        Raises
        ------
        FieldPathError
            Says which character is wrong.
        """
        if not isinstance(text, str):
            raise FieldPathError(f"expected a field path string, found {text!r}")
        parts: list[str | int] = []
        pos = 0
        expect_name = True
        while pos < len(text):
            if expect_name:
                match = _NAME.match(text, pos)
                if match is None:
                    raise FieldPathError(
                        f"field path {text!r}: expected a field name at character {pos + 1}, "
                        f"found {text[pos:pos + 1]!r} (a path is names, dots and [index], e.g. position[0])"
                    )
                parts.append(match.group())
                pos = match.end()
                expect_name = False
            elif text[pos] == ".":
                pos += 1
                expect_name = True
            elif text[pos] == "[":
                match = _INDEX.match(text, pos)
                if match is None:
                    raise FieldPathError(
                        f"field path {text!r}: expected [non-negative integer] at character {pos + 1}"
                    )
                parts.append(int(match.group(1)))
                pos = match.end()
            else:
                raise FieldPathError(
                    f"field path {text!r}: expected '.' or '[' at character {pos + 1}, found {text[pos]!r}"
                )
        if expect_name:
            what = "is empty" if not text else "ends with '.'"
            raise FieldPathError(f"field path {text!r} {what}; expected e.g. 'data' or 'position[0]'")
        return cls(text, tuple(parts))

    def __str__(self) -> str:
        return self.text

    def resolve(self, message: Any) -> Any:
        """The value at this path in a decoded message.

        Parameters
        ----------
        message : a decoded message (dicts and lists from JSON, objects from CDR).

        Returns
        -------
        Any
            The value at the path.

        Raises
        ------
        FieldPathError
            The path does not exist in the message (says where it stops).
        """
        value = message
        for depth, part in enumerate(self.parts):
            value = _step(value, part, self, depth)
        return value


def _step(value: Any, part: str | int, path: FieldPath, depth: int) -> Any:
    where = _prefix(path.parts[:depth])
    if isinstance(part, int):
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise FieldPathError(f"{where or 'message'} is not a sequence, so [{part}] does not apply")
        try:
            return value[part]
        except IndexError:
            raise FieldPathError(f"{where} has {len(value)} element(s), so [{part}] does not exist") from None
    if isinstance(value, Mapping):
        if part in value:
            return value[part]
    elif part in _slots(value):
        return getattr(value, part)
    raise FieldPathError(f"{_prefix(path.parts[:depth + 1])} does not exist")


def _slots(value: Any) -> tuple[str, ...]:
    slots = getattr(type(value), "__slots__", None)
    if isinstance(slots, (list, tuple)) and slots:
        return tuple(slots)
    if hasattr(value, "__dict__"):
        return tuple(vars(value))
    return ()


def _prefix(parts: tuple[str | int, ...]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def list_fields(message: Any, limit: int = 40) -> list[str]:
    """The leaf field paths of a decoded message, to say what a rig file could map.

    Parameters
    ----------
    message : a decoded message.
    limit : at most this many paths.

    Returns
    -------
    list of str
        Paths such as ``header.stamp.sec``; sequences shown by their first element, empty
        ones as ``name[]``.
    """
    out: list[str] = []

    def walk(value: Any, prefix: str, depth: int) -> None:
        if len(out) >= limit:
            return
        if depth > 8:
            out.append(prefix)
        elif isinstance(value, Mapping):
            for key, item in value.items():
                walk(item, f"{prefix}.{key}" if prefix else str(key), depth + 1)
        elif isinstance(value, (list, tuple)):
            if value:
                walk(value[0], f"{prefix}[0]", depth + 1)
            else:
                out.append(f"{prefix}[]")
        elif _slots(value) and not isinstance(value, (str, bytes, int, float)):
            for key in _slots(value):
                walk(getattr(value, key), f"{prefix}.{key}" if prefix else key, depth + 1)
        else:
            out.append(prefix)

    walk(message, "", 0)
    return out
