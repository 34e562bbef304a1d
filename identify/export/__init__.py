"""``identify export``: the calibrated controller as C99 for the rig's real-time target.

:func:`export_controller` writes ``servopneu_controller.h``, ``servopneu_controller.c`` and a
``README.md``: the cascade controller ``identify validate`` replays for a rig file, with its
gains, model and valve map as constants. :func:`check_export` compiles the export
(:mod:`.compiler`: the system's C compiler, else the ``ziglang`` package's) and replays logged
runs through it and the workbench's controller.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .check import CHECK_TOLERANCE, LogCheck, check_export, compare, replay_inputs  # noqa: F401
    from .compiler import CompiledController, build, compile_library, find_compiler, run_compiler  # noqa: F401
    from .errors import CompileError, ExportError  # noqa: F401
    from .generate import (  # noqa: F401
        DEFAULT_PERIOD,
        FAMILIES,
        Export,
        SourceFile,
        export_controller,
        render,
        resolve_controller,
    )

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "CHECK_TOLERANCE": ".check",
    "LogCheck": ".check",
    "check_export": ".check",
    "compare": ".check",
    "replay_inputs": ".check",
    "CompiledController": ".compiler",
    "build": ".compiler",
    "compile_library": ".compiler",
    "find_compiler": ".compiler",
    "run_compiler": ".compiler",
    "CompileError": ".errors",
    "ExportError": ".errors",
    "DEFAULT_PERIOD": ".generate",
    "FAMILIES": ".generate",
    "Export": ".generate",
    "SourceFile": ".generate",
    "export_controller": ".generate",
    "render": ".generate",
    "resolve_controller": ".generate",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
