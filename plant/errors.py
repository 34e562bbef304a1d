"""Exceptions of the workbench.

Every error caused by bad input (a file, a key, a value) derives from
:class:`InputError`, a :class:`ValueError`; the ``identify`` command turns it
into one line and exit status 2. Anything else escaping is a bug (exit 1).
"""

from __future__ import annotations


class ServopneuError(Exception):
    """Base class of all servopneu errors."""


class InputError(ServopneuError, ValueError):
    """Bad input: the message says where, what was expected and what was found."""


class ParameterError(InputError):
    """A parameter value that is not admissible (non-finite, out of bounds, wrong sign)."""


class BundleError(InputError):
    """A parameter bundle that cannot be read or is not valid."""


class MissingSectionError(BundleError):
    """A bundle lacks a section (``valve``, ``friction``) that an operation needs; the message names
    the section and the ``identify`` command that makes it."""


class AccuracyWarning(UserWarning):
    """A numerical method hit a limit that may cost accuracy (e.g. the simulator's substep cap)."""


class StabilityWarning(UserWarning):
    """Controller gains or friction parameters outside a published stability/passivity condition."""
