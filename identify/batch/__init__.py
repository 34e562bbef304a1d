"""``identify batch``: many rigs through one executor.

:func:`run_batch` (a manifest -> :class:`BatchResult`, ``to_pandas()``, ``write()``); the manifest
format is in :mod:`.manifest`, one rig's task in :func:`.run.run_rig`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .manifest import RIG_KEYS, STEPS, Manifest, ManifestError, RigEntry, load_manifest, parse_manifest  # noqa: F401
    from .run import BatchResult, RigResult, RigTask, run_batch, run_rig  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "RIG_KEYS": ".manifest",
    "STEPS": ".manifest",
    "Manifest": ".manifest",
    "ManifestError": ".manifest",
    "RigEntry": ".manifest",
    "load_manifest": ".manifest",
    "parse_manifest": ".manifest",
    "BatchResult": ".run",
    "RigResult": ".run",
    "RigTask": ".run",
    "run_batch": ".run",
    "run_rig": ".run",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
