"""Write one section of a bundle file, leaving the others byte-for-byte as they are (DESIGN.md, ``-o B``).

``identify valve LOGS... -o B`` and ``identify friction LOGS... -o B`` each own one section. The
existing file is edited as text: the top-level JSON values are located exactly (the ``json``
module's own scanner), only the written section's value and the ``provenance`` value are
replaced (or inserted), and every other byte is kept. The result is parsed and validated as a
bundle, and the untouched sections are compared with the original text, before it is written
atomically; any failure leaves the existing file as it was.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .bundle import OPTIONAL_SECTIONS, SECTIONS, Bundle, read_json, software_version, utc_now
from .errors import BundleError
from .files import atomic_write_text, sha256_file
from .friction import LuGre
from .rig import IDENTITY_KEYS, RigGeometry
from .valve import ValveModel

_SECTION_TYPES = {"valve": ValveModel, "friction": LuGre}
_WHITESPACE = " \t\n\r"


def _skip_ws(text: str, i: int) -> int:
    while i < len(text) and text[i] in _WHITESPACE:
        i += 1
    return i


def top_level_spans(text: str) -> dict[str, tuple[int, int]]:
    """Character spans ``[start, end)`` of each top-level value of a JSON object text, by key.

    Parameters
    ----------
    text : a JSON document whose top level is an object (already known to parse)

    Returns
    -------
    dict : key -> (start, end) of its value's text (without surrounding whitespace)
    """
    decoder = json.JSONDecoder()
    spans: dict[str, tuple[int, int]] = {}
    i = _skip_ws(text, 0)
    if text[i:i + 1] != "{":
        raise BundleError("expected a JSON object at the top level")
    i = _skip_ws(text, i + 1)
    if text[i:i + 1] == "}":
        return spans
    while True:
        key, i = json.decoder.scanstring(text, i + 1)  # i at the opening quote
        i = _skip_ws(text, i)
        i = _skip_ws(text, i + 1)  # past ':'
        _, end = decoder.raw_decode(text, i)
        spans[key] = (i, end)
        i = _skip_ws(text, end)
        if text[i] == "}":
            return spans
        i = _skip_ws(text, i + 1)  # past ','


def _value_text(value: Any) -> str:
    """A top-level value as :meth:`Bundle.save` lays it out (``json.dumps(indent=2)`` of the whole)."""
    return json.dumps(value, indent=2, allow_nan=False).replace("\n", "\n  ")


def _log_entries(logs: Iterable[Any]) -> list[dict[str, str]]:
    entries = []
    for log in logs:
        if isinstance(log, Mapping):
            if set(log) != {"path", "sha256"}:
                raise BundleError(f"logs: expected a path or an object with 'path' and 'sha256', found {dict(log)!r}")
            entries.append({"path": str(log["path"]), "sha256": str(log["sha256"])})
        else:
            try:
                digest = sha256_file(log)
            except OSError as exc:
                raise BundleError(f"{log}: cannot read the log to record its sha256 ({exc.strerror or exc})") from None
            entries.append({"path": os.fspath(log), "sha256": digest})
    return entries


def _first_rig_difference(found: RigGeometry, given: RigGeometry) -> tuple[str, float, float] | None:
    # the rig's identity only (geometry, mass, gas constants): the operating point (supply, temperature)
    # is each section's own (valve.conditions) and the bundle's rig keeps the one it was made with
    a, b = found.to_dict(), given.to_dict()
    for key in IDENTITY_KEYS:
        if not math.isclose(a[key], b[key], rel_tol=1e-12, abs_tol=0.0):
            return key, a[key], b[key]
    return None


def write_bundle_section(path: str | os.PathLike[str], section: str, value: ValveModel | LuGre, *,
                         rig: RigGeometry, logs: Iterable[Any] = (), source: str | None = None) -> Path:
    """Write the ``valve`` or ``friction`` section of a bundle file; create the bundle if absent.

    Absent file: a new bundle with ``rig``, this section and provenance is written.
    Existing file: it must be a valid bundle whose rig equals ``rig``; only ``section`` and the
    ``provenance`` value are replaced, every other byte of the file stays as it was (a section not
    yet present is inserted in the order format, rig, valve, friction, provenance). The file is
    written atomically; on any error the existing file is not changed.

    Provenance: ``provenance.sections[section] = {"created", "software", "source", "logs":
    [{"path", "sha256"}]}`` describes this write; the other top-level provenance keys (``created``,
    ``software``, ``source``, ``logs`` of the bundle's first write, as older bundles have them) and
    the other sections' entries are kept.

    Parameters
    ----------
    path : the bundle file
    section : ``"valve"`` or ``"friction"``
    value : a :class:`ValveModel` (valve) or :class:`LuGre` (friction); its ``fit`` holds the fit record
    rig : the rig the section was identified on (from the rig file or the logs)
    logs : the logs used, as paths (hashed here) or ``{"path", "sha256"}`` objects
    source : what produced the section (``"identify valve"``); None for none

    Returns
    -------
    Path : ``path``

    Raises
    ------
    BundleError : the existing file is not a valid bundle, its rig differs from ``rig`` (the first
        differing key named with both values), ``value`` is not the section's type, or the result
        is not a valid bundle (e.g. a valve whose supply differs from the rig's); a log is unreadable.
    OSError : the file could not be written (the existing file is unchanged).
    """
    path = Path(path)
    if section not in _SECTION_TYPES:
        raise BundleError(f"section: expected one of {list(OPTIONAL_SECTIONS)}, found {section!r}")
    if not isinstance(value, _SECTION_TYPES[section]):
        raise BundleError(f"{section}: expected a {_SECTION_TYPES[section].__name__}, found {type(value).__name__}")
    if not isinstance(rig, RigGeometry):
        raise BundleError(f"rig: expected a RigGeometry, found {type(rig).__name__}")
    entry = {"created": utc_now(), "software": software_version(), "source": source, "logs": _log_entries(logs)}
    if not path.exists():
        provenance = {"created": entry["created"], "software": entry["software"], "sections": {section: entry}}
        bundle = Bundle(rig, **{section: value}, provenance=provenance)
        Bundle.from_dict(bundle.to_dict(), str(path))  # what is written must load (e.g. its fit record)
        return bundle.save(path)
    text = _replace_section(path, section, value, rig, entry)
    atomic_write_text(path, text)
    return path


def _replace_section(path: Path, section: str, value: ValveModel | LuGre, rig: RigGeometry,
                     entry: Mapping[str, Any]) -> str:
    """The new file text: ``section`` and ``provenance`` replaced, all else kept; validated."""
    data = read_json(path)
    existing = Bundle.from_dict(data, str(path))
    diff = _first_rig_difference(existing.rig, rig)
    if diff is not None:
        key, found, given = diff
        raise BundleError(f"{path}: rig.{key}: the bundle's rig has {found!r}, the given rig {given!r}; "
                          f"a bundle describes one rig (write to a new bundle, or correct the rig file)")
    text = path.read_text(encoding="utf-8")
    spans = top_level_spans(text)
    provenance = dict(data.get("provenance", {}))
    sections = dict(provenance.get("sections", {}))
    sections[section] = dict(entry)
    provenance["sections"] = sections
    new_values = {section: value.to_dict(), "provenance": provenance}
    # edits from the end of the file backwards, so that earlier spans stay valid
    edits: list[tuple[int, int, str]] = []
    for key, new in new_values.items():
        if key in spans:
            start, end = spans[key]
            edits.append((start, end, _value_text(new)))
        else:
            before = [k for k in SECTIONS[:SECTIONS.index(key)] if k in spans]
            anchor = spans[before[-1]][1] if before else max(end for _, end in spans.values())
            edits.append((anchor, anchor, f",\n  {json.dumps(key)}: {_value_text(new)}"))
    new_text = text
    for start, end, replacement in sorted(edits, key=lambda e: e[0], reverse=True):
        new_text = new_text[:start] + replacement + new_text[end:]
    # the result must be a valid bundle and every other section's text unchanged
    result = json.loads(new_text)
    Bundle.from_dict(result, str(path))
    new_spans = top_level_spans(new_text)
    for key, (start, end) in spans.items():
        if key not in new_values:
            a, b = new_spans[key]
            if new_text[a:b] != text[start:end]:  # pragma: no cover - a bug in the splice above
                raise AssertionError(f"{path}: section {key!r} would change")
    return new_text

