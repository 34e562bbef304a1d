"""Synthetic rigs with a known truth and the experiments a lab runs on a real one."""

from .experiments import (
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
from .dataset import (
    EXPERIMENTS,
    FORMATS,
    FULL_SETTINGS,
    QUICK_SETTINGS,
    DatasetFile,
    DatasetManifest,
    cache_dir,
    default_dataset,
    generate,
    sha256_file,
)
from .rigs import RIGS, SensorModel, SyntheticRig, get_rig, iso_valve_rig, paper_rig, sticky_rig

__all__ = [
    "DEFAULT_SPEEDS", "DEFAULT_VALVE_AMPLITUDES", "SAMPLE_PERIOD", "RampReference", "Run", "SlowSine",
    "motion_runs", "presliding_runs", "stream_seed", "tracking_runs", "valve_steps",
    "EXPERIMENTS", "FORMATS", "FULL_SETTINGS", "QUICK_SETTINGS", "DatasetFile", "DatasetManifest", "cache_dir",
    "default_dataset", "generate", "sha256_file",
    "RIGS", "SensorModel", "SyntheticRig", "get_rig", "iso_valve_rig", "paper_rig", "sticky_rig",
]
