"""``identify validate``: replay logged closed-loop runs with a bundle and judge it.

:func:`validate_bundle` returns a :class:`Validation` (per-log metrics, ``to_pandas()``, the logs
that could not be validated and why, warnings; each log's verdict from :mod:`.verdict`: its measures
against their bands and why a replay differs); :func:`write_outputs` writes ``report.html``,
``metrics.json`` and one CSV per log. ``validate_bundle(..., monte_carlo=N)`` adds the Monte Carlo
of :mod:`.montecarlo`: each log's predicted tracking-error distribution.
"""

from .core import CSV_COLUMNS, LogValidation, Skipped, Validation, ValidationError, validate_bundle
from .montecarlo import MonteCarloError, PlantDraws, draw_plants
from .report import render_html, write_outputs

__all__ = ["CSV_COLUMNS", "LogValidation", "MonteCarloError", "PlantDraws", "Skipped", "Validation", "ValidationError",
           "draw_plants", "render_html", "validate_bundle", "write_outputs"]
