"""The valve fit's record (the bundle's ``valve.fit``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from servopneu.plant.json_values import json_ready
from servopneu.plant.valve import PATHS

from ..metrics import fit_percent
from .paths import PATH_OF

if TYPE_CHECKING:  # pragma: no cover
    from .data import LogData, Settings
    from .families import FamilyFit

_PATH_KEY = MappingProxyType({PATHS[i]: key for key, i in PATH_OF.items()})


def path_fit_percent(points: pd.DataFrame) -> dict[str, float | None]:
    """Fit of the fitted map against the measured flow, per path.

    Parameters
    ----------
    points : the fitted points (q_measured, q_fit)

    Returns
    -------
    dict : path name -> 100 (1 - NRMSE) [%] (None for a path without variation)
    """
    out: dict[str, float | None] = {}
    for name, (chamber, sign) in _PATH_KEY.items():
        sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
        if len(sel) < 2 or np.ptp(sel["q_measured"].to_numpy()) == 0:
            out[name] = None
            continue
        out[name] = fit_percent(sel["q_measured"].to_numpy(), sel["q_fit"].to_numpy())
    return out


def _scaled_block(res: Any, prefix: str, scales: Mapping[str, tuple[str, float, str]]) -> tuple[dict, list, np.ndarray | None]:
    """Parameters (renamed ``prefix.name``, in physical units) and covariance block of one path's adapter result.

    scales : adapter name -> (record name, factor to the physical unit, unit)."""
    params, names = {}, []
    for p in res.parameters:
        new, factor, unit = scales.get(p.name, (p.name, 1.0, p.unit))
        params[f"{prefix}.{new}"] = {"value": p.value * factor,
                                     "stderr": None if p.stderr is None else p.stderr * factor, "unit": unit}
    cov = None
    if res.covariance is not None:
        f = np.array([scales.get(n, (n, 1.0, ""))[1] for n in res.names])
        cov = np.asarray(res.covariance) * np.outer(f, f)
        names = [f"{prefix}.{scales.get(n, (n, 1.0, ''))[0]}" for n in res.names]
    return params, names, cov


def family_statistics(fam: FamilyFit, points: pd.DataFrame) -> dict[str, Any]:
    """A family's statistics in the bundle's form.

    Parameters
    ----------
    fam : the family's fit; points : the fitted points

    Returns
    -------
    dict : points, residual_rms [1] (weighted), residual_unit, fit_percent (pooled, against the
    measured flow) [%], aic, bic
    """
    q = np.concatenate([fam.model.mass_flow(c, points.loc[points["chamber"] == c, "p"].to_numpy(),
                                            points.loc[points["chamber"] == c, "u"].to_numpy()) for c in (1, 2)])
    meas = np.concatenate([points.loc[points["chamber"] == c, "q_measured"].to_numpy() for c in (1, 2)])
    return {"points": int(fam.n), "residual_rms": math.sqrt(fam.rss / fam.n), "residual_unit": "1 (residual / sigma_q)",
            "fit_percent": fit_percent(meas, q), "aic": fam.aic, "bic": fam.bic}


def fit_record(fam: FamilyFit, families: Mapping[str, FamilyFit], logs: Sequence[LogData],
               info: Sequence[Mapping[str, Any]], segments: Sequence[Mapping[str, Any]], points: pd.DataFrame,
               settings: Settings, ps_source: str, separability: Mapping[str, Any], notes: Sequence[str]) -> dict[str, Any]:
    """The fit record of the valve section, in :class:`servopneu.plant.FitRecord`'s schema.

    settings holds the identification settings and what the fit found beyond parameters
    (differentiator, supply and its source, per-log clamp and noise, per-path details and fit %,
    model selection, separability, dead zones); parameters every path's, in physical units with
    stderr; covariance block-diagonal over the paths; statistics the chosen family's; families both.

    Parameters
    ----------
    fam : the chosen family; families : all fitted; logs : the extracted logs; info : per log path,
    sha256; segments : the steps; points : fitted points; settings : the settings;
    ps_source : where the supply came from; separability : per path; notes : warnings

    Returns
    -------
    dict : the validated record (``FitRecord.to_dict()``)
    """
    from servopneu.plant import FitRecord

    fits = path_fit_percent(points)
    r = settings.polytropic_exponent
    diff = logs[0].differentiator
    method = ("clamped-piston valve steps: q = V/(r R T) dp/dt (paper eq. 2 at y' = 0), dp/dt by a centred "
              f"Savitzky-Golay differentiator; {fam.family} map per path (chamber, sign of u): branch and openings "
              "jointly by weighted least squares (weights 1/sigma_q from the pressure noise, fitting adapter)")
    parameters: dict[str, Any] = {}
    cov_names: list[str] = []
    blocks: list[np.ndarray] = []
    path_info = {}
    for name in PATHS:
        res, det = fam.paths[name], fam.path_details[name]
        amps = det["amplitudes_V"]
        scales = {f"a_{i}": (f"opening_at_{u:g}V", 1.0, "1") for i, u in enumerate(amps)}
        if fam.family == "perondi-guenther":
            scales.update({f"c_{j}": (f"bernstein_{j}", det["coefficient_scale"], "kg/s")
                           for j in range(det["degree"] + 1)})
        else:
            scales.update({"C": ("C", det["C_scale"], "m^3/(s Pa)"), "b": ("b", 1.0, "1"), "m": ("m", 1.0, "1")})
        params, names, cov = _scaled_block(res, name, scales)
        parameters.update(params)
        if cov is not None:
            cov_names += names
            blocks.append(cov)
        path_info[name] = {**{k: v for k, v in det.items() if k not in ("coefficient_scale", "C_scale")},
                           "fit_percent_vs_measured": fits[name], "points": int(res.ndata),
                           "adapter_warnings": list(res.warnings)}
    covariance = None
    if blocks and len(blocks) == len(PATHS):
        n = sum(b.shape[0] for b in blocks)
        m = np.zeros((n, n))
        i = 0
        for b in blocks:
            m[i:i + b.shape[0], i:i + b.shape[0]] = b
            i += b.shape[0]
        covariance = {"parameters": cov_names, "matrix": m.tolist()}
    data = []
    log_info = []
    for log, entry in zip(logs, info):
        log_info.append({"path": entry["path"], "clamp_position_m": log.clamp["y_clamp"],
                         "position_noise_m": log.clamp["y_noise"], "chamber_volumes_m3": list(log.volumes),
                         "pressure_noise_Pa": log.pressure_noise, "supply_median_Pa": log.supply})
        if entry.get("sha256"):
            data.append({"path": entry["path"], "sha256": entry["sha256"],
                         "segments": [dict(s) for s in segments if s["log"] == entry["path"]]})
    stats = {name: family_statistics(f, points) for name, f in families.items()}
    details = {
        "identification": settings.to_dict(),
        "model_selection": "least BIC of both families" if len(families) > 1 else "given (--model)",
        "family": fam.family,
        "differentiator": diff.to_dict(),
        "polytropic_exponent": r if r is not None else "rig heat_capacity_ratio",
        "supply_pressure": {"value_Pa": fam.model.supply_pressure, "source": ps_source},
        "logs": log_info,
        "paths": path_info,
        "dead_zone_V": dict(fam.dead_zones),
        "separability": dict(separability),
    }
    if not data:  # frames given directly: no files to hash; keep the segments with the settings
        details["segments"] = [dict(s) for s in segments]
    record = FitRecord(method=method, settings=json_ready(details, "valve.fit.settings"),
                       parameters=json_ready(parameters, "valve.fit.parameters"),
                       covariance=json_ready(covariance, "valve.fit.covariance"),
                       statistics=json_ready(stats[fam.family], "valve.fit.statistics"),
                       data=tuple(json_ready(data, "valve.fit.data")), families=json_ready(stats, "valve.fit.families"),
                       warnings=tuple(notes))
    return record.to_dict()
