"""``identify demo [--out DIR]``: the whole pipeline on the embedded default data set.

The synthetic paper rig's logs (:func:`~.dataset.default_dataset`, cached), then
``identify valve`` on its clamped-piston logs, ``identify friction`` on its motion and presliding
logs, both written into ``DIR/bundle.json``, then ``identify validate`` on its tracking logs into
``DIR``; it prints the true against the identified parameters and the report's path.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

#: where the valve maps are compared: (chamber, pressure [Pa], command [V])
VALVE_POINTS = ((1, 2.0e5, 5.0), (1, 5.0e5, 1.0), (1, 5.0e5, -5.0), (2, 2.0e5, -5.0), (2, 5.0e5, -1.0),
                (2, 5.0e5, 5.0))


def parameter_table(truth: Any, identified: Any) -> list[tuple[str, float, float, float | None, float | None, str]]:
    """True against identified values: the six LuGre parameters and the valve's net mass flow at
    :data:`VALVE_POINTS` (the maps are compared by what they predict, their families may differ).

    Parameters
    ----------
    truth, identified : Bundle
        The data set's truth and the identified bundle (valve and friction sections).

    Returns
    -------
    list of tuple
        (name, true, identified, error [%], stderr or None, unit).
    """
    rows = []
    for name, p in identified.friction.parameters().items():
        true = float(getattr(truth.friction, name))
        rows.append((name, true, p.value, 100.0 * (p.value - true) / true if true else None, p.stderr, p.unit))
    for chamber, p, u in VALVE_POINTS:
        true = float(truth.valve.mass_flow(chamber, p, u))
        found = float(identified.valve.mass_flow(chamber, p, u))
        rows.append((f"q{chamber}(p={p / 1e5:g} bar, u={u:+g} V)", 1e3 * true, 1e3 * found,
                     100.0 * (found - true) / abs(true) if true else None, None, "g/s"))
    return rows


def format_table(rows: list[tuple[str, float, float, float | None, float | None, str]]) -> list[str]:
    """The table as text lines.

    Parameters
    ----------
    rows : list of tuple
        From :func:`parameter_table`.

    Returns
    -------
    list of str
        A header and one aligned line per row (error in %, stderr or '–').
    """
    lines = [f"{'parameter':28s} {'true':>11s} {'identified':>11s} {'error':>8s} {'± stderr':>10s}  unit"]
    for name, true, found, err, se, unit in rows:
        err_s = f"{err:+.1f} %" if err is not None and np.isfinite(err) else "–"
        se_s = f"{se:.3g}" if se is not None and np.isfinite(se) else "–"
        lines.append(f"{name:28s} {true:11.4g} {found:11.4g} {err_s:>8s} {se_s:>10s}  {unit}")
    return lines


#: the columns of :meth:`DemoResult.to_pandas` (the rows of :func:`parameter_table`)
TABLE_COLUMNS = ("parameter", "true", "identified", "error_percent", "stderr", "unit")


@dataclass(frozen=True)
class DemoResult(Mapping[str, Any]):
    """What :func:`run_demo` made; also a read-only mapping of its fields (``result["bundle"]``).

    Attributes
    ----------
    bundle : Path
        The identified ``bundle.json``.
    truth : Path
        The data set's ``truth.json``.
    validation : Validation
        The bundle validated against the data set's tracking logs.
    table : list of tuple
        True against identified (:func:`parameter_table`).
    written : dict
        The validation's files (``report``, ``metrics``, one CSV per log).
    """

    bundle: Path
    truth: Path
    validation: Any
    table: list[tuple[str, float, float, float | None, float | None, str]]
    written: dict[str, Path]

    def __getitem__(self, key: str) -> Any:
        if key not in self._names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    @staticmethod
    def _names() -> tuple[str, ...]:
        return tuple(f.name for f in fields(DemoResult))

    def summary(self) -> str:
        """What ``identify demo`` prints: the table, the validation's summary, the bundle and report paths.

        Returns
        -------
        str
        """
        return "\n".join([*format_table(self.table), "", self.validation.summary(), f"bundle: {self.bundle}",
                          f"report: {self.written['report']}"])

    def to_pandas(self) -> Any:
        """The table, one row per parameter (index: parameter).

        Returns
        -------
        pandas.DataFrame
            true, identified, error_percent [%], stderr (None where not estimated), unit.
        """
        import pandas as pd

        return pd.DataFrame(self.table, columns=list(TABLE_COLUMNS)).set_index("parameter")

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON values.

        Returns
        -------
        dict
            ``bundle``, ``truth`` (paths), ``table`` ([{parameter, true, identified, error_percent,
            stderr, unit}]), ``validation`` (its ``metrics.json`` document), ``written`` (paths).
        """
        from servopneu.plant.json_values import json_ready

        return json_ready({"bundle": self.bundle, "truth": self.truth,
                           "table": [dict(zip(TABLE_COLUMNS, row)) for row in self.table],
                           "validation": self.validation.to_dict(), "written": dict(self.written)}, "demo")

    def write(self, path: str | os.PathLike[str]) -> dict[str, Path]:
        """Write the validation's files into ``path`` (the bundle is written by :func:`run_demo`).

        Parameters
        ----------
        path : the folder

        Returns
        -------
        dict
            ``report``, ``metrics`` and each log's stem -> the path written.
        """
        return self.validation.write(path)


