"""What the exported C is made of: C99 that compiles warning-free at several optimisation levels on
each compiler, includes only <math.h>, <stddef.h>, <stdint.h>, keeps no mutable static state,
allocates nothing, does no I/O, and carries the numbers of the controller as exact doubles."""

from __future__ import annotations

import re

import pytest

from servopneu.identify.export import run_compiler

from .conftest import export_with, varied_iso, varied_perondi

GAINS = {"KD": 48.0, "complementary_tau": 0.01}


@pytest.fixture(scope="module", params=["perondi-guenther", "iso6358"])
def export(request, tmp_path_factory):
    bundle = varied_perondi(3) if request.param == "perondi-guenther" else varied_iso(4)
    return export_with(tmp_path_factory.mktemp(request.param), bundle, GAINS)


def _code(text: str) -> str:
    """The C without its comments."""
    return re.sub(r"/\*.*?\*/", "", text, flags=re.S)


def test_only_the_allowed_headers_and_no_heap_io_or_mutable_statics(export):
    source = _code(export.source_path.read_text())
    header = _code((export.directory / "servopneu_controller.h").read_text())
    includes = re.findall(r'^#include\s+([<"][^>"]+[>"])', source + header, re.M)
    assert set(includes) == {'"servopneu_controller.h"', "<math.h>", "<stddef.h>", "<stdint.h>"}
    for word in ("malloc", "calloc", "realloc", "free(", "printf", "FILE", "fopen", "errno", "volatile", "extern "):
        assert word not in source, word
    for line in re.findall(r"^static\s+.*$", source, re.M):
        # a file-scope static is a constant or a function, never a variable
        assert line.startswith("static const ") or re.match(r"static \w+ sp_\w+\(", line), line
    for decl in re.findall(r"^(?!static|typedef|#|\s|}|{|size_t servopneu|void servopneu|double servopneu)\S.*$",
                           source, re.M):
        pytest.fail(f"a file-scope declaration that is not static const: {decl}")


@pytest.mark.parametrize("optimisation", ["-O0", "-O2", "-O3"])
def test_it_compiles_without_a_warning(export, compiler, optimisation, tmp_path):
    stderr = run_compiler([optimisation, "-c", export.source_path, "-o", tmp_path / "c.o"], compiler)
    assert stderr.strip() == ""


def test_the_constants_are_the_controllers_doubles(export):
    """Every gain and model number of the record the workbench's kernel reads appears in the C as a
    literal that reads back as that double."""
    source = export.source_path.read_text()
    record = export.controller.kernel_params()[0]
    names = {"KD": "KD", "lam": "LAMBDA", "Kp": "KP", "K": "K", "kv": "KV", "velocity_filter_tau": "VELOCITY_FILTER_TAU",
             "inverse_blend": "INVERSE_BLEND", "complementary_tau": "COMPLEMENTARY_TAU", "M": "M", "A": "A", "L": "L",
             "V10": "V10", "V20": "V20", "r": "R", "rRT": "RRT", "sigma0": "SIGMA0", "sigma1": "SIGMA1",
             "sigma2": "SIGMA2", "Fc": "FC", "Fs": "FS", "vs": "VS"}
    assert set(names) == set(record.dtype.names) - {"friction_compensation"}
    for field, c_name in names.items():
        literal = re.search(rf"^static const double SP_{c_name} = ([^;]+);", source, re.M).group(1)
        assert float(literal) == float(record[field]), field
    knots = re.search(r"SP_KNOTS\[SP_N_KNOTS\] = \{([^}]*)\}", source).group(1)
    assert [float(x) for x in knots.split(",")] == list(export.controller.bundle.valve.kernel.knots)
