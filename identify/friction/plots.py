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
    with the largest motion) and, where sigma1 came from presliding ring-downs, ``friction_ringdown.png``
    into ``directory``; returns their paths.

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
    if "ringdown" in fit.curves:
        out.append(_ringdown_figure(fit, directory / "friction_ringdown.png"))
    return out


def _ringdown_figure(fit: FrictionFit, path: Path) -> Path:
    """Six presliding ring-downs from 10 ms before to 150 ms after their largest position change:
    measured, simulated with the ring-down's sigma0, sigma1 and with the joint fit's."""
    import matplotlib.pyplot as plt

    rd = fit.curves["ringdown"]
    record = fit.friction.fit.get("settings", {}).get("ringdown") or {}
    joint = (record.get("joint_sigma0"), record.get("joint_sigma1"))
    fig, axes = plt.subplots(3, 2, figsize=(9, 7))
    shown = []
    for _, part in rd.groupby("window"):
        t = part["t"].to_numpy()
        i = int(np.argmax(np.abs(np.diff(part["y_simulated"].to_numpy()))))
        if t[-1] - t[i] >= 0.1:       # room for the ring-down inside the window
            shown.append((part, i))
    for ax, (part, i) in zip(axes.ravel(), shown[:: max(1, len(shown) // 6)]):
        t, y = part["t"].to_numpy(), part["y_measured"].to_numpy()
        sel = (t >= t[i] - 0.01) & (t <= t[i] + 0.15)
        ax.plot(1e3 * (t[sel] - t[i]), 1e6 * (y[sel] - y[i]), ".", ms=2, label="measured")
        ax.plot(1e3 * (t[sel] - t[i]), 1e6 * (part["y_simulated"].to_numpy()[sel] - y[i]), "-", lw=1,
                label=f"sigma0 {fit.friction.sigma0:.4g} N/m, sigma1 {fit.friction.sigma1:.4g} N s/m (ring-down)")
        ax.plot(1e3 * (t[sel] - t[i]), 1e6 * (part["y_joint"].to_numpy()[sel] - y[i]), "--", lw=0.8,
                label=(f"sigma0 {joint[0]:.4g} N/m, sigma1 {joint[1]:.4g} N s/m (joint fit)" if None not in joint
                       else "joint fit"))
        ax.set_title(f"{Path(str(part['log'].iloc[0])).stem} at {t[i]:.2f} s", fontsize=8)
        ax.set_xlabel("t [ms]", fontsize=8)
        ax.set_ylabel("y [um]", fontsize=8)
        ax.tick_params(labelsize=7)
    axes.ravel()[0].legend(fontsize=6)
    fig.suptitle("presliding ring-downs: the bristle mode's damping is sigma1 + sigma2")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
