"""The paper's Experimental Results re-run in simulation (Figs 4-11).

Plant and controller are ``Bundle.paper()``; the controller runs the paper's gains (KD = 40,
lambda = 20, Kp = 150, K = 2.22e-6, kv = 1000 s/m, 5 ms velocity filter) at 1 kHz and sees the rig
through ``SensorNoise.typical()`` (seeded). Four runs: the polynomial of eqs 55-56 (normalised,
docs/explanation/pitfalls.md#in-the-paper) and the sine 0.5 + 0.45 sin(2t) m, each with and without friction compensation.

    python scripts/paper_experiment.py                       # 16 s runs into paper-figures/
    python scripts/paper_experiment.py --out /tmp/figs --duration 8 --seed 3
    python scripts/paper_experiment.py --no-noise            # perfect sensors

Figures (PNG, into --out):
  fig04_polynomial_compensated.png    y, y_d and error with friction compensation
  fig05_polynomial_uncompensated.png  the same without compensation
  fig06_polynomial_errors.png         both tracking errors
  fig07_polynomial_control.png        control signal u with compensation
  fig08_sine_compensated.png ... fig11_sine_control.png   the same for the sine
and metrics.csv with the table printed at the end: RMS and maximum error over the evaluation window
(polynomial: its last full 8 s cycle, or after the first 2 s if shorter; sine: after the first 2 s)
and the mean error over the last complete holds at 0.95 m and 0.05 m (polynomial only).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from servopneu.controller import CascadeController, SensorNoise, closed_loop, tracking_error
from servopneu.identify.metrics import tracking_errors
from servopneu.plant import Bundle

PERIOD = 8.0            # s, polynomial cycle (eq. 56)
SETTLE = 2.0            # s, start-up excluded from the sine's (and a short polynomial's) statistics

FIGURES = {
    ("paper-polynomial", "compensated"): "fig04_polynomial_compensated.png",
    ("paper-polynomial", "uncompensated"): "fig05_polynomial_uncompensated.png",
    ("paper-polynomial", "errors"): "fig06_polynomial_errors.png",
    ("paper-polynomial", "control"): "fig07_polynomial_control.png",
    ("paper-sine", "compensated"): "fig08_sine_compensated.png",
    ("paper-sine", "uncompensated"): "fig09_sine_uncompensated.png",
    ("paper-sine", "errors"): "fig10_sine_errors.png",
    ("paper-sine", "control"): "fig11_sine_control.png",
}
TITLES = {"paper-polynomial": "Polynomial", "paper-sine": "Sinusoidal"}


@dataclass(frozen=True)
class Metrics:
    reference: str
    compensation: bool
    window: tuple[float, float]
    rms_mm: float
    max_mm: float
    hold_high_mm: float      # mean error holding at 0.95 m (nan where there is no such hold)
    hold_low_mm: float       # mean error holding at 0.05 m


def evaluation_window(reference: str, duration: float) -> tuple[float, float]:
    """[t0, t1) of the RMS/max statistics [s]."""
    if reference == "paper-polynomial" and duration >= 2 * PERIOD - 1e-9:
        k = math.floor(duration / PERIOD + 1e-9)
        return ((k - 1) * PERIOD, k * PERIOD)
    return (min(SETTLE, 0.5 * duration), duration)


def last_hold(duration: float, start: float) -> tuple[float, float] | None:
    """The last complete polynomial hold [k 8 + start, k 8 + start + 2) s inside the run, if any."""
    k = math.floor((duration - start - 2.0) / PERIOD + 1e-9)
    if k < 0:
        return None
    t0 = k * PERIOD + start
    return (t0, t0 + 2.0)


def _mean_mm(t: np.ndarray, e: np.ndarray, span: tuple[float, float] | None) -> float:
    if span is None:
        return math.nan
    sel = (t >= span[0] - 1e-9) & (t < span[1] - 1e-9)
    return float(np.mean(e[sel]) * 1e3) if sel.any() else math.nan


def metrics(frame, reference: str, compensation: bool, duration: float) -> Metrics:
    t = frame["t"].to_numpy()
    e = tracking_error(frame)
    w = evaluation_window(reference, duration)
    te = tracking_errors(t, frame["y"].to_numpy(), frame["y_ref"].to_numpy(), window=w)   # over [w0, w1)
    if reference == "paper-polynomial":
        high, low = last_hold(duration, 2.0), last_hold(duration, 6.0)
    else:
        high = low = None
    return Metrics(reference, compensation, w, te.rms * 1e3, te.max_abs * 1e3, _mean_mm(t, e, high),
                   _mean_mm(t, e, low))


def run(duration: float, seed: int, noisy: bool, bundle: Bundle | None = None):
    """The four closed loops: {(reference, compensation): DataFrame}."""
    bundle = bundle or Bundle.paper()
    noise = SensorNoise.typical(bundle.rig.stroke) if noisy else None
    out = {}
    for ref in ("paper-polynomial", "paper-sine"):
        for comp in (True, False):
            c = CascadeController(bundle, friction_compensation=comp)
            # the paper's gains break the sufficient condition (47) at these speeds; it is reported once below
            out[ref, comp] = closed_loop(bundle, c, ref, duration, noise=noise, seed=seed, check_stability=False)
    return bundle, out


def _tracking_figure(plt, frame, title: str, path: Path) -> None:
    t = frame["t"].to_numpy()
    fig, (ax_y, ax_e) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    ax_y.plot(t, frame["y_ref"], "k--", lw=1.0, label=r"$y_d$")
    ax_y.plot(t, frame["y"], "tab:blue", lw=1.0, label=r"$y$")
    ax_y.set_ylabel("position [m]")
    ax_y.set_ylim(-0.02, 1.02)
    ax_y.legend(loc="upper right")
    ax_y.grid(alpha=0.3)
    ax_y.set_title(title)
    ax_e.plot(t, tracking_error(frame) * 1e3, "tab:red", lw=0.8, label=r"$\tilde y = y - y_d$")
    ax_e.set_ylabel("error [mm]")
    ax_e.set_xlabel("t [s]")
    ax_e.legend(loc="upper right")
    ax_e.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _errors_figure(plt, comp, no_comp, title: str, path: Path) -> None:
    t = comp["t"].to_numpy()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, tracking_error(no_comp) * 1e3, "tab:orange", lw=0.9, label="without compensation")
    ax.plot(t, tracking_error(comp) * 1e3, "tab:blue", lw=0.9, label="with compensation")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tilde y$ [mm]")
    ax.set_title(title)
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _control_figure(plt, frame, title: str, path: Path) -> None:
    t = frame["t"].to_numpy()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, frame["u"], "tab:green", lw=0.8)
    ax.axhspan(-0.2, 0.2, color="0.85", label="valve dead zone (4 %)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("u [V]")
    ax.set_ylim(-5.3, 5.3)
    ax.set_title(title)
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save_figures(frames, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ref in ("paper-polynomial", "paper-sine"):
        name = TITLES[ref]
        comp, no_comp = frames[ref, True], frames[ref, False]
        p = out / FIGURES[ref, "compensated"]
        _tracking_figure(plt, comp, rf"{name}: $y$, $y_d$ and $\tilde y$ with friction compensation", p)
        paths.append(p)
        p = out / FIGURES[ref, "uncompensated"]
        _tracking_figure(plt, no_comp, rf"{name}: $y$, $y_d$ and $\tilde y$ without friction compensation", p)
        paths.append(p)
        p = out / FIGURES[ref, "errors"]
        _errors_figure(plt, comp, no_comp, f"{name} tracking position error for both cases", p)
        paths.append(p)
        p = out / FIGURES[ref, "control"]
        _control_figure(plt, comp, f"{name}: control signal u (with friction compensation)", p)
        paths.append(p)
    return paths


def format_table(rows: Sequence[Metrics]) -> str:
    def num(x: float) -> str:
        return "     -" if math.isnan(x) else f"{x:7.2f}"

    lines = [f"{'reference':<18}{'compensation':<14}{'window [s]':<14}{'RMS [mm]':>9}{'max [mm]':>10}"
             f"{'hold 0.95 m':>13}{'hold 0.05 m':>13}"]
    for m in rows:
        lines.append(f"{m.reference:<18}{'yes' if m.compensation else 'no':<14}"
                     f"{f'{m.window[0]:g}-{m.window[1]:g}':<14}{num(m.rms_mm):>9}{num(m.max_mm):>10}"
                     f"{num(m.hold_high_mm):>13}{num(m.hold_low_mm):>13}")
    return "\n".join(lines)


def write_metrics(rows: Sequence[Metrics], path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["reference", "friction_compensation", "window_start_s", "window_end_s", "rms_mm", "max_mm",
                    "hold_high_mean_mm", "hold_low_mean_mm"])
        for m in rows:
            w.writerow([m.reference, m.compensation, m.window[0], m.window[1], f"{m.rms_mm:.6g}",
                        f"{m.max_mm:.6g}", f"{m.hold_high_mm:.6g}", f"{m.hold_low_mm:.6g}"])


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("paper-figures"), help="output folder (default paper-figures/)")
    p.add_argument("--duration", type=float, default=16.0, help="length of each run [s] (default 16)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    p.add_argument("--no-noise", action="store_true", help="perfect sensors instead of SensorNoise.typical()")
    args = p.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration >= 0.1):
        p.error(f"--duration: expected at least 0.1 s, found {args.duration}")
    return args


def main(argv: Sequence[str] | None = None) -> dict:
    """Run, plot, print the table; returns {"figures": [...], "metrics": [Metrics, ...], "frames": {...}}."""
    args = parse_args(argv)
    bundle, frames = run(args.duration, args.seed, not args.no_noise)
    rows = [metrics(frames[ref, comp], ref, comp, args.duration)
            for ref in ("paper-polynomial", "paper-sine") for comp in (True, False)]
    figures = save_figures(frames, args.out)
    write_metrics(rows, args.out / "metrics.csv")
    c = CascadeController(bundle)
    v_max = float(np.max(np.abs(frames["paper-polynomial", True]["v_ref"])))
    rep = c.stability(v_max)
    print(f"servopneu: paper's Experimental Results in simulation, {args.duration:g} s per run, "
          f"{'no noise' if args.no_noise else f'SensorNoise.typical(), seed {args.seed}'}")
    print(format_table(rows))
    print(f"stability (46)-(48) at the polynomial's |v| = {v_max:.3g} m/s: "
          f"(46) {'ok' if rep.condition_46 else 'fails'}, (47) {'ok' if rep.condition_47 else 'fails'} "
          f"(needs KD > {rep.KD_required:.4g}, KD = {c.KD:g}), (48) {'ok' if rep.condition_48 else 'fails'}")
    print(f"figures: {args.out}/ ({len(figures)} PNG) and metrics.csv")
    return {"figures": figures, "metrics": rows, "frames": frames}


if __name__ == "__main__":
    main(sys.argv[1:])
