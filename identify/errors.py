"""Errors of the ``identify`` command itself (log and rig file errors: :mod:`.logs.errors`).

Kept apart from :mod:`.cli` so the command imports ``servopneu.plant`` (numba) only when it
has an error to raise, not to print its help.
"""

from __future__ import annotations

from servopneu.plant.errors import InputError


class UsageError(InputError):
    """Bad command-line usage (exit status 2)."""
