"""How much of the (p, u) -> q data a product map a(u) B(p) explains (docs/explanation/pitfalls.md#in-the-literature: "measure how well
a rank-1 map explains the data, e.g. singular values of the binned (p, u) -> q table").

Per path the flow is binned on a pressure grid, one row per command amplitude; only pressure
bins that every amplitude covers enter (an SVD needs a full table). What a rank-1 map explains
is stated like a fit %: 100 (1 - ||T - T1|| / ||T||), T1 the best rank-1 table (Frobenius
norms; sqrt of the energy outside the first singular value). A product map that misses 3 % of
the table costs about 3 % of fit, the most the valve map may lose (the acceptance target: fit >= 97 %), so the
default threshold is 97 % (the differentiator's bias near a branch's end, larger in fast steps,
already costs separable truths up to 2 %); noise alone leaves a residual of about the cell means' noise, so the product
form is called doubtful only when the share is below the threshold AND the rank-1 residual
exceeds 3 times that noise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .paths import PathData


def rank_one_share(data: PathData, bins: int = 20) -> dict[str, Any]:
    """Rank-1 share [%] of one path's binned flow table.

    Parameters
    ----------
    data : the path's points; bins : pressure bins over [p_atm, ps]

    Returns
    -------
    dict : share_percent (None if fewer than 2 amplitudes or 2 common bins), singular_values [kg/s],
    residual_rms [kg/s], noise_rms [kg/s] (of the cell means), amplitudes, bins_used
    """
    edges = np.linspace(0.0, 1.0, bins + 1)
    x = data.x
    G = data.amplitudes.size
    table = np.full((G, bins), np.nan)
    noise = np.full((G, bins), np.nan)
    col = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    for g in range(G):
        for b in range(bins):
            m = (data.group == g) & (col == b)
            if m.sum() >= 2:
                table[g, b] = float(np.mean(data.signed_q[m]))
                noise[g, b] = float(np.mean(data.sigma[m]) / np.sqrt(m.sum()))
    full = np.all(np.isfinite(table), axis=0)
    out: dict[str, Any] = {"amplitudes_V": [float(a) for a in data.amplitudes], "bins_used": int(full.sum()),
                           "share_percent": None, "singular_values": [], "residual_rms": None, "noise_rms": None}
    if G < 2 or full.sum() < 2:
        return out
    T = table[:, full]
    s = np.linalg.svd(T, compute_uv=False)
    energy = float(np.sum(s**2))
    out["share_percent"] = 100.0 * (1.0 - float(np.sqrt(np.sum(s[1:] ** 2) / energy))) if energy > 0 else 100.0
    out["singular_values"] = [float(v) for v in s]
    out["residual_rms"] = float(np.sqrt(np.sum(s[1:] ** 2) / T.size))
    out["noise_rms"] = float(np.sqrt(np.mean(noise[:, full] ** 2)))
    return out


def doubtful(result: dict[str, Any], threshold: float) -> bool:
    """Whether the product form is doubtful for one path.

    Parameters
    ----------
    result : :func:`rank_one_share`'s result; threshold : [%]

    Returns
    -------
    bool : True when the rank-1 share is below ``threshold`` and its residual beyond 3x the noise
    """
    share = result.get("share_percent")
    if share is None:
        return False
    return share < threshold and result["residual_rms"] > 3.0 * result["noise_rms"]
