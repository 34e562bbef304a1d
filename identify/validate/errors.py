"""The error of ``identify validate``'s inputs (kept apart from the result types, which the report writer
only annotates with)."""

from __future__ import annotations

from servopneu.plant.errors import InputError


class ValidationError(InputError):
    """Input validation cannot work with: names the log, file or argument."""
