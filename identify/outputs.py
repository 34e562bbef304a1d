"""Where a command writes, checked before the work, and what it replaces there.

Before the work (argparse ``type=`` functions, so that a bad path is refused in the first second,
not after a fit): ``-o BUNDLE`` must be a file that is a bundle, or a new file in a folder that can
be written; ``--out DIR`` must be a folder, or a new one whose nearest existing parent can be written.

What a command replaces (:func:`demo_replacement`, :func:`plan_replacement`; ``identify simulate``'s
is ``servopneu.datasets.simulate.dataset_replacement``), decided per command:

- ``identify demo --out DIR``: a ``bundle.json`` of the demo's own rig (a previous demo) is
  replaced (said); another rig's bundle, or a file that is not a bundle, is refused without
  ``--force``.
- ``identify plan --out DIR``: a plan with the same runs is replaced (said); an older plan with runs
  the new one does not have is refused without ``--force``, and with it those runs' files (the older
  ``plan.json`` names them) are removed, so that plan.md and the folder describe one plan.

Snapshots (:func:`snapshot`) let the command say after Ctrl-C whether an output was left unchanged.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from servopneu.plant.errors import InputError


class OutputError(InputError):
    """An output that would replace another run's files: names them and says how to proceed."""


def _writable_parent(path: Path) -> Path:
    """The nearest existing ancestor of ``path`` (which is created under it); an ArgumentTypeError
    where that is not a folder this process can write."""
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{path}: cannot write in {parent} (permission denied)")
    return parent


def bundle_output(value: str) -> str:
    """``type=`` of ``-o BUNDLE``: an existing bundle file, or a new file that can be created.

    Parameters
    ----------
    value : the path as given

    Returns
    -------
    str : ``value``

    Raises
    ------
    argparse.ArgumentTypeError : a folder, a file that is not a valid bundle (its first defect named),
        a file that cannot be written, or a folder that cannot be written.
    """
    path = Path(value)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{value}: is a folder, expected a bundle file (e.g. {path / 'bundle.json'})")
    if path.exists():
        from servopneu.plant import Bundle, BundleError

        try:
            Bundle.load(path)
        except BundleError as exc:
            raise argparse.ArgumentTypeError(f"{exc}; -o writes into an existing bundle only "
                                             f"(give a new file, or repair this one)") from None
        if not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError(f"{value}: cannot write the bundle (permission denied)")
    _writable_parent(path)
    return value


def output_folder(value: str) -> str:
    """``type=`` of ``--out DIR``: an existing folder, or one that can be created.

    Parameters
    ----------
    value : the path as given

    Returns
    -------
    str : ``value``

    Raises
    ------
    argparse.ArgumentTypeError : a file, or a folder that cannot be written or created.
    """
    path = Path(value)
    if path.exists():
        if not path.is_dir():
            raise argparse.ArgumentTypeError(f"{value}: is a file, expected a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{value}: cannot write in this folder (permission denied)")
        return value
    _writable_parent(path)
    return value


# ---------------------------------------------------------------------------------------------
# what a command replaces


def demo_replacement(out: str | os.PathLike[str], rig: Any, *, force: bool) -> list[str]:
    """What ``identify demo`` replaces in ``out``: the lines to print.

    Parameters
    ----------
    out : the demo's folder
    rig : the demo's rig (:class:`servopneu.plant.RigGeometry`)
    force : replace another rig's bundle

    Returns
    -------
    list of str

    Raises
    ------
    OutputError : ``out/bundle.json`` is another rig's bundle, or not a bundle, and not ``force``.
    """
    from servopneu.plant import Bundle, BundleError

    path = Path(out) / "bundle.json"
    if not path.exists():
        return []
    try:
        same = Bundle.load(path).rig.identity_difference(rig) is None
        what = "the previous demo's bundle" if same else "another rig's bundle"
    except BundleError:
        same, what = False, "a file that is not a valid bundle"
    if not same and not force:
        raise OutputError(f"{path}: is {what}; the demo would replace it: give another --out, or --force to "
                          f"replace it")
    return [f"replacing {path} ({what})"]


def plan_replacement(out: str | os.PathLike[str], runs: Sequence[str], *, force: bool) -> tuple[list[str], list[Path]]:
    """What ``identify plan`` replaces in ``out``: (lines to print, the older plan's files to remove).

    Parameters
    ----------
    out : the plan folder
    runs : the new plan's run names
    force : remove the older plan's runs that the new one does not have

    Returns
    -------
    (list of str, list of Path)

    Raises
    ------
    OutputError : an older plan in ``out`` has runs the new one does not, and not ``force``.
    """
    out = Path(out)
    record = out / "plan.json"
    if not record.exists() and not (out / "plan.md").exists():
        return [], []
    try:
        old_runs = [str(r["name"]) for r in json.loads(record.read_text(encoding="utf-8"))["runs"]]
    except (OSError, ValueError, KeyError, TypeError):
        old_runs = None
    if old_runs is None:
        if not force:
            raise OutputError(f"{out}: holds a plan.md without a readable plan.json (an older plan whose runs "
                              f"cannot be told apart): give another --out, or --force to write over it")
        return [f"replacing the plan in {out} (files of the older plan not named by a plan.json are left)"], []
    stale = [name for name in old_runs if name not in set(runs)]
    if not stale:
        return [f"replacing the plan in {out} ({len(old_runs)} runs, the same names)"], []
    if not force:
        shown = ", ".join(stale[:4]) + (f" and {len(stale) - 4} more" if len(stale) > 4 else "")
        raise OutputError(f"{out}: holds an older plan with {len(stale)} runs that the new plan does not have "
                          f"({shown}); they would stay beside the new plan.md: give another --out, or --force to "
                          f"remove them")
    remove = [p for name in stale for p in (out / f"{name}.csv", out / f"{name}.mcap") if p.is_file()]
    return [f"replacing the older plan in {out}: {len(stale)} of its runs removed ({len(remove)} files)"], remove


# ---------------------------------------------------------------------------------------------
# what an interrupted command left


def snapshot(path: str | os.PathLike[str] | None) -> Any:
    """A comparable record of a file or folder as it is now (None where absent)."""
    if path is None:
        return None
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return None
    if p.is_dir():
        try:
            return sorted((c.name, c.stat().st_mtime_ns, c.stat().st_size) for c in p.iterdir() if c.is_file())
        except OSError:
            return ()
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def interrupted_state(outputs: Mapping[str, Any]) -> str:
    """What an interrupted command left, from :func:`snapshot` of each output taken before it ran.

    Parameters
    ----------
    outputs : output path as given -> its snapshot before the run

    Returns
    -------
    str : ``"bundle.json unchanged"``, ``"plan/ partly written"``, ``"nothing written"``...
    """
    if not outputs:
        return "nothing written"
    parts = []
    for path, before in outputs.items():
        now = snapshot(path)
        if now == before:
            parts.append(f"{path} unchanged" if before is not None else f"{path} not written")
        elif Path(path).is_dir():
            parts.append(f"{path} partly written")
        else:
            parts.append(f"{path} written before the interrupt")
    return ", ".join(parts)
