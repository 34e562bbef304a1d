"""Synthetic rigs with a known truth and the experiments a lab runs on a real one.

The public names are loaded on first use (module ``__getattr__``, PEP 562): importing one light
part (errors, geometry, parameters) does not compile the simulator's numba kernels.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .dataset import (  # noqa: F401
        EXPERIMENTS,
        FORMATS,
        FULL_SETTINGS,
        QUICK_SETTINGS,
        DatasetFile,
        DatasetManifest,
        cache_dir,
        cached_dataset,
        default_dataset,
        generate,
        sha256_file,
    )
    from .experiments import (  # noqa: F401
        DEFAULT_SPEEDS,
        DEFAULT_VALVE_AMPLITUDES,
        SAMPLE_PERIOD,
        RampReference,
        Run,
        SlowSine,
        motion_runs,
        presliding_runs,
        stream_seed,
        tracking_runs,
        valve_steps,
    )
    from .rigs import RIGS, SensorModel, SyntheticRig, get_rig, iso_valve_rig, paper_rig, sticky_rig  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "DEFAULT_SPEEDS": ".experiments",
    "DEFAULT_VALVE_AMPLITUDES": ".experiments",
    "SAMPLE_PERIOD": ".experiments",
    "RampReference": ".experiments",
    "Run": ".experiments",
    "SlowSine": ".experiments",
    "motion_runs": ".experiments",
    "presliding_runs": ".experiments",
    "stream_seed": ".experiments",
    "tracking_runs": ".experiments",
    "valve_steps": ".experiments",
    "EXPERIMENTS": ".dataset",
    "FORMATS": ".dataset",
    "FULL_SETTINGS": ".dataset",
    "QUICK_SETTINGS": ".dataset",
    "DatasetFile": ".dataset",
    "DatasetManifest": ".dataset",
    "cache_dir": ".dataset",
    "cached_dataset": ".dataset",
    "default_dataset": ".dataset",
    "generate": ".dataset",
    "sha256_file": ".dataset",
    "RIGS": ".rigs",
    "SensorModel": ".rigs",
    "SyntheticRig": ".rigs",
    "get_rig": ".rigs",
    "iso_valve_rig": ".rigs",
    "paper_rig": ".rigs",
    "sticky_rig": ".rigs",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
