"""The rig file (``--rig RIG.toml``, docs/reference/rig-file.md): rig geometry, where each
signal lives in the rig's logs, and the controller that ran on the rig.

Every problem is a :class:`RigFileError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from servopneu.controller.settings import ControllerSettings
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import did_you_mean
from servopneu.plant.rig import check_rig_values
from servopneu.plant.signals import REQUIRED_SIGNALS, SIGNAL_NAMES

from .errors import RigFileError, read_toml_file
from .fieldpath import FieldPath, FieldPathError

#: where a signal's time stamps come from, besides a field path to a ``{sec, nanosec}`` stamp
TIME_SOURCES: tuple[str, ...] = ("log_time", "publish_time")

_SECTIONS = ("rig", "signals", "controller")
_SIGNAL_KEYS = ("topic", "field", "scale", "offset", "time")


@dataclass(frozen=True)
class SignalSpec:
    """Where one signal lives: ``topic``, ``field`` path, and SI = raw * ``scale`` + ``offset``.

    time : ``"log_time"`` (default), ``"publish_time"``, or a field path to a
        ``{sec, nanosec}`` stamp in the message such as ``"header.stamp"``.
    """

    topic: str
    field: str
    scale: float = 1.0
    offset: float = 0.0
    time: str = "log_time"
    path: FieldPath = dataclasses.field(init=False, repr=False, compare=False)
    time_path: FieldPath | None = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.topic, str) or not self.topic:
            raise InputError(f"topic: expected a non-empty string, found {self.topic!r}")
        for name in ("scale", "offset"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{name}: expected a finite number, found {value!r}")
            object.__setattr__(self, name, float(value))
        if self.scale == 0.0:
            raise InputError("scale: expected a non-zero number, found 0")
        object.__setattr__(self, "path", FieldPath.parse(self.field))
        if not isinstance(self.time, str):
            raise InputError(f"time: expected 'log_time', 'publish_time' or a field path, found {self.time!r}")
        object.__setattr__(self, "time_path", None if self.time in TIME_SOURCES else FieldPath.parse(self.time))

    def to_si(self, raw: Any) -> Any:
        """Raw logged values -> SI: raw * ``scale`` + ``offset``.

        Parameters
        ----------
        raw : logged values in the log's unit (a number or numpy array)

        Returns
        -------
        number or numpy.ndarray : the values in SI units (``raw`` itself for scale 1, offset 0)
        """
        if self.scale == 1.0 and self.offset == 0.0:
            return raw
        return raw * self.scale + self.offset


@dataclass(frozen=True)
class RigFile:
    """A loaded rig file: ``rig_values`` (what its ``[rig]`` states, checked and plausible; nothing
    filled in), ``signals`` (signal name -> :class:`SignalSpec`; empty if the file has no
    ``[signals]``), ``controller`` (None without ``[controller]``), the ``path`` it came from, and
    the ``sections`` it has.

    The rig a command uses comes from :func:`servopneu.identify.logs.rig_resolution.resolve_rig`
    (this file, the logged signals and the existing bundle); :attr:`rig` is the rig this file gives
    on its own.
    """

    rig_values: Mapping[str, float]
    signals: dict[str, SignalSpec]
    controller: ControllerSettings | None
    path: Path | None = None
    sections: frozenset[str] = frozenset()


def load_rig_file(path: str | os.PathLike[str]) -> RigFile:
    """Read and validate a rig file (TOML, docs/reference/rig-file.md).

    Parameters
    ----------
    path : the rig file.

    Returns
    -------
    RigFile
        The ``[rig]`` values it states, the signal mapping, the controller settings.

    Raises
    ------
    RigFileError
        The file is missing, not UTF-8 TOML, or a section or key is not valid (names the
        file and the key).
    """
    path = Path(path)
    return parse_rig_dict(read_toml_file(path, "rig file", RigFileError), path)


def parse_rig_dict(data: Mapping[str, Any], path: str | os.PathLike[str] | None = None) -> RigFile:
    """Validate an already-parsed rig file mapping.

    Parameters
    ----------
    data : the parsed TOML.
    path : where it came from (only names it in errors and in :attr:`RigFile.path`).

    Returns
    -------
    RigFile

    Raises
    ------
    RigFileError
        A section or key is not valid.
    """
    name = f"rig file {path}" if path is not None else "rig file"
    unknown = [key for key in data if key not in _SECTIONS]
    if unknown:
        raise RigFileError(f"{name}: unknown section [{unknown[0]}]{did_you_mean(unknown[0], _SECTIONS, '[{}]')}; "
                           f"expected any of {', '.join(f'[{s}]' for s in _SECTIONS)}")
    for section in _SECTIONS:
        if section in data and not isinstance(data[section], dict):
            raise RigFileError(f"{name}: {section} must be a table [{section}], found {type(data[section]).__name__}")

    try:
        rig_values = check_rig_values(data.get("rig", {}), f"{name}: [rig]", RigFileError)
    except InputError as exc:
        raise RigFileError(str(exc)) from None

    signals: dict[str, SignalSpec] = {}
    for signal, table in data.get("signals", {}).items():
        signals[signal] = _parse_signal(name, signal, table)
    if "signals" in data:
        missing = [s for s in REQUIRED_SIGNALS if s not in signals]
        if missing:
            raise RigFileError(
                f"{name}: [signals] has no {', '.join(f'[signals.{s}]' for s in missing)}; "
                f"the signals {', '.join(REQUIRED_SIGNALS)} are required"
            )

    controller = None
    if "controller" in data:
        try:
            controller = ControllerSettings.from_dict(data["controller"], where="[controller]")
        except InputError as exc:
            raise RigFileError(f"{name}: {exc}") from None
    return RigFile(rig_values=MappingProxyType(rig_values), signals=signals, controller=controller,
                   path=Path(path) if path is not None else None, sections=frozenset(data))


def _parse_signal(name: str, signal: str, table: Any) -> SignalSpec:
    where = f"{name}: [signals.{signal}]"
    if signal not in SIGNAL_NAMES:
        raise RigFileError(f"{name}: unknown signal [signals.{signal}]{did_you_mean(signal, SIGNAL_NAMES, '[signals.{}]')}; "
                           f"expected any of {', '.join(SIGNAL_NAMES)}")
    if not isinstance(table, dict):
        raise RigFileError(f"{where}: expected a table with topic and field, found {table!r}")
    unknown = [key for key in table if key not in _SIGNAL_KEYS]
    if unknown:
        raise RigFileError(f"{where}: unknown key {unknown[0]!r}{did_you_mean(unknown[0], _SIGNAL_KEYS)}; "
                           f"expected any of {', '.join(_SIGNAL_KEYS)}")
    for key in ("topic", "field"):
        if key not in table:
            raise RigFileError(f"{where}: missing key {key!r} (e.g. topic = \"/rig/valve/command\", field = \"data\")")
        if not isinstance(table[key], str) or not table[key]:
            raise RigFileError(f"{where} {key}: expected a non-empty string, found {table[key]!r}")
    for key in ("scale", "offset"):
        value = table.get(key, 1.0 if key == "scale" else 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RigFileError(f"{where} {key}: expected a number, found {value!r}")
        if not math.isfinite(value) or (key == "scale" and value == 0):
            raise RigFileError(f"{where} {key}: expected a finite{' non-zero' if key == 'scale' else ''} number, found {value!r}")
    time = table.get("time", "log_time")
    if not isinstance(time, str):
        raise RigFileError(f"{where} time: expected \"log_time\", \"publish_time\" or a field path such as \"header.stamp\", found {time!r}")
    for key, text in (("field", table["field"]), ("time", time)):
        if key == "time" and text in TIME_SOURCES:
            continue
        try:
            FieldPath.parse(text)
        except FieldPathError as exc:
            raise RigFileError(f"{where} {key}: {exc}") from None
    try:
        return SignalSpec(table["topic"], table["field"], table.get("scale", 1.0), table.get("offset", 0.0), time)
    except InputError as exc:
        raise RigFileError(f"{where} {exc}") from None
