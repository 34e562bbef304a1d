"""Errors and warnings of log reading and rig files.

All errors are :class:`~servopneu.plant.errors.InputError` (bad input: the ``identify``
command prints the one-line message and exits with status 2).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from servopneu.plant.errors import InputError


class LogError(InputError):
    """A log that cannot be read as asked: names the file, the signal/topic/key, what was
    expected and what was found."""


class RigFileError(InputError):
    """A rig file (``--rig RIG.toml``) that is not valid: names the file and the key."""


class LogWarning(UserWarning):
    """Something in a log the reader worked around and the user should know: gaps, rate
    changes, rows dropped, a damaged file read with ``salvage=True``."""


def read_input_file(path: Path, what: str, expected: str, error: type[InputError]) -> bytes:
    """The bytes of a file the user named.

    Parameters
    ----------
    path : the file.
    what : what it is, for the message (``"log"``, ``"rig file"``).
    expected : what it should be (``"an MCAP file"``).
    error : the error type to raise.

    Returns
    -------
    bytes

    Raises
    ------
    InputError
        ``error`` saying "<what> <path>: ..." (no such file, a directory instead of
        ``expected``, unreadable).
    """
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{what} {path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{what} {path}: is a directory, expected {expected}") from None
    except OSError as exc:
        raise error(f"{what} {path}: cannot be read ({exc.strerror})") from None


def read_toml_file(path: Path, what: str, error: type[InputError]) -> dict[str, Any]:
    """The tables of a UTF-8 TOML file the user named (a rig file, a batch manifest).

    Parameters
    ----------
    path : the file.
    what : what it is, for the message (``"rig file"``, ``"manifest"``).
    error : the error type to raise.

    Returns
    -------
    dict

    Raises
    ------
    InputError
        ``error`` saying "<what> <path>: ..." (as :func:`read_input_file`; not UTF-8 text, naming the byte;
        not valid TOML, with tomllib's "(at line L, column C)").
    """
    raw = read_input_file(path, what, "a TOML file", error)
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {path}: not valid TOML: {exc}") from None


#: characters that would act on a terminal instead of being shown: C0 and C1 controls and DEL,
#: and the bidirectional overrides and isolates that reorder the text around them
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def escape_control(text: str) -> str:
    """``text`` with its control characters written as Python escapes (``\\x1b``, ``\\n``),
    for one line of terminal output that quotes names taken from a file (topics, types).

    Parameters
    ----------
    text : one line.

    Returns
    -------
    str
        Unchanged where it has no control character; escaping twice changes nothing more.
    """
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)
