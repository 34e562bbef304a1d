"""Figures of a valve fit (``--plots DIR``): q against p per path with the fitted branches, the
opening functions with their dead zones, residuals against p and u. matplotlib (Agg), imported
only here."""

from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from servopneu.plant.valve import PATHS

from .paths import PATH_OF

if TYPE_CHECKING:  # pragma: no cover
    from .pipeline import ValveFit

_KEY = MappingProxyType({PATHS[i]: key for key, i in PATH_OF.items()})


def write_plots(fit: ValveFit, directory: str | os.PathLike[str]) -> list[Path]:
    """Write the figures of a valve fit: flow.png (q against p per path, measured and fitted),
    opening.png (the opening functions and dead zones), residuals.png (against p and u).

    Parameters
    ----------
    fit : the result of :func:`identify_valve`; directory : where (created)

    Returns
    -------
    list of Path : the files written
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    pts = fit.points
    model = fit.model
    pa, ps = model.atmospheric_pressure, model.supply_pressure
    grid = np.linspace(pa, ps, 300)
    written = []

    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    for ax, name in zip(axes.ravel(), PATHS):
        chamber, sign = _KEY[name]
        sel = pts[(pts["chamber"] == chamber) & (pts["sign"] == sign)]
        for u in sorted(sel["u"].abs().unique()):
            s = sel[np.isclose(sel["u"].abs(), u)]
            dots = ax.plot(s["p"] / 1e5, s["q_measured"] * 1e3, ".", ms=2, alpha=0.4)
            ax.plot(grid / 1e5, model.mass_flow(chamber, grid, sign * u) * 1e3, "-", color=dots[0].get_color(),
                    label=f"u = {sign * u:+.2f} V")
        ax.set_title(f"{name} (chamber {chamber}, u {'>' if sign > 0 else '<'} 0)")
        ax.set_ylabel("q into chamber [g/s]")
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("chamber pressure [bar abs]")
    fig.suptitle(f"measured flow (dots) and the fitted {fit.family} map (lines)")
    fig.tight_layout()
    written.append(_save(fig, out / "flow.png", plt))

    fig, ax = plt.subplots(figsize=(8, 5))
    u = np.linspace(*model.command_range, 801)
    op = model.opening
    for chamber, colour, style in ((1, "C0", "-"), (2, "C1", "--")):
        ax.plot(u, op(chamber, u), style, color=colour, label=f"chamber {chamber}")
        ax.plot(op.u, op.chamber_1 if chamber == 1 else op.chamber_2, "o", color=colour, ms=4)
    for name, dz in fit.dead_zones.items():
        sign = _KEY[name][1]
        ax.axvline(sign * dz, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("command u [V]")
    ax.set_ylabel("normalised opening a(u) [-]")
    ax.set_title("opening functions, knots as dots (dotted: dead zones " +
                 ", ".join(f"{v:.3f}" for v in fit.dead_zones.values()) + " V)")
    ax.legend()
    fig.tight_layout()
    written.append(_save(fig, out / "opening.png", plt))

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    res = (pts["q_measured"] - pts["q_fit"]) * 1e3
    for chamber in (1, 2):
        m = pts["chamber"] == chamber
        axes[0].plot(pts.loc[m, "p"] / 1e5, res[m], ".", ms=2, alpha=0.4, label=f"chamber {chamber}")
        axes[1].plot(pts.loc[m, "u"], res[m], ".", ms=2, alpha=0.4, label=f"chamber {chamber}")
    axes[0].set_xlabel("chamber pressure [bar abs]")
    axes[1].set_xlabel("command u [V]")
    axes[0].set_ylabel("measured - fitted q [g/s]")
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.6)
        ax.legend()
    fig.tight_layout()
    written.append(_save(fig, out / "residuals.png", plt))
    return written


def _save(fig, path: Path, plt) -> Path:  # type: ignore[no-untyped-def]
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
