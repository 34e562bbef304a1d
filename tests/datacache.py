"""Data sets, identified bundles and demo runs shared by every test of a session, on disk.

A test that needs a synthetic data set, or a bundle identified from one, asks the session's
:class:`SharedData` (the ``shared_data`` fixture of tests/conftest.py) instead of generating or
identifying its own: the first worker that asks builds it, under a lock file, and every other
worker and test of the session reads the same files.

- The directory is one per session, shared by all pytest-xdist workers (the workers' base
  temporary directories are inside the controller's one): ``<session base temp>/shared-data``.
  ``SERVOPNEU_TEST_DATA=DIR`` names another one, kept from session to session; the user's
  ``~/.cache`` is never used (the default data set goes to ``XDG_CACHE_HOME`` set inside it).
- A data set is :func:`servopneu.datasets.cached_dataset` in a directory named by the rig (its truth,
  sensors and controller model), seed, experiments, format and settings: reused when its manifest
  header (generator version included) matches and every file's sha256 matches the manifest.
- Anything else (an identified bundle, a demo run) is built by a function into a directory named by
  a digest of its inputs and of the package's source files (a bundle depends on the identification
  code, which has no version of its own), and listed with each file's sha256 in ``files.json``, written
  last: a directory whose listing is missing or whose files do not match it is built again.
- Entries are read-only for the tests that use them: a test writes its own outputs into its own
  ``tmp_path``.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import shutil
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from filelock import FileLock

ENV = "SERVOPNEU_TEST_DATA"
LISTING = "files.json"
#: the package's source folders: a change to any file there builds every bundle and demo run again
SOURCE_DIRS = ("servopneu", "plant", "controller", "identify", "datasets")
ROOT = Path(__file__).resolve().parents[1]


def _digest(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def source_fingerprint(root: Path = ROOT, folders: Iterable[str] = SOURCE_DIRS) -> str:
    """sha256 over the package's Python and template files (paths and contents)."""
    h = hashlib.sha256()
    for folder in folders:
        for path in sorted((root / folder).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix in (".py", ".c", ".h", ".toml"):
                h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _listing(directory: Path) -> dict[str, str]:
    return {str(p.relative_to(directory)): _sha256(p) for p in sorted(directory.rglob("*"))
            if p.is_file() and p.name != LISTING}


def _intact(directory: Path) -> bool:
    try:
        expected = json.loads((directory / LISTING).read_text())
    except (OSError, ValueError):
        return False
    return expected == _listing(directory)


class SharedData:
    """The session's shared data (see the module docstring).

    Parameters
    ----------
    root : Path
        The session-wide directory (created if missing).
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.source = source_fingerprint()

    @property
    def xdg_cache_home(self) -> Path:
        """What ``XDG_CACHE_HOME`` is during the session: the default data set is cached there."""
        return self.root / "xdg-cache"

    def dataset(self, rig: Any = "paper", *, experiments: Sequence[str] | str | None = None, seed: int = 0,
                fmt: str = "workbench", quick: bool = True) -> Any:
        """A synthetic data set (:func:`servopneu.datasets.generate`'s arguments), generated once a session.

        Returns
        -------
        servopneu.datasets.DatasetManifest
        """
        from servopneu.datasets import EXPERIMENTS, cached_dataset, get_rig

        synthetic = get_rig(rig)
        names = tuple(EXPERIMENTS) if experiments is None else experiments
        if isinstance(names, str):
            names = tuple(e.strip() for e in names.split(",") if e.strip())
        key = _digest({"rig": synthetic.to_dict(), "controller": synthetic.controller_bundle.to_dict(),
                       "experiments": list(names), "seed": seed, "fmt": fmt, "quick": quick})
        directory = self.root / "datasets" / f"{synthetic.name}-s{seed}-{fmt}-{key[:16]}"
        return cached_dataset(synthetic, directory, names, seed=seed, fmt=fmt, quick=quick)

    def default_dataset(self) -> Any:
        """The embedded default data set where ``identify demo`` finds it during the session."""
        from servopneu.datasets import default_dataset

        return default_dataset()

    def built(self, name: str, inputs: Mapping[str, Any], build: Callable[[Path], None]) -> Path:
        """A directory made by ``build(directory)`` once a session (and again when its files changed).

        Parameters
        ----------
        name : str
            What it is (the directory's name starts with it).
        inputs : mapping
            JSON-able description of everything the result depends on besides the package's source
            (data set manifests' sha256, rig files' sha256, options).
        build : callable
            Writes the result into the (empty) directory it is given; runs under the entry's lock.

        Returns
        -------
        Path
            The directory, its files listed with their sha256 in ``files.json``.
        """
        directory = self.root / "built" / f"{name}-{_digest({'inputs': inputs, 'source': self.source})[:16]}"
        directory.parent.mkdir(parents=True, exist_ok=True)
        with FileLock(f"{directory}.lock"):
            if _intact(directory):
                return directory
            shutil.rmtree(directory, ignore_errors=True)
            directory.mkdir()
            try:
                build(directory)
            except BaseException:
                shutil.rmtree(directory, ignore_errors=True)
                raise
            (directory / LISTING).write_text(json.dumps(_listing(directory), indent=1) + "\n")
        return directory

    def identified(self, manifest: Any, rig_file: str | os.PathLike[str] | None = None) -> Path:
        """The bundle ``identify valve`` + ``identify friction`` make from a data set's own logs.

        The valve section from its valve-step logs, the friction section from its motion and
        presliding logs, written as ``identify demo`` writes them (the identification's warnings are
        not under test here; each pipeline's own tests check them).

        Parameters
        ----------
        manifest : servopneu.datasets.DatasetManifest
            The data set (from :meth:`dataset`).
        rig_file : path, optional
            The rig file of ROS 2 logs.

        Returns
        -------
        Path
            ``bundle.json`` (read-only: copy it before writing into it).
        """
        inputs = {"manifest": _sha256(manifest.directory / "manifest.json"),
                  "rig_file": _sha256(Path(rig_file)) if rig_file is not None else None}

        def build(directory: Path) -> None:
            from servopneu.identify.friction import identify_friction, write_friction
            from servopneu.identify.valve import identify_valve, write_valve

            path = directory / "bundle.json"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                valve = identify_valve(manifest.paths("valve-step"), rig_file)
                write_valve(valve, path)
                friction = identify_friction(manifest.paths("motion") + manifest.paths("presliding"), rig_file)
            write_friction(friction, path)

        return self.built("identified", inputs, build) / "bundle.json"

    def demo(self) -> Path:
        """One ``identify demo --out DIR`` run (the command, in this process) into a folder that held
        a file of the user's (``notes.txt``); its standard output in ``stdout.txt`` beside it.

        Returns
        -------
        Path
            DIR, with the demo's ``bundle.json``, ``metrics.json``, ``report.html``, ... (read-only).
        """
        def build(directory: Path) -> None:
            from servopneu.identify.cli import main

            (directory / "notes.txt").write_text("the user's own file")
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                status = main(["demo", "--out", str(directory)])
            (directory / "stdout.txt").write_text(f"exit status {status}\n{out.getvalue()}")

        return self.built("demo", {"command": "identify demo"}, build)


def session_root(base_temp: Path, worker: str | None) -> Path:
    """The session's shared directory: ``$SERVOPNEU_TEST_DATA``, else ``shared-data`` in the session's
    base temporary directory (the parent of an xdist worker's own)."""
    given = os.environ.get(ENV)
    if given:
        return Path(given).expanduser().resolve()
    return (base_temp.parent if worker else base_temp) / "shared-data"
