"""The exported controller's cost on a target (identify export).

    python scripts/bench_export.py [--quick]

Per valve family (the paper's Perondi-Guenther map; the iso-valve rig's ISO 6358 valve), the
controller exported with the paper's gains and friction compensation, fed the readings and
reference of a closed-loop run of the paper's polynomial (SensorNoise.typical(), 16 s; --quick 4 s):

export_step_ns_<family>               ns per servopneu_step, compiled with -O2 by the system's cc (else
                                      ziglang's), called from a C loop in another translation unit; best of 7
export_step_period_fraction_<family>  that time / SERVOPNEU_PERIOD_S (1 ms)
export_<fn>_per_step_<family>         libm calls per step (exp, expm1, atan, sqrt, pow; mean over the run),
                                      counted by a second build whose calls go through counting wrappers
                                      (-include of a header that redefines them)
export_libm_calls_max_<family>        the most libm calls one step made
"""

from __future__ import annotations

import argparse
import ctypes
import math
import tempfile
import time
from pathlib import Path

import numpy as np

#: the libm functions the controller may call, in the order the counting wrappers count them
FUNCTIONS = ("exp", "expm1", "atan", "sqrt", "pow")

_COUNTING_H = """\
#ifndef SP_COUNTING_H
#define SP_COUNTING_H
#include <math.h>
double sp_count_exp(double x);
double sp_count_expm1(double x);
double sp_count_atan(double x);
double sp_count_sqrt(double x);
double sp_count_pow(double x, double y);
#define exp(x) sp_count_exp(x)
#define expm1(x) sp_count_expm1(x)
#define atan(x) sp_count_atan(x)
#define sqrt(x) sp_count_sqrt(x)
#define pow(x, y) sp_count_pow(x, y)
#endif
"""

_COUNTING_C = """\
#include <math.h>
#include <stdint.h>
static uint64_t counts[5];
double sp_count_exp(double x) { ++counts[0]; return exp(x); }
double sp_count_expm1(double x) { ++counts[1]; return expm1(x); }
double sp_count_atan(double x) { ++counts[2]; return atan(x); }
double sp_count_sqrt(double x) { ++counts[3]; return sqrt(x); }
double sp_count_pow(double x, double y) { ++counts[4]; return pow(x, y); }
void sp_counts(uint64_t *out) { int i; for (i = 0; i < 5; ++i) { out[i] = counts[i]; counts[i] = 0; } }
"""

_TIMING_C = """\
#include <stddef.h>
#include "servopneu_controller.h"
double sp_bench_run(double *state, const double *in, size_t n, double *u)
{
    size_t k;
    double sum = 0.0;
    servopneu_reset(state);
    for (k = 0; k < n; ++k) {
        const double *x = in + 7 * k;
        u[k] = servopneu_step(state, x[0], x[1], x[2], x[3], x[4], x[5], x[6]);
        sum += u[k];
    }
    return sum;
}
"""


def counting_build(source: Path, folder: Path, compiler: str | None = None):
    """The export compiled with its libm calls through counting wrappers; the loaded controller's
    ``lib.sp_counts(uint64[5])`` returns the calls since the last read (and clears them)."""
    from servopneu.identify.export import build, run_compiler

    header, wrappers = folder / "sp_counting.h", folder / "sp_counting.c"
    header.write_text(_COUNTING_H)
    wrappers.write_text(_COUNTING_C)
    obj = folder / "sp_counting.o"
    run_compiler(["-O2", "-fPIC", "-c", wrappers, "-o", obj], compiler)
    compiled = build(source, compiler, extra_sources=[obj], flags=["-O2", "-include", str(header)])
    compiled.lib.sp_counts.argtypes = [ctypes.POINTER(ctypes.c_uint64)]
    compiled.lib.sp_counts.restype = None
    return compiled


def libm_counts(compiled, measured: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(N, 5) libm calls of each step (columns :data:`FUNCTIONS`) of a :func:`counting_build` controller."""
    counts = (ctypes.c_uint64 * 5)()
    compiled.reset()
    compiled.lib.sp_counts(counts)
    out = np.empty((measured.shape[1], 5), dtype=np.int64)
    for k in range(measured.shape[1]):
        compiled.step(*measured[:, k], *reference[:, k])
        compiled.lib.sp_counts(counts)
        out[k] = list(counts)
    return out


def step_ns(source: Path, folder: Path, measured: np.ndarray, reference: np.ndarray, repeat: int = 7,
            compiler: str | None = None) -> float:
    """Best-of-``repeat`` ns per servopneu_step over the run, -O2, called from a C loop."""
    from servopneu.identify.export import build

    harness = folder / "sp_timing.c"
    harness.write_text(_TIMING_C)
    compiled = build(source, compiler, extra_sources=[harness], flags=["-O2", "-I", str(source.parent)])
    run = compiled.lib.sp_bench_run
    pointer = ctypes.POINTER(ctypes.c_double)
    run.argtypes = [pointer, pointer, ctypes.c_size_t, pointer]
    run.restype = ctypes.c_double
    inputs = np.ascontiguousarray(np.vstack([measured, reference]).T)
    u = np.empty(inputs.shape[0])
    state = (ctypes.c_double * -(-compiled.state_size // ctypes.sizeof(ctypes.c_double)))()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        run(state, inputs.ctypes.data_as(pointer), inputs.shape[0], u.ctypes.data_as(pointer))
        best = min(best, time.perf_counter() - t0)
    return 1e9 * best / inputs.shape[0]


def bench_export(quick: bool = False) -> list[tuple[str, float]]:
    import warnings

    from servopneu.controller import CascadeController, SensorNoise, closed_loop
    from servopneu.controller.references import make_reference, sample_reference
    from servopneu.datasets.rigs import iso_valve_rig
    from servopneu.identify.export import export_controller
    from servopneu.identify.logs.rigfile import parse_rig_dict
    from servopneu.plant import Bundle

    duration = 4.0 if quick else 16.0
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        for family, bundle in (("perondi_guenther", Bundle.paper()), ("iso6358", iso_valve_rig().truth)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                run = closed_loop(bundle, CascadeController(bundle), "paper-polynomial", duration,
                                  noise=SensorNoise.typical(bundle.rig.stroke), seed=0)
            measured = run[["y_meas", "p1_meas", "p2_meas"]].to_numpy().T
            reference = sample_reference(make_reference("paper-polynomial", bundle.rig.stroke), run["t"].to_numpy(),
                                         bundle.rig.stroke)
            folder = Path(tmp) / family
            export = export_controller(bundle, parse_rig_dict({"controller": {}}), folder)
            ns = step_ns(export.source_path, folder, measured, reference)
            counts = libm_counts(counting_build(export.source_path, folder), measured, reference)
            lines += [(f"export_step_ns_{family}", ns),
                      (f"export_step_period_fraction_{family}", ns * 1e-9 / export.period)]
            lines += [(f"export_{name}_per_step_{family}", float(counts[:, i].mean())) for i, name in enumerate(FUNCTIONS)]
            lines.append((f"export_libm_calls_max_{family}", float(counts.sum(axis=1).max())))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a 4 s run instead of 16 s")
    args = parser.parse_args(argv)
    for key, value in bench_export(args.quick):
        print(f"{key}: {value:.4g}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
