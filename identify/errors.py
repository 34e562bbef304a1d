"""Errors and warnings of log reading and rig files.

All errors are :class:`~servopneu.plant.errors.InputError` (bad input: the ``identify``
command prints the one-line message and exits with status 2).
"""

from __future__ import annotations

from servopneu.plant.errors import InputError


class LogError(InputError):
    """A log that cannot be read as asked: names the file, the signal/topic/key, what was
    expected and what was found."""


class RigFileError(InputError):
    """A rig file (``--rig RIG.toml``) that is not valid: names the file and the key."""


class LogWarning(UserWarning):
    """Something in a log the reader worked around and the user should know: gaps, rate
    changes, rows dropped, a damaged file read with ``salvage=True``."""
