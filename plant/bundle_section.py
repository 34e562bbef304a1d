"""Write one section of a bundle file, leaving every other byte as it is (``-o B``).

``identify valve LOGS... -o B`` and ``identify friction LOGS... -o B`` each own one section and its
provenance entry ``provenance.sections.<section>``. The existing file is edited as text: the JSON
values are located exactly (the ``json`` module's own scanner), only the written section's value and
its provenance entry are replaced (or inserted, in the file's own line ending and indentation), and
every other byte is kept: CRLF stays CRLF, other sections' provenance is not re-serialised, non-ASCII
paths stay unescaped. The result is parsed and compared with the intended document and validated as
a bundle before it is written atomically; any failure leaves the existing file as it was. The
read-modify-write holds a lock on ``.NAME.lock`` beside the bundle (``filelock``), so that two
commands finishing together both land.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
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
#: seconds a write waits for another command's write of the same bundle to finish
LOCK_TIMEOUT = 60.0


def _skip_ws(text: str, i: int) -> int:
    while i < len(text) and text[i] in _WHITESPACE:
        i += 1
    return i


def _members(text: str, start: int) -> tuple[dict[str, tuple[int, int, int]], int]:
    """The members of the JSON object whose ``{`` is at ``text[start]`` (the text known to parse): key ->
    (start of its key's quote, start of its value, end of its value), and the index of the closing ``}``."""
    decoder = json.JSONDecoder()
    members: dict[str, tuple[int, int, int]] = {}
    if text[start:start + 1] != "{":
        raise BundleError("expected a JSON object")
    i = _skip_ws(text, start + 1)
    if text[i:i + 1] == "}":
        return members, i
    while True:
        key_start = i
        key, i = json.decoder.scanstring(text, i + 1)  # i at the opening quote
        i = _skip_ws(text, i)
        i = _skip_ws(text, i + 1)  # past ':'
        _, end = decoder.raw_decode(text, i)
        members[key] = (key_start, i, end)
        i = _skip_ws(text, end)
        if text[i] == "}":
            return members, i
        i = _skip_ws(text, i + 1)  # past ','


def top_level_spans(text: str) -> dict[str, tuple[int, int]]:
    """Character spans ``[start, end)`` of each top-level value of a JSON object text, by key.

    Parameters
    ----------
    text : a JSON document whose top level is an object (already known to parse)

    Returns
    -------
    dict : key -> (start, end) of its value's text (without surrounding whitespace)
    """
    i = _skip_ws(text, 0)
    if text[i:i + 1] != "{":
        raise BundleError("expected a JSON object at the top level")
    return {key: (a, b) for key, (_, a, b) in _members(text, i)[0].items()}


class _Layout:
    """How the existing file is laid out, so that what is written into it follows: its line ending,
    its indentation unit (None: compact, one line) and whether it escapes non-ASCII characters."""

    def __init__(self, text: str, top: Mapping[str, tuple[int, int, int]]) -> None:
        self.newline = "\r\n" if "\r\n" in text else "\n"
        first = min((k for k, _, _ in top.values()), default=None)
        self.unit = None if first is None else _indent_of(text, first)

    def dump(self, value: Any, indent: str | None) -> str:
        """``value`` as JSON text for a member whose line starts with ``indent`` (None: compact)."""
        if self.unit is None or indent is None:
            return json.dumps(value, ensure_ascii=False, allow_nan=False)
        return json.dumps(value, indent=self.unit, ensure_ascii=False, allow_nan=False).replace(
            "\n", self.newline + indent)


def _indent_of(text: str, pos: int) -> str | None:
    """The whitespace from the line start to ``pos`` when nothing else precedes it on its line, else None."""
    line_start = max(text.rfind("\n", 0, pos), text.rfind("\r", 0, pos)) + 1
    lead = text[line_start:pos]
    return lead if line_start > 0 and lead.strip(" \t") == "" else None


def _member_edit(text: str, obj: int, path: Sequence[str], value: Any, layout: _Layout, indent: str | None,
                 order: Sequence[str] = ()) -> tuple[int, int, str]:
    """The edit (start, end, replacement) that sets ``path`` inside the object at ``text[obj]`` to
    ``value``, touching nothing else: the innermost existing member's value is replaced, or the missing
    member inserted (after the member that precedes it in ``order``, else after the last one). ``indent``
    is the indentation of the object's own line."""
    members, close = _members(text, obj)
    key = path[0]
    if key in members:
        key_start, start, end = members[key]
        if len(path) == 1:
            return start, end, layout.dump(value, _indent_of(text, key_start))
        return _member_edit(text, start, path[1:], value, layout, _indent_of(text, key_start))
    for inner in reversed(path[1:]):
        value = {inner: value}
    name = json.dumps(key, ensure_ascii=False)
    if not members:
        inner_indent = None if indent is None or layout.unit is None else indent + layout.unit
        if inner_indent is None:
            return obj + 1, close, f"{name}: {layout.dump(value, None)}"
        return obj + 1, close, f"{layout.newline}{inner_indent}{name}: {layout.dump(value, inner_indent)}{layout.newline}{indent}"
    earlier = [k for k in order[:order.index(key)] if k in members] if key in order else []
    after = earlier[-1] if earlier else max(members, key=lambda k: members[k][2])
    sibling = _indent_of(text, members[after][0])
    gap = f",{layout.newline}{sibling}" if sibling is not None else ", "
    end = members[after][2]
    return end, end, f"{gap}{name}: {layout.dump(value, sibling)}"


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


def lock_path(path: str | os.PathLike[str]) -> Path:
    """The lock file of a bundle's read-modify-write: ``.NAME.lock`` beside it (kept; the lock is the
    operating system's, held on the open file, and is released when the writer ends, however it ends).

    Parameters
    ----------
    path : the bundle file

    Returns
    -------
    Path
    """
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


def write_bundle_section(path: str | os.PathLike[str], section: str, value: ValveModel | LuGre, *,
                         rig: RigGeometry, logs: Iterable[Any] = (), source: str | None = None) -> Path:
    """Write the ``valve`` or ``friction`` section of a bundle file; create the bundle if absent.

    Absent file: a new bundle with ``rig``, this section and provenance is written.
    Existing file: it must be a valid bundle of the same rig (geometry, mass and gas equal; a supply or
    temperature more than 1 % apart is a warning, see :func:`_first_rig_difference`); only ``section`` and this
    section's provenance entry ``provenance.sections[section]`` are replaced, every other byte of the
    file stays as it was (a section not yet present is inserted in the order format, rig, valve,
    friction, provenance; what is written follows the file's line ending and indentation, non-ASCII
    text as it is). The read-modify-write holds a lock (:func:`lock_path`): two commands writing
    sections of one bundle at the same moment both land. The file is written atomically; on any error
    the existing file is not changed.

    Provenance: ``provenance.sections[section] = {"created", "software", "source", "logs":
    [{"path", "sha256"}]}`` describes this write; the other top-level provenance keys (``created``,
    ``software``, ``source``, ``logs`` of the bundle's first write, as older bundles have them) and
    the other sections' entries are kept as text.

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
        is not a valid bundle (e.g. a valve whose supply differs from the rig's); a log is unreadable;
        another command held the bundle's lock for :data:`LOCK_TIMEOUT` seconds.
    OSError : the file could not be written (the existing file is unchanged).
    """
    from filelock import FileLock, Timeout

    path = Path(path)
    if section not in _SECTION_TYPES:
        raise BundleError(f"section: expected one of {list(OPTIONAL_SECTIONS)}, found {section!r}")
    if not isinstance(value, _SECTION_TYPES[section]):
        raise BundleError(f"{section}: expected a {_SECTION_TYPES[section].__name__}, found {type(value).__name__}")
    if not isinstance(rig, RigGeometry):
        raise BundleError(f"rig: expected a RigGeometry, found {type(rig).__name__}")
    entry = {"created": utc_now(), "software": software_version(), "source": source, "logs": _log_entries(logs)}
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = lock_path(path)
    try:
        with FileLock(lock, timeout=LOCK_TIMEOUT):
            if not path.exists():
                text = _new_bundle_text(path, section, value, rig, entry)
            else:
                text = _replace_section(path, section, value, rig, entry)
            atomic_write_text(path, text)
    except Timeout:
        raise BundleError(f"{path}: another command has been writing this bundle for {LOCK_TIMEOUT:g} s "
                          f"(lock {lock}); nothing written") from None
    return path


def _new_bundle_text(path: Path, section: str, value: ValveModel | LuGre, rig: RigGeometry,
                     entry: Mapping[str, Any]) -> str:
    """A new bundle file's text, as :meth:`Bundle.save` lays it out with non-ASCII text kept; validated."""
    provenance = {"created": entry["created"], "software": entry["software"], "sections": {section: dict(entry)}}
    data = Bundle(rig, **{section: value}, provenance=provenance).to_dict()
    text = json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    Bundle.from_dict(json.loads(text), str(path))  # what is written must load (e.g. its fit record)
    return text


def _read_exact(path: Path) -> str:
    """The file's text with its line endings as they are (no newline translation)."""
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BundleError(f"{path}: cannot read the bundle ({exc})") from None


def _replace_section(path: Path, section: str, value: ValveModel | LuGre, rig: RigGeometry,
                     entry: Mapping[str, Any]) -> str:
    """The new file text: ``section`` and ``provenance.sections[section]`` replaced, all else kept; validated."""
    data = read_json(path)
    existing = Bundle.from_dict(data, str(path))
    diff = _first_rig_difference(existing.rig, rig)
    if diff is not None:
        key, found, given = diff
        raise BundleError(f"{path}: rig.{key}: the bundle's rig has {found!r}, the given rig {given!r}; "
                          f"a bundle describes one rig (write to a new bundle, or correct the rig file)")
    text = _read_exact(path)
    if json.loads(text) != data:  # pragma: no cover - the file changed between the two reads (the lock forbids it)
        raise BundleError(f"{path}: the bundle changed while it was read")
    top_start = _skip_ws(text, 0)
    top, _ = _members(text, top_start)
    layout = _Layout(text, top)
    new_section = value.to_dict()
    edits = [_member_edit(text, top_start, [section], new_section, layout, "", SECTIONS),
             _member_edit(text, top_start, ["provenance", "sections", section], dict(entry), layout, "", SECTIONS)]
    new_text = text
    for start, end, replacement in sorted(edits, key=lambda e: e[0], reverse=True):
        new_text = new_text[:start] + replacement + new_text[end:]
    # the result must be the intended document and a valid bundle
    expected = json.loads(text)
    expected[section] = new_section
    provenance = expected.setdefault("provenance", {})
    provenance.setdefault("sections", {})[section] = json.loads(json.dumps(dict(entry)))
    result = json.loads(new_text)
    if result != expected:  # pragma: no cover - a bug in the splice above
        raise AssertionError(f"{path}: the edited bundle is not the intended document")
    Bundle.from_dict(result, str(path))
    return new_text
