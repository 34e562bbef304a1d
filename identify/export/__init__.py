"""``identify export``: the calibrated controller as C99 for the rig's real-time target.

:func:`export_controller` writes ``servopneu_controller.h``, ``servopneu_controller.c`` and a
``README.md``: the cascade controller ``identify validate`` replays for a rig file, with its
gains, model and valve map as constants. :func:`check_export` compiles the export
(:mod:`.compiler`: the system's C compiler, else the ``ziglang`` package's) and replays logged
runs through it and the workbench's controller.
"""

from .check import CHECK_TOLERANCE, LogCheck, check_export, compare, replay_inputs
from .compiler import CompiledController, build, compile_library, find_compiler, run_compiler
from .errors import CompileError, ExportError
from .generate import DEFAULT_PERIOD, FAMILIES, Export, SourceFile, export_controller, render, resolve_controller

__all__ = ["CHECK_TOLERANCE", "DEFAULT_PERIOD", "FAMILIES", "CompileError", "CompiledController", "Export", "ExportError",
           "LogCheck", "SourceFile", "build", "check_export", "compare", "compile_library", "export_controller",
           "find_compiler", "render", "replay_inputs", "resolve_controller", "run_compiler"]
