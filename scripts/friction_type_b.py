"""Measure the Type B (systematic) terms of ``identify friction``'s uncertainty policy on truths no test uses.

    nice python scripts/friction_type_b.py                 # 8 truths, seed 2026 (long: one fit each)
    nice python scripts/friction_type_b.py --truths 3      # fewer

Draws friction truths and moving masses at random within plausible ranges (seeded; every draw is printed,
and one equal to a truth of the tests or of ``scripts/friction_acceptance.py`` within 5 % in every
parameter is redrawn), simulates a quick data set of each on the paper's rig with that mass and the typical
sensors (:mod:`servopneu.datasets`: seven constant-velocity runs, 5-320 mm/s, and two presliding sines)
and identifies it with the Type B terms switched off (``calibration=0``, :data:`METHOD_UNCERTAINTY`,
:data:`WINDOW_VS_UNCERTAINTY` and :data:`RINGDOWN_UNCERTAINTY` zero), so that each stderr ``s`` is the
statistical one alone. For each parameter with relative error ``e`` the Type B term that makes the error
bars cover the errors is the root of the mean excess ``max(0, mean(e^2 - s^2))``; it prints that,
the RMS and largest |e| and the median ``s``, one ``name: value`` line each, over the fits where the term
applies (sigma0, sigma1: from the windows, bristles not stiff; vs: fitted by the windows' stick-slip;
ring-downs: where sigma1 came from them).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from types import MappingProxyType
from unittest import mock

import numpy as np

from servopneu.datasets import SensorModel, SyntheticRig, motion_runs, presliding_runs
from servopneu.identify.friction import identify_friction
from servopneu.identify.friction import uncertainty_policy as policy
from servopneu.plant import Bundle, LuGre, RigGeometry

#: truths the tests and the acceptance script use (a draw near one of them is redrawn)
USED_TRUTHS = (
    (15000.0, 120.0, 70.0, 25.0, 31.0, 0.015), (3000.0, 60.0, 120.0, 45.0, 52.0, 0.03),
    (8.0e4, 80.0, 110.0, 40.0, 48.0, 0.008), (4.0e4, 40.0, 90.0, 30.0, 40.0, 0.012),
    (1e5, 93.0, 116.8, 42.77, 50.05, 0.010), (6e3, 60.0, 35.0, 18.0, 26.0, 0.025),
    (9000.0, 60.0, 55.0, 21.0, 27.0, 0.012), (4e4, 50.0, 40.0, 20.0, 26.0, 0.01),
    (1.2e5, 150.0, 80.0, 35.0, 41.0, 0.006), (3e4, 70.0, 50.0, 25.0, 34.0, 0.008),
    (1.6e5, 240.0, 90.0, 30.0, 37.0, 0.012), (8000.0, 60.0, 40.0, 20.0, 26.0, 0.015),
    (6000.0, 50.0, 45.0, 25.0, 33.0, 0.015), (4500.0, 93.13, 89.86, 32.9, 38.5, 0.02),
)
SPEEDS = (0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32)


def draw_truth(rng: np.random.Generator) -> tuple[LuGre, float]:
    """One plausible truth and moving mass [kg]: sigma0 3e3-6e4 N/m (log-uniform), sigma1 0.2-1.0 of
    sqrt(sigma0 M), sigma2 40-140 N s/m, Fc 15-50 N, Fs 1.1-1.4 Fc, vs 6-30 mm/s (log-uniform), M 1.5-6 kg;
    passive, and not within 5 % of a used truth."""
    while True:
        mass = float(rng.uniform(1.5, 6.0))
        sigma0 = float(np.exp(rng.uniform(np.log(3e3), np.log(6e4))))
        sigma1 = float(rng.uniform(0.2, 1.0) * math.sqrt(sigma0 * mass))
        sigma2, fc = float(rng.uniform(40.0, 140.0)), float(rng.uniform(15.0, 50.0))
        fs = float(fc * rng.uniform(1.1, 1.4))
        vs = float(np.exp(rng.uniform(np.log(0.006), np.log(0.03))))
        truth = LuGre(sigma0, sigma1, sigma2, fc, fs, vs)
        values = np.array([sigma0, sigma1, sigma2, fc, fs, vs])
        near = any(np.all(np.abs(values / np.array(u) - 1) < 0.05) for u in USED_TRUTHS)
        if truth.is_passive() and not near:
            return truth, mass


def fit_one(truth: LuGre, mass: float, seed: int) -> dict[str, float | bool]:
    """Relative errors ``e_NAME`` and statistical stderr ``s_NAME`` of one fit (both relative to the truth,
    so that ``e^2 - s^2`` compares like with like), and where each parameter came from."""
    paper = Bundle.paper()
    geometry = RigGeometry(**{**paper.rig.to_dict(), "moving_mass": mass})
    rig = SyntheticRig("type-b", paper.replace(rig=geometry, friction=truth), SensorModel.typical(geometry.stroke),
                       controller_bundle=paper.replace(rig=geometry), description="Type B truth")
    runs = motion_runs(rig, SPEEDS, seed, cruise_time=2.0, hold=0.5, lead=0.3)
    runs += presliding_runs(rig, amplitudes=(0.01, 0.03), frequencies=(0.25,), seed=seed, cycles=1.5)
    frames = []
    for run in runs:
        frame = run.frame.copy()
        frame.attrs["source"] = run.name
        frames.append(frame)
    zero = MappingProxyType({"sigma0": 0.0, "sigma1": 0.0})
    with mock.patch.object(policy, "METHOD_UNCERTAINTY", zero), mock.patch.object(policy, "RINGDOWN_UNCERTAINTY", zero), \
            mock.patch.object(policy, "WINDOW_VS_UNCERTAINTY", 0.0):
        fit = identify_friction(frames, geometry, calibration=0.0)
    settings = fit.friction.fit["settings"]
    dt = float(np.median(np.diff(runs[0].frame["t"])))
    out: dict[str, float | bool] = {
        "ringdown": settings.get("ringdown") is not None,
        "stiff": truth.sigma2 / truth.sigma0 < policy.SIGMA1_SAMPLES * dt,
        "vs_from_windows": any(w.startswith("vs fitted to the stick-slip") for w in fit.warnings)}
    for n in fit.names:
        value, true = getattr(fit.friction, n), getattr(truth, n)
        out[f"e_{n}"] = value / true - 1
        out[f"s_{n}"] = fit.friction.stderr[n] / true
    return out


def summary(label: str, errors: list[float], stderrs: list[float]) -> None:
    """``name: value`` lines of one Type B term: the measured term, RMS and max |e|, median s, cases."""
    print(f"{label}_cases: {len(errors)}")
    if not errors:
        return
    e, s = np.array(errors), np.array(stderrs)
    print(f"{label}_type_b: {math.sqrt(max(0.0, float(np.mean(e ** 2 - s ** 2)))):.4f}")
    print(f"{label}_rms_error: {math.sqrt(float(np.mean(e ** 2))):.4f}")
    print(f"{label}_max_abs_error: {float(np.max(np.abs(e))):.4f}")
    print(f"{label}_median_stderr: {float(np.median(s)):.4f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--truths", type=int, default=8, help="how many truths (default 8)")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the truths' draw (default 2026)")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    rows = []
    for k in range(args.truths):
        truth, mass = draw_truth(rng)
        clock = time.perf_counter()
        row = fit_one(truth, mass, seed=args.seed + 100 + k)
        rows.append(row)
        errs = " ".join(f"{n} {100 * row['e_' + n]:+.1f}%/{100 * row['s_' + n]:.1f}%" for n in truth.names)
        print(f"truth {k}: M {mass:.2f} kg, {truth.sigma0:.4g} {truth.sigma1:.4g} {truth.sigma2:.4g} {truth.Fc:.4g} "
              f"{truth.Fs:.4g} {truth.vs:.4g}; stiff {row['stiff']}, ring-down {row['ringdown']}, vs from windows "
              f"{row['vs_from_windows']}; error/stderr {errs} ({time.perf_counter() - clock:.0f} s)", flush=True)
    windows = [r for r in rows if not r["stiff"] and not r["ringdown"]]
    for n in ("sigma0", "sigma1"):
        summary(f"method_{n}", [r[f"e_{n}"] for r in windows], [r[f"s_{n}"] for r in windows])
    vs_rows = [r for r in rows if r["vs_from_windows"]]
    summary("window_vs", [r["e_vs"] for r in vs_rows], [r["s_vs"] for r in vs_rows])
    rd = [r for r in rows if r["ringdown"]]
    summary("ringdown_sigma1", [r["e_sigma1"] for r in rd], [r["s_sigma1"] for r in rd])
    for n in ("sigma2", "Fc", "Fs", "vs"):
        summary(f"map_{n}", [r[f"e_{n}"] for r in rows], [r[f"s_{n}"] for r in rows])
    return 0


if __name__ == "__main__":
    sys.exit(main())
