"""The examples of docs/howto/deploy.md are real: the interface it shows is the generated header's,
its C compiles warning-free against an export on each compiler, its smooth step is the paper's
eq. 55 as the workbench computes it, and its C++ wrapper compiles as C++17. The Simulink
S-function (needs MATLAB's simstruc.h) and the ROS 2 node (needs rclcpp) are not compiled here."""

from __future__ import annotations

import ctypes
import re
from pathlib import Path

import numpy as np
import pytest

from servopneu.controller.references import smooth_step
from servopneu.identify.export import ExportError, build, compile_library, find_compiler, run_compiler
from servopneu.identify.export.compiler import library_suffix
from servopneu.plant import Bundle

from .conftest import export_with

PAGE = Path(__file__).resolve().parents[3] / "docs" / "howto" / "deploy.md"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", flags=re.S | re.M)
NOT_COMPILED = {"servopneu_sfun.c", "servopneu_node.cpp"}


def _blocks() -> dict[str, str]:
    """The page's C and C++ blocks by the file name of their first comment; the interface block as 'interface'."""
    out = {}
    for lang, text in FENCE.findall(PAGE.read_text(encoding="utf-8")):
        if lang not in ("c", "cpp"):
            continue
        name = re.match(r"\s*(?:/\*|//)\s*([\w.]+)", text)
        out[name.group(1) if name and "." in name.group(1) else "interface"] = text
    return out


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    return export_with(tmp_path_factory.mktemp("deploy"), Bundle.paper(), {"complementary_tau": 0.01})


def _declarations(text: str) -> list[str]:
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    code = re.sub(r"\s+", " ", code)
    return sorted(d.strip() + ";" for d in re.findall(r"((?:size_t|void|double) servopneu_\w+\([^)]*\))\s*;", code))


def test_the_page_has_the_examples_this_test_knows():
    assert set(_blocks()) == {"interface", "smooth_move.c", "control_loop.c", "servopneu_sfun.c",
                              "servopneu_controller.hpp", "servopneu_node.cpp"}


def test_the_interface_shown_is_the_headers(export):
    header = (export.directory / "servopneu_controller.h").read_text()
    shown = _declarations(_blocks()["interface"])
    assert len(shown) == 4 and shown == _declarations(header)


@pytest.mark.parametrize("name", ["smooth_move.c", "control_loop.c"])
def test_the_c_examples_compile_without_a_warning(export, compiler, name, tmp_path):
    source = tmp_path / name
    source.write_text(_blocks()[name])
    assert run_compiler(["-O2", "-I", export.directory, "-c", source, "-o", tmp_path / "x.o"], compiler).strip() == ""


def test_the_smooth_move_is_the_papers_smooth_step(export, tmp_path):
    source = tmp_path / "smooth_move.c"
    source.write_text(_blocks()["smooth_move.c"])
    lib = ctypes.CDLL(str(compile_library([source], tmp_path / f"smooth{library_suffix()}")))
    fn = lib.smooth_move
    fn.argtypes = [ctypes.c_double] * 4 + [ctypes.POINTER(ctypes.c_double)]
    fn.restype = None
    y0, y1, T = 0.12, 0.87, 1.7
    t = np.linspace(-0.2, T + 0.2, 301)
    s = smooth_step(t / T)                        # s and d^k s / dtau^k
    expected = np.array([y0 + (y1 - y0) * s[0], *((y1 - y0) * s[k] / T**k for k in (1, 2, 3))])
    found = np.empty((4, t.size))
    out = (ctypes.c_double * 4)()
    for i, ti in enumerate(t):
        fn(ti, y0, y1, T, out)
        found[:, i] = list(out)
    scale = np.max(np.abs(expected), axis=1, keepdims=True)
    assert np.all(np.abs(found - expected) <= 1e-12 * scale)


def test_the_cpp_wrapper_compiles_and_steps_like_the_c(export, tmp_path):
    """The wrapper, compiled as C++17 and linked with the export compiled as C, gives the C's command."""
    try:
        find_compiler(None, "c++")
    except ExportError:
        pytest.skip("no C++ compiler")
    (tmp_path / "servopneu_controller.hpp").write_text(_blocks()["servopneu_controller.hpp"])
    user = tmp_path / "use.cpp"
    user.write_text('#include "servopneu_controller.hpp"\n'
                    'extern "C" double one_step(double y);\n'
                    "double one_step(double y) { ServopneuController c; return c.step(y, 4e5, 3e5, y + 0.01, 0, 0, 0); }\n")
    obj = tmp_path / "controller.o"
    run_compiler(["-O2", "-fPIC", "-c", export.source_path, "-o", obj])
    library = tmp_path / f"wrapper{library_suffix()}"
    out = run_compiler(["-O2", "-fPIC", "-shared", "-I", export.directory, "-I", tmp_path, user, obj, "-o", library,
                        "-lm"], language="c++")
    assert out.strip() == ""
    lib = ctypes.CDLL(str(library))
    lib.one_step.argtypes, lib.one_step.restype = [ctypes.c_double], ctypes.c_double
    c = build(export.source_path)
    for y in (0.2, 0.5, 0.8):
        c.reset()
        expected = c.step(y, 4e5, 3e5, y + 0.01, 0.0, 0.0, 0.0)
        assert lib.one_step(y) == expected and abs(expected) > 1e-3
