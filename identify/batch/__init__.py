"""``identify batch``: many rigs through one executor.

:func:`run_batch` (a manifest -> :class:`BatchResult`, ``to_pandas()``, ``write()``); the manifest
format is in :mod:`.manifest`, one rig's task in :func:`.run.run_rig`.
"""

from .manifest import RIG_KEYS, STEPS, Manifest, ManifestError, RigEntry, load_manifest, parse_manifest
from .run import BatchResult, RigResult, RigTask, run_batch, run_rig

__all__ = ["RIG_KEYS", "STEPS", "BatchResult", "Manifest", "ManifestError", "RigEntry", "RigResult", "RigTask",
           "load_manifest", "parse_manifest", "run_batch", "run_rig"]
