"""Figures of a friction identification (matplotlib, Agg backend, imported only when asked for)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from servopneu.plant.errors import InputError

from .result import FrictionFit


def write_plots(fit: FrictionFit, directory: Path) -> list[Path]:
    """Write ``friction_map.png`` (the friction-velocity points per segment and the fitted map),
    ``friction_presliding.png`` (measured friction against displacement in the slow windows: the
    presliding hysteresis), ``friction_dynamic.png`` (simulated vs measured position of the windows
    with the largest motion) into ``directory``; returns their paths.

    Raises
    ------
    InputError : ``directory`` exists and is not a directory.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise InputError(f"--plots {directory}: expected a directory, found a file")
    directory.mkdir(parents=True, exist_ok=True)
    out = []

    pts, curve = fit.curves["map_points"], fit.curves["map_fit"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for log, part in pts.groupby("log"):
        ax.plot(1e3 * part["v"], part["friction"], "o", ms=4, label=Path(str(log)).stem)
    ax.plot(1e3 * curve["v"], curve["friction"], "k-", lw=1, label="LuGre steady state (joint fit)")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("velocity [mm/s]")
    ax.set_ylabel("friction F_a [N]")
    ax.set_title("friction-velocity map (steady segments)")
    ax.grid(True, alpha=0.3)
    if len(pts["log"].unique()) <= 12:
        ax.legend(fontsize=6)
    out.append(_save(fig, directory / "friction_map.png"))

    dyn = fit.curves["dynamic"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    stick = dyn[dyn["kind"] == "stick"]
    groups = list(stick.groupby("window"))
    for n, (_, part) in enumerate(groups[:: max(1, len(groups) // 12)]):
        x = 1e3 * (part["y_measured"] - part["y_measured"].iloc[0])
        ax.plot(x, part["friction_measured"], ".", ms=1.5, color=f"C{n % 10}")
        ax.plot(1e3 * (part["y_simulated"] - part["y_measured"].iloc[0]), part["friction_simulated"], "-",
                lw=0.8, color=f"C{n % 10}")
    ax.set_xlabel("displacement in the window [mm]")
    ax.set_ylabel("friction F_a [N]")
    ax.set_title("presliding hysteresis: measured (dots) and simulated (lines), stick windows")
    ax.grid(True, alpha=0.3)
    out.append(_save(fig, directory / "friction_presliding.png"))

    fig, axes = plt.subplots(3, 2, figsize=(9, 7), sharex=False)
    spans = dyn.groupby("window")["y_measured"].agg(lambda y: float(np.ptp(y)))
    for ax, k in zip(axes.ravel(), spans.sort_values(ascending=False).index[:6]):
        part = dyn[dyn["window"] == k]
        ax.plot(part["t"], 1e3 * part["y_measured"], ".", ms=2, label="measured")
        ax.plot(part["t"], 1e3 * part["y_simulated"], "-", lw=1, label="simulated")
        ax.set_title(f"{Path(str(part['log'].iloc[0])).stem} ({part['kind'].iloc[0]})", fontsize=8)
        ax.set_ylabel("y [mm]", fontsize=8)
        ax.tick_params(labelsize=7)
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle("simulation-error windows: measured vs simulated position")
    out.append(_save(fig, directory / "friction_dynamic.png"))
    return out


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
