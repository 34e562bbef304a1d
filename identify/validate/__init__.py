"""``identify validate``: replay logged closed-loop runs with a bundle and judge it.

:func:`validate_bundle` returns a :class:`Validation` (per-log metrics, ``to_pandas()``, the logs
that could not be validated and why, warnings; each log's verdict from :mod:`.verdict`: its measures
against their bands and why a replay differs); :func:`write_outputs` writes ``report.html``,
``metrics.json`` and one CSV per log. ``validate_bundle(..., monte_carlo=N)`` adds the Monte Carlo
of :mod:`.montecarlo`: each log's predicted tracking-error distribution.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .core import CSV_COLUMNS, LogValidation, Skipped, Validation, ValidationError, validate_bundle  # noqa: F401
    from .montecarlo import MonteCarloError, PlantDraws, draw_plants  # noqa: F401
    from .report import render_html, write_outputs  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "CSV_COLUMNS": ".core",
    "LogValidation": ".core",
    "Skipped": ".core",
    "Validation": ".core",
    "ValidationError": ".core",
    "validate_bundle": ".core",
    "MonteCarloError": ".montecarlo",
    "PlantDraws": ".montecarlo",
    "draw_plants": ".montecarlo",
    "render_html": ".report",
    "write_outputs": ".report",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
