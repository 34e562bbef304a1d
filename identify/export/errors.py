"""Errors of ``identify export``."""

from __future__ import annotations

from servopneu.plant.errors import InputError, ServopneuError


class ExportError(InputError):
    """A bundle, rig file, log or setting the export cannot work with (exit status 2, one line)."""


class CompileError(ServopneuError, RuntimeError):
    """The C compiler rejected the exported code or warned about it: a defect of the generator or
    of the compiler installation, not of the user's input (exit status 1, with the compiler's output)."""
