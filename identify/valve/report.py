"""The valve fit's record (the bundle's ``valve.fit``) and its one-screen summary."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import pandas as pd

from servopneu.plant.valve import PATHS

from ..metrics import fit_percent
from .paths import PATH_OF

if TYPE_CHECKING:  # pragma: no cover
    from .data import LogData, Settings
    from .families import FamilyFit
    from .pipeline import ValveFit

_PATH_KEY = {PATHS[i]: key for key, i in PATH_OF.items()}


def _clean(obj: Any) -> Any:
    """JSON-ready: numpy scalars to Python, non-finite floats to None, tuples to lists."""
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_clean(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def path_fit_percent(points: pd.DataFrame) -> dict[str, float | None]:
    """Fit [%] of the fitted map against the measured flow, per path."""
    out: dict[str, float | None] = {}
    for name, (chamber, sign) in _PATH_KEY.items():
        sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
        if len(sel) < 2 or np.ptp(sel["q_measured"].to_numpy()) == 0:
            out[name] = None
            continue
        out[name] = fit_percent(sel["q_measured"].to_numpy(), sel["q_fit"].to_numpy())
    return out


def fit_record(fam: "FamilyFit", families: Mapping[str, "FamilyFit"], logs: Sequence["LogData"],
               info: Sequence[Mapping[str, Any]], segments: Sequence[Mapping[str, Any]], points: pd.DataFrame,
               settings: "Settings", ps_source: str, separability: Mapping[str, Any], notes: Sequence[str]) -> dict[str, Any]:
    """The fit record of the valve section: method, chosen family and both families' statistics,
    per-path parameter records (adapter), differentiator, supply, separability, data used, settings."""
    fits = path_fit_percent(points)
    r = settings.polytropic_exponent
    diff = logs[0].differentiator
    method = ("clamped-piston valve steps: q = V/(r R T) dp/dt (paper eq. 2 at y' = 0), dp/dt by a centred "
              f"Savitzky-Golay differentiator; {fam.family} map per path (chamber, sign of u), weighted least "
              "squares (weights 1/sigma_q from the pressure noise)")
    paths = {}
    for name in PATHS:
        res = fam.paths[name]
        unit_note = "1 (residual / sigma_q)"
        paths[name] = res.to_record(method=f"{fam.family}, {name}: branch and openings jointly",
                                    residual_unit=unit_note, fit_percent=fits[name])
        paths[name]["model"] = fam.path_details[name]
    data = []
    for log, entry in zip(logs, info):
        data.append({"path": entry["path"], "sha256": entry["sha256"], "clamp_position_m": log.clamp["y_clamp"],
                     "position_noise_m": log.clamp["y_noise"], "chamber_volumes_m3": list(log.volumes),
                     "pressure_noise_Pa": log.pressure_noise, "supply_median_Pa": log.supply,
                     "segments": [dict(s) for s in segments if s["log"] == entry["path"]]})
    record = {
        "method": method,
        "family": fam.family,
        "selection": "least BIC of both families" if len(families) > 1 else "given (--model)",
        "families": {name: f.statistics() for name, f in families.items()},
        "paths": paths,
        "fit_percent_vs_measured": fits,
        "dead_zone_V": dict(fam.dead_zones),
        "differentiator": diff.to_dict(),
        "polytropic_exponent": r if r is not None else "rig heat_capacity_ratio",
        "supply_pressure": {"value_Pa": fam.model.supply_pressure, "source": ps_source},
        "separability": dict(separability),
        "data": data,
        "settings": settings.to_dict(),
        "warnings": list(notes),
    }
    return _clean(record)


def summary_text(fit: "ValveFit") -> str:
    """The one-screen summary: logs and steps, the chosen family and both criteria, per-path fit and
    dead zone, supply pressure, separability, warnings."""
    rec = fit.record
    used = sum(1 for s in fit.segments if s["used"])
    lines = [f"valve map from {len(fit.logs)} clamped-piston log(s): {used} of {len(fit.segments)} steps used, "
             f"{len(fit.points)} flow points"]
    for d in rec["data"]:
        lines.append(f"  {d['path']}: clamp at {d['clamp_position_m'] * 1e3:.1f} mm, pressure noise "
                     f"{d['pressure_noise_Pa']['p1']:.0f}/{d['pressure_noise_Pa']['p2']:.0f} Pa")
    diff = rec["differentiator"]
    lines.append(f"  dp/dt: Savitzky-Golay, window {diff['window_samples']} samples ({diff['window_s'] * 1e3:.3g} ms), "
                 f"order {diff['polyorder']}, no lag, noise gain {diff['noise_gain_per_s']:.4g} /s")
    lines.append(f"  supply pressure {rec['supply_pressure']['value_Pa'] / 1e5:.4f} bar ({rec['supply_pressure']['source']})")
    lines.append("family            AIC           BIC       params")
    for name, st in rec["families"].items():
        mark = "  <- chosen" if name == fit.family else ""
        lines.append(f"  {name:<16}{st['aic']:>12.1f}  {st['bic']:>12.1f}  {st['parameters']:>5}{mark}")
    lines.append("path                    fit %   dead zone [V]  rank-1 %   model")
    for name in PATHS:
        sep = fit.separability.get(name, {}).get("share_percent")
        det = rec["paths"][name]["model"]
        if fit.family == "perondi-guenther":
            what = f"P of degree {det['degree']}"
        else:
            what = f"C = {det['C']:.3e} m^3/(s Pa), b = {det['b']:.3f}"
        fp = rec["fit_percent_vs_measured"][name]
        lines.append(f"  {name:<21}{'-' if fp is None else f'{fp:6.2f}':>7}   {rec['dead_zone_V'][name]:>10.3f}  "
                     f"{'-' if sep is None else f'{sep:8.3f}':>8}   {what}")
    op = fit.model.opening
    lines.append(f"opening knots [V]: {', '.join(f'{u:g}' for u in op.u)}")
    for w in fit.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
