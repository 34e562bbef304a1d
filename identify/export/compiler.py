"""Compiling the exported C and loading it with ctypes, to check it against the workbench.

The compiler is the system's ``cc`` (``gcc``, ``clang``) where there is one, else the one the
``ziglang`` package brings (``python -m ziglang cc``, ``pip install ziglang``), so that a
machine with only Python can check an export. ``SERVOPNEU_CC`` (or the ``compiler`` argument)
chooses: ``zig``, ``system``, or a command such as ``clang-17``.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CompileError, ExportError

#: the language standard and warnings the export is held to (docs/howto/deploy.md)
WARNING_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic")
#: the environment variable that chooses the compiler (see :func:`find_compiler`)
COMPILER_ENV = "SERVOPNEU_CC"
_SYSTEM = {"c": ("cc", "gcc", "clang"), "c++": ("c++", "g++", "clang++")}


def _zig(language: str) -> tuple[str, ...]:
    if importlib.util.find_spec("ziglang") is None:
        raise ExportError(f"{COMPILER_ENV}=zig: the ziglang package is not installed (pip install ziglang)")
    return (sys.executable, "-m", "ziglang", "cc" if language == "c" else "c++")


def find_compiler(compiler: str | None = None, language: str = "c") -> tuple[str, ...]:
    """The command that compiles C (or C++).

    Parameters
    ----------
    compiler : str, optional
        ``"auto"`` (the system's cc, gcc or clang, else ziglang's), ``"system"`` (only the
        system's), ``"zig"`` (only ziglang's), or a command line (``"clang-17"``,
        ``"/opt/x/bin/gcc -m64"``). None: the ``SERVOPNEU_CC`` environment variable, else ``"auto"``.
    language : str
        ``"c"`` or ``"c++"`` (the system's c++, g++, clang++; ``ziglang c++``).

    Returns
    -------
    tuple of str
        The command's words.

    Raises
    ------
    ExportError
        No compiler of that choice on this machine (says how to get one).
    """
    choice = compiler if compiler is not None else (os.environ.get(COMPILER_ENV) or "auto")
    if choice == "zig":
        return _zig(language)
    if choice in ("auto", "system"):
        for name in _SYSTEM[language]:
            path = shutil.which(name)
            if path:
                return (path,)
        if choice == "auto" and importlib.util.find_spec("ziglang") is not None:
            return _zig(language)
        raise ExportError(f"no {language.upper()} compiler: none of {', '.join(_SYSTEM[language])} on PATH"
                          + (" and no ziglang package; pip install ziglang" if choice == "auto" else
                             f" ({COMPILER_ENV}=system)"))
    words = tuple(shlex.split(choice))
    if not words or shutil.which(words[0]) is None:
        raise ExportError(f"{COMPILER_ENV}: expected 'auto', 'system', 'zig' or a compiler command, found {choice!r} "
                          f"(not on PATH)")
    return words


def library_suffix() -> str:
    """The shared-library file suffix of this platform (``.so``, ``.dylib``, ``.dll``)."""
    if sys.platform == "win32":
        return ".dll"
    return ".dylib" if sys.platform == "darwin" else ".so"


def run_compiler(args: Sequence[str | os.PathLike[str]], compiler: str | None = None, language: str = "c",
                 werror: bool = True) -> str:
    """Run the compiler with the export's warning flags (and ``-Werror``) and ``args``.

    Parameters
    ----------
    args : sequence
        Further arguments (sources, ``-c``, ``-o OUT``, ``-O2``, ...).
    compiler : str, optional
        As :func:`find_compiler`.
    language : str
        ``"c"`` (with ``-std=c99``) or ``"c++"`` (with ``-std=c++17``).
    werror : bool
        Turn every warning into an error.

    Returns
    -------
    str
        What the compiler printed on stderr (empty when it had nothing to say).

    Raises
    ------
    ExportError
        No compiler.
    CompileError
        The compiler failed; the message holds the command and its output.
    """
    cc = find_compiler(compiler, language)
    flags = WARNING_FLAGS if language == "c" else ("-std=c++17", *WARNING_FLAGS[1:])
    cmd = [*cc, *flags, *(["-Werror"] if werror else []), *(str(a) for a in args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompileError(f"{shlex.join(cmd)} failed (exit {proc.returncode}):\n{proc.stderr.strip()}")
    return proc.stderr


def compile_library(sources: Sequence[str | os.PathLike[str]], output: str | os.PathLike[str],
                    compiler: str | None = None, flags: Sequence[str] = ("-O2",)) -> Path:
    """Compile C ``sources`` into the shared library ``output``, warning-free (``-Werror``).

    Parameters
    ----------
    sources : sequence of paths
        The C files (the export's ``servopneu_controller.c``, and any harness).
    output : path
        The library to write.
    compiler : str, optional
        As :func:`find_compiler`.
    flags : sequence of str
        Further flags (default ``-O2``; ``-I DIR``, ``-D...``).

    Returns
    -------
    pathlib.Path
        ``output``.

    Raises
    ------
    ExportError, CompileError
        As :func:`run_compiler`.
    """
    position_independent = [] if sys.platform == "win32" else ["-fPIC"]
    maths = [] if sys.platform == "win32" else ["-lm"]
    run_compiler([*flags, "-shared", *position_independent, "-o", output, *sources, *maths], compiler)
    return Path(output)


def _unload(handle: int, folder: tempfile.TemporaryDirectory[str] | None) -> None:
    """Close a library ctypes loaded, then remove its folder. The loader knows a loaded library by
    its file's identity: left open while its file is deleted, a later library whose file reuses
    the inode would be taken for it."""
    import _ctypes

    close = getattr(_ctypes, "FreeLibrary" if sys.platform == "win32" else "dlclose", None)
    if close is not None:
        close(handle)
    if folder is not None:
        folder.cleanup()


class CompiledController:
    """An exported controller compiled and loaded with ctypes: one controller state, the four
    functions of its header, and :meth:`commands` to run it over recorded inputs.

    The library is closed when the controller is garbage-collected (and its temporary folder
    removed); ``lib`` is valid while the controller lives. Several controllers may load one
    library file: the loader shares its code and any data, each has its own state.

    Parameters
    ----------
    library : path
        The shared library (:func:`compile_library` of the export's C file).
    folder : tempfile.TemporaryDirectory, optional
        The temporary folder holding the library, removed with the controller.
    """

    def __init__(self, library: str | os.PathLike[str],
                 folder: tempfile.TemporaryDirectory[str] | None = None) -> None:
        self.library_path = Path(library)
        lib = ctypes.CDLL(str(self.library_path))
        weakref.finalize(self, _unload, lib._handle, folder)
        lib.servopneu_state_size.argtypes = []
        lib.servopneu_state_size.restype = ctypes.c_size_t
        lib.servopneu_reset.argtypes = [ctypes.c_void_p]
        lib.servopneu_reset.restype = None
        lib.servopneu_step.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 7
        lib.servopneu_step.restype = ctypes.c_double
        lib.servopneu_command_raw.argtypes = [ctypes.c_double]
        lib.servopneu_command_raw.restype = ctypes.c_double
        self.lib = lib
        size = int(lib.servopneu_state_size())
        # doubles, so the storage is aligned as the C state needs
        self._state = (ctypes.c_double * max(1, -(-size // ctypes.sizeof(ctypes.c_double))))()
        self._step = lib.servopneu_step
        self.reset()

    @property
    def state_size(self) -> int:
        """``servopneu_state_size()`` [bytes]."""
        return int(self.lib.servopneu_state_size())

    def reset(self) -> None:
        """``servopneu_reset`` of this controller's state."""
        self.lib.servopneu_reset(self._state)

    def step(self, y: float, p1: float, p2: float, y_d: float, v_d: float, a_d: float, j_d: float) -> float:
        """``servopneu_step``: u [V] from the readings y [m], p1, p2 [Pa] and the reference [m, m/s, m/s^2, m/s^3]."""
        return self._step(self._state, y, p1, p2, y_d, v_d, a_d, j_d)

    __call__ = step

    def command_raw(self, u: float) -> float:
        """``servopneu_command_raw``: u [V] in the rig file's raw command units."""
        return float(self.lib.servopneu_command_raw(u))

    def commands(self, measured: Any, reference: Any) -> np.ndarray:
        """Reset, then one step per tick.

        Parameters
        ----------
        measured : array_like
            (3, N): y [m], p1, p2 [Pa] at the ticks.
        reference : array_like
            (4, N): y_d and its first three derivatives [m, m/s, m/s^2, m/s^3].

        Returns
        -------
        numpy.ndarray
            (N,) u [V].
        """
        meas = np.asarray(measured, dtype=float)
        ref = np.asarray(reference, dtype=float)
        self.reset()
        step, state = self._step, self._state
        rows = zip(meas[0].tolist(), meas[1].tolist(), meas[2].tolist(), ref[0].tolist(), ref[1].tolist(),
                   ref[2].tolist(), ref[3].tolist())
        return np.array([step(state, *row) for row in rows], dtype=float)


def build(source: str | os.PathLike[str], compiler: str | None = None,
          extra_sources: Sequence[str | os.PathLike[str]] = (), flags: Sequence[str] = ("-O2",)) -> CompiledController:
    """Compile an exported C file (with its header beside it) in a temporary folder and load it.

    Parameters
    ----------
    source : path
        ``servopneu_controller.c``.
    compiler : str, optional
        As :func:`find_compiler`.
    extra_sources : sequence of paths
        More C files for the same library.
    flags : sequence of str
        Compiler flags (default ``-O2``).

    Returns
    -------
    CompiledController

    Raises
    ------
    ExportError, CompileError
        As :func:`run_compiler`.
    """
    folder = tempfile.TemporaryDirectory(prefix="servopneu-export-", ignore_cleanup_errors=True)
    library = Path(folder.name) / f"servopneu_controller{library_suffix()}"
    compile_library([source, *extra_sources], library, compiler, flags)
    return CompiledController(library, folder)
