"""The batch manifest (``RIGS.toml``): one ``[[rig]]`` table per rig, paths relative to the manifest.

```toml
[[rig]]
name = "axis-1"
rig = "axis-1/rig.toml"            # optional when the logs are the workbench's own
valve = "axis-1/valve/*.mcap"      # a path or glob, or a list of them; a step without logs is skipped
friction = "axis-1/motion/*.mcap"
validate = "axis-1/tracking/*.mcap"
bundle = "axis-1/bundle.json"
report = "axis-1/report"           # validate --out (default: the folder "report" beside the bundle)
```

The manifest is checked whole before any rig runs: an unknown key (named with the closest valid
one), a missing name or bundle, a repeated name or bundle, or a path or glob that matches nothing
is a :class:`ManifestError` naming the manifest, the rig and the key.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from servopneu.identify.logs.errors import read_toml_file
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_keys

#: the pipelines a rig runs, in this order (validate replays with the bundle the other two wrote)
STEPS = ("valve", "friction", "validate")
#: keys of a ``[[rig]]`` table
RIG_KEYS = ("name", "rig", *STEPS, "bundle", "report")


class ManifestError(InputError):
    """A batch manifest that cannot be used: names the file, the rig and the key."""


@dataclass(frozen=True)
class RigEntry:
    """One rig of a manifest, every path resolved (absolute, globs expanded and sorted).

    Attributes
    ----------
    name : str
        The rig's name (unique in the manifest).
    rig : str or None
        Its rig file, or None (the logs carry their rig).
    logs : dict
        Step (``valve``, ``friction``, ``validate``) -> tuple of log paths; a step absent has no logs.
    bundle : str
        The bundle file the valve and friction sections are written into (and validated).
    report : str
        The folder for validate's report.html, metrics.json and CSVs.
    """

    name: str
    rig: str | None
    logs: dict[str, tuple[str, ...]]
    bundle: str
    report: str


@dataclass(frozen=True)
class Manifest:
    """A parsed manifest: its path and its rigs in file order."""

    path: Path
    rigs: tuple[RigEntry, ...]


def _string(value: Any, where: str, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ManifestError(f"{where}: expected {what} (a non-empty string), found {value!r}")
    return value


def _expand(value: Any, base: Path, where: str) -> tuple[str, ...]:
    """Paths or globs (one string or a list), relative to ``base``; each must match something."""
    patterns = [value] if isinstance(value, str) else value
    if not isinstance(patterns, list) or not patterns:
        raise ManifestError(f"{where}: expected a path or glob, or a non-empty list of them, found {value!r}")
    found: list[str] = []
    for pattern in patterns:
        pattern = _string(pattern, where, "a path or glob")
        full = str(base / os.path.expanduser(pattern))
        matches = sorted(glob.glob(full)) if glob.has_magic(pattern) else ([full] if os.path.exists(full) else [])
        if not matches:
            raise ManifestError(f"{where}: {pattern!r} matches no file (looked in {base})")
        found += [m for m in matches if m not in found]
    return tuple(found)


def parse_manifest(data: Any, path: str | os.PathLike[str]) -> Manifest:
    """Check and resolve a manifest's parsed TOML.

    Parameters
    ----------
    data : dict
        The TOML document (``{"rig": [{...}, ...]}``).
    path : str or PathLike
        The manifest file: relative paths are relative to its folder, errors name it.

    Returns
    -------
    Manifest

    Raises
    ------
    ManifestError
        An unknown key, no rig, a rig without name or bundle, a repeated name, bundle or report, a value of
        the wrong type, a path or glob that matches nothing.
    """
    path = Path(path)
    base = path.parent.resolve()  # absolute: a worker (or a Dask node) may run elsewhere
    check_keys(data, ("rig",), f"manifest {path}", error=ManifestError)
    tables = data.get("rig")
    if not isinstance(tables, list) or not tables:
        raise ManifestError(f"manifest {path}: expected at least one [[rig]] table, found none")
    rigs: list[RigEntry] = []
    names: dict[str, int] = {}
    bundles: dict[str, str] = {}
    reports: dict[str, str] = {}
    for k, table in enumerate(tables, start=1):
        where = f"manifest {path}: rig {k}"
        if not isinstance(table, dict):
            raise ManifestError(f"{where}: expected a [[rig]] table, found {table!r}")
        if isinstance(table.get("name"), str):
            where = f"manifest {path}: rig {table['name']!r}"
        check_keys(table, RIG_KEYS, where, error=ManifestError)
        name = _string(table.get("name"), f"{where}: name", "the rig's name")
        if name in names:
            raise ManifestError(f"manifest {path}: rig name {name!r} appears twice (rigs {names[name]} and {k})")
        names[name] = k
        bundle = str((base / _string(table.get("bundle"), f"{where}: bundle", "the bundle file")).resolve())
        if bundle in bundles:
            raise ManifestError(f"manifest {path}: rigs {bundles[bundle]!r} and {name!r} both write the bundle {bundle}")
        bundles[bundle] = name
        rig = None
        if "rig" in table:
            rig = _expand(_string(table["rig"], f"{where}: rig", "a rig file"), base, f"{where}: rig")
            if len(rig) != 1:
                raise ManifestError(f"{where}: rig: expected one rig file, found {len(rig)} matches")
        logs = {step: _expand(table[step], base, f"{where}: {step}") for step in STEPS if step in table}
        report = (str((base / _string(table["report"], f"{where}: report", "a folder")).resolve()) if "report" in table
                  else str(Path(bundle).parent / "report"))
        if "validate" in logs and report in reports:
            raise ManifestError(f"manifest {path}: rigs {reports[report]!r} and {name!r} both write the report {report} "
                                f"(give each rig its own 'report' folder)")
        reports.setdefault(report, name)
        rigs.append(RigEntry(name, rig[0] if rig else None, logs, bundle, report))
    return Manifest(path, tuple(rigs))


def load_manifest(path: str | os.PathLike[str]) -> Manifest:
    """Read a manifest file.

    Parameters
    ----------
    path : str or PathLike
        The ``RIGS.toml`` file.

    Returns
    -------
    Manifest

    Raises
    ------
    ManifestError
        The file is missing, not UTF-8 TOML, or not a valid manifest (:func:`parse_manifest`).
    """
    path = Path(path)
    return parse_manifest(read_toml_file(path, "manifest", ManifestError), path)
