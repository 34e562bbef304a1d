"""``identify export --check``: the exported C against the workbench's controller on logged inputs.

Each log's measured y, p1, p2 and its reference, rebuilt from ``y_ref`` as ``identify validate``
rebuilds it (:mod:`servopneu.identify.validate.reference`, on the same control grid), go
through both controllers from their reset state; the largest |Δu| per log is the verdict.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from servopneu.controller import controller_commands
from servopneu.plant.signals import REQUIRED_SIGNALS

from ..logs.reader import read_log
from ..validate import replay as rp
from ..validate.reference import fit_reference
from .compiler import CompiledController, build
from .errors import ExportError
from .generate import Export

#: the largest |u_C - u_workbench| [V] an export may show on logged inputs
CHECK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LogCheck:
    """One log replayed through both controllers.

    Attributes
    ----------
    path : str
        The log as given.
    ticks : int
        Control ticks replayed.
    max_abs_du : float
        max |u_C - u_workbench| [V] (inf where either is not finite).
    t_of_max : float
        When it happened [s from the log's start].
    """

    path: str
    ticks: int
    max_abs_du: float
    t_of_max: float

    @property
    def ok(self) -> bool:
        """max |Δu| within :data:`CHECK_TOLERANCE`."""
        return self.max_abs_du <= CHECK_TOLERANCE

    def line(self) -> str:
        """``<path>: N ticks, max |du| x V [at t = ... s]``."""
        at = f" at t = {self.t_of_max:.4g} s" if self.max_abs_du > 0 else ""
        return f"{self.path}: {self.ticks} ticks, max |du| {self.max_abs_du:.3g} V{at}"


def replay_inputs(path: str | os.PathLike[str], export: Export) -> tuple[np.ndarray, np.ndarray]:
    """A log's readings and reference on the export's control grid, as ``identify validate`` replays them.

    Parameters
    ----------
    path : path
        The log (MCAP or ROS 2 bag folder), read with the export's rig file.
    export : Export
        The export (its period and rig file).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        (3, N) y [m], p1, p2 [Pa]; (4, N) y_d [m] and its first three derivatives.

    Raises
    ------
    ExportError
        The log's control period is not the export's.
    LogError, InputError
        An unreadable log, or one without y, p1, p2, u, y_ref.
    """
    where = f"log {path}"
    frame = read_log(path, export.rig, require=(*REQUIRED_SIGNALS, "y_ref"))
    period = rp.control_period(frame)
    if not math.isclose(period, export.period, rel_tol=1e-6):
        raise ExportError(f"{where}: control period {period * 1e3:g} ms, the export is for "
                          f"{export.period * 1e3:g} ms (--period)")
    grid = rp.to_grid(frame, export.period)
    ref = fit_reference(frame["t"].to_numpy(dtype=float), frame["y_ref"].to_numpy(dtype=float), grid.t, where)
    measured = np.array([grid.signals[name] for name in ("y", "p1", "p2")])
    return measured, ref.samples


def compare(export: Export, compiled: CompiledController, measured: np.ndarray, reference: np.ndarray,
            shown: str = "inputs") -> LogCheck:
    """Both controllers over the same readings and reference.

    Parameters
    ----------
    export : Export
        Holds the workbench's controller.
    compiled : CompiledController
        The export compiled.
    measured, reference : numpy.ndarray
        (3, N) readings and (4, N) reference (SI).
    shown : str
        What the result is called (the log's path).

    Returns
    -------
    LogCheck
    """
    u_workbench = controller_commands(export.controller, measured, reference, export.period)["u"].to_numpy()
    u_c = compiled.commands(measured, reference)
    du = np.abs(u_c - u_workbench)
    du[~(np.isfinite(u_c) & np.isfinite(u_workbench))] = math.inf
    worst = int(np.argmax(du))
    return LogCheck(shown, int(du.size), float(du[worst]), worst * export.period)


def check_export(export: Export, logs: Sequence[str | os.PathLike[str]], compiler: str | None = None
                 ) -> tuple[LogCheck, ...]:
    """Compile ``export`` and replay every log through it and through the workbench's controller.

    Parameters
    ----------
    export : Export
        What :func:`~.generate.export_controller` returned.
    logs : sequence of paths
        Closed-loop logs of the rig (with y_ref), at the export's period.
    compiler : str, optional
        As :func:`~.compiler.find_compiler`.

    Returns
    -------
    tuple of LogCheck
        One per log, in order (judge with ``LogCheck.ok``).

    Raises
    ------
    ExportError, CompileError, LogError (InputError)
        No compiler, code that does not compile warning-free, a log that cannot be replayed.
    """
    paths = [logs] if isinstance(logs, (str, os.PathLike)) else list(logs)
    if not paths:
        raise ExportError("--check: expected at least one log, found none")
    compiled = build(export.source_path, compiler)
    return tuple(compare(export, compiled, *replay_inputs(p, export), shown=str(p)) for p in paths)
