"""``servopneu.identify.demo``: the demo's names, importable here where scripts import them.

The demo (``identify demo``) runs the pipelines on the embedded synthetic data set, so it lives with
the synthetic data sets in :mod:`servopneu.datasets.demo`. The names load from there on first use:
nothing on the identification side imports the synthetic-data package.
"""

from __future__ import annotations

from types import MappingProxyType

from servopneu._lazy import lazy_namespace

# public name -> module that defines it
_LAZY = MappingProxyType(dict.fromkeys(("VALVE_POINTS", "DemoResult", "format_table", "parameter_table", "run_demo"),
                                       "servopneu.datasets.demo"))

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
