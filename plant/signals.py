"""The workbench's signals and their SI units (docs/reference/rig-file.md#schema).

Defined once here, at the bottom of the import graph, so the log writer (``datasets``) and the
log reader (``identify``) name the same signals in the same order.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

#: every signal of the workbench, in the column order of read and written logs, with its SI unit:
#: position y [m] (0 at the chamber-1 end), chamber pressures p1, p2 and supply ps [Pa absolute],
#: valve command u [V] relative to the null, reference y_ref [m], temperature T [K]
SIGNAL_UNITS: Mapping[str, str] = MappingProxyType(
    {"y": "m", "p1": "Pa", "p2": "Pa", "ps": "Pa", "u": "V", "y_ref": "m", "T": "K"}
)
#: the signal names, in column order
SIGNAL_NAMES: tuple[str, ...] = tuple(SIGNAL_UNITS)
#: the signals every log must provide (docs/reference/rig-file.md); the others are used where present
REQUIRED_SIGNALS: tuple[str, ...] = ("y", "p1", "p2", "u")
