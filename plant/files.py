"""Atomic file writes: a failed run never leaves a half-written or damaged file behind."""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def _target_mode(path: Path) -> int:
    """An existing file's permissions, else what a plain ``open`` would give (0666 less the umask)."""
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; where a folder cannot be opened, as on Windows, a no-op)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[Any]], Any], *, binary: bool = True) -> Path:
    """Run ``write(file)`` on a temporary file next to ``path``, fsync it, rename it into place, fsync the folder.

    The permissions of an existing file are kept (``mkstemp`` alone would leave 0600); a failure
    at any point removes the temporary file and leaves an existing ``path`` as it was.

    Parameters
    ----------
    path : the file to write (its folder is created)
    write : called with the open temporary file
    binary : open it in binary mode (else UTF-8 text)

    Returns
    -------
    Path : ``path``

    Raises
    ------
    Whatever ``write`` raises; OSError from the disk (the existing file is kept).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = _target_mode(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # text as given: no newline translation (a CRLF file stays CRLF, an LF one LF, on every system)
        with (os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="")) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
        _fsync_folder(path.parent)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, line endings as they are in ``text``) to ``path`` atomically (:func:`atomic_write`).

    Parameters
    ----------
    path : the file; text : its new content

    Returns
    -------
    Path : ``path``
    """
    return atomic_write(path, lambda fh: fh.write(text), binary=False)


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 digest of a file's bytes (read in 1 MiB blocks); of a folder (a ROS 2 bag:
    metadata.yaml and .mcap splits), the digest of its files' names and digests in name order.

    Parameters
    ----------
    path : the file or folder

    Returns
    -------
    str : 64 lowercase hexadecimal digits

    Raises
    ------
    OSError : when the file cannot be read.
    """
    digest = hashlib.sha256()
    if os.path.isdir(path):  # a log may be a bag folder (servopneu.identify.logs.sources)
        for name in sorted(os.listdir(path)):
            child = os.path.join(path, name)
            if os.path.isfile(child):
                digest.update(name.encode() + b"\0" + bytes.fromhex(sha256_file(child)))
        return digest.hexdigest()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
