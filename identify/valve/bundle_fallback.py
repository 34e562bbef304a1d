"""Interim section writer until ``servopneu.plant.write_bundle_section`` exists (same contract):
create the bundle, or replace only the named section of an existing one, atomically."""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any, Sequence

from servopneu.plant.bundle import FORMAT, software_version
from servopneu.plant.errors import BundleError
from servopneu.plant.files import atomic_write_text
from servopneu.plant.rig import RigGeometry


def write_section(path: str | os.PathLike[str], section: str, model: Any, *, rig: RigGeometry,
                  logs: Sequence[dict[str, Any]] = ()) -> Path:
    path = Path(path)
    if path.exists():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BundleError(f"{path}: cannot read the existing bundle ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise BundleError(f"{path}: format: expected {FORMAT!r}, found {data.get('format') if isinstance(data, dict) else data!r}")
        existing = RigGeometry.from_dict(data.get("rig", {}), where=f"{path}: rig")
        if existing != rig:
            raise BundleError(f"{path}: rig: the bundle's rig differs from the logs' rig; refusing to mix rigs")
    else:
        data = {"format": FORMAT, "rig": rig.to_dict()}
    data[section] = model.to_dict()
    prov = dict(data.get("provenance") or {})
    prov["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    prov["software"] = software_version()
    prov["logs"] = [e for e in prov.get("logs", []) if e.get("section") != section] + \
        [dict(e, section=section) for e in logs]
    data["provenance"] = prov
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
    return path