def run_demo(out_dir: str | Path = "servopneu-demo", progress: Callable[[str], None] = print, *,
             force: bool = False) -> DemoResult:
    """Run the embedded default end to end.

    Parameters
    ----------
    out_dir : str or Path
        Folder for ``bundle.json`` and the validation's files.
    progress : callable
        Called with one line per stage.
    force : bool
        Replace a ``bundle.json`` of another rig in ``out_dir`` (refused otherwise, before any work).

    Returns
    -------
    DemoResult
        ``bundle`` (path), ``truth`` (the data set's truth.json), ``validation``
        (:class:`~servopneu.identify.validate.Validation`), ``table`` (rows of :func:`parameter_table`),
        ``written`` (the validation's files); a mapping of these too.
    """
    from servopneu.identify.friction import identify_friction, write_friction
    from servopneu.identify.outputs import demo_replacement
    from servopneu.identify.validate import validate_bundle, write_outputs
    from servopneu.identify.valve import identify_valve, write_valve
    from servopneu.plant import Bundle

    from .dataset import default_dataset
    from .rigs import get_rig

    out = Path(out_dir)
    for line in demo_replacement(out, get_rig("paper").truth.rig, force=force):
        progress(line)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()

    def say(line: str) -> None:
        progress(f"[{time.perf_counter() - clock:5.1f} s] {line}")

    say("default data set (the paper's rig, synthetic; cached after the first run)")
    manifest = default_dataset()
    bundle_path = out / "bundle.json"
    # a fresh bundle each run, built beside the old one and renamed over it only when both sections are in
    building = out / f".bundle.json.{os.getpid()}.partial"
    building.unlink(missing_ok=True)
    try:
        say(f"identify valve: {len(manifest.paths('valve-step'))} clamped-piston logs")
        valve = identify_valve(manifest.paths("valve-step"))
        write_valve(valve, building)
        motion = manifest.paths("motion") + manifest.paths("presliding")
        say(f"identify friction: {len(motion)} motion and presliding logs")
        friction = identify_friction(motion, bundle=building)
        write_friction(friction, building)
        os.replace(building, bundle_path)
    finally:
        building.unlink(missing_ok=True)
    say(f"identify validate: {len(manifest.paths('tracking'))} tracking logs")
    validation = validate_bundle(manifest.paths("tracking"), bundle_path)
    written = write_outputs(validation, out)
    table = parameter_table(Bundle.load(manifest.truth_path), Bundle.load(bundle_path))
    say("done")
    return DemoResult(bundle_path, manifest.truth_path, validation, table, written)


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the demo's arguments.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``demo`` subcommand's parser: ``--out DIR``.
    """
    from servopneu.identify.outputs import output_folder

    parser.add_argument("--out", default="servopneu-demo", metavar="DIR", type=output_folder,
                        help="folder for bundle.json and the validation report (default servopneu-demo)")
    parser.add_argument("--force", action="store_true",
                        help="replace a bundle.json of another rig in DIR (without it: refused)")


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the table and the report's path.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``--out``.

    Returns
    -------
    int
        Exit status 0 (bad input raises an InputError, which the command turns into status 2).
    """
    result = run_demo(args.out, force=args.force)
    print()
    print(result.summary())
    return 0
