"""What ``identify friction`` says about its result: the parameters the logs leave poorly determined and
the experiment that fixes each, large force offsets, and the passivity condition (docs/explanation/models.md#lugre-friction-eqs-79)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from servopneu.plant import LuGre

from .dynamic import Window
from .result import NAMES
from .segments import Segment
from .static import StaticFit

#: below sigma2/sigma0 of this many samples sigma1 is declared not identifiable (identifiability)
SIGMA1_SAMPLES = 3.0
#: a per-log force offset beyond this fraction of Fc is reported as a warning (offset_warnings)
OFFSET_WARNING = 0.01

def identifiability(lugre: LuGre, stderr: dict[str, float], cov: np.ndarray, static: StaticFit,
                     windows: Sequence[Window], segments: Sequence[Segment], ringdown: bool = False) -> list[str]:
    """Honest statements where the data leave a parameter poorly determined, and the experiment that fixes it."""
    out = []
    fix = {"sigma0": "presliding runs (slow sub-Fs force swings) or motion runs that reverse and stop",
           "sigma1": "presliding runs with some piston oscillation, or more reversals",
           "sigma2": "constant-velocity runs at higher speeds",
           "Fc": "constant-velocity runs at several speeds above a few vs",
           "Fs": "constant-velocity runs below vs, or runs that stick",
           "vs": "constant-velocity runs from vs/2 to a few vs"}
    for name in NAMES:
        value = getattr(lugre, name)
        if value > 0 and stderr[name] > 0.3 * value:
            out.append(f"{name} is poorly identifiable from these logs (stderr {100 * stderr[name] / value:.0f} % of "
                       f"its value); add {fix[name]}")
    sd = np.sqrt(np.diag(cov))
    i, j = NAMES.index("Fs"), NAMES.index("vs")
    if sd[i] > 0 and sd[j] > 0:
        rho = cov[i, j] / (sd[i] * sd[j])
        if abs(rho) > 0.9:
            out.append(f"Fs and vs are strongly correlated ({rho:+.2f}): the Stribeck bump is seen only below "
                       f"~2 vs; add {fix['vs']}")
    dt = windows[0].dt if windows else 1e-3
    if lugre.sigma2 / lugre.sigma0 < SIGMA1_SAMPLES * dt and not ringdown:
        # sigma1 damps the bristle mode within ~ (sigma1 + sigma2)/sigma0; when even sigma2/sigma0 is a
        # few samples, sigma1 moves a stick's position by ~1 um, far below the position noise, and only
        # the slips' break-away timing carries it (stage 3)
        out.append(f"sigma1 is poorly determined at this sample rate: the bristles are stiff (sigma2/sigma0 = "
                   f"{1e3 * lugre.sigma2 / lugre.sigma0:.2g} ms < {SIGMA1_SAMPLES:g} samples of {1e3 * dt:g} ms), so "
                   f"only the break-away timing of stick-slip carries it and its stderr is set to its value; log at "
                   f"a higher rate (>= 5 kHz) or record presliding position steps (identify plan's presliding-steps runs), "
                   f"whose ring-down gives sigma1")
    if not any(w.kind in ("stick", "reversal") for w in windows):
        out.append("no stick or reversal window: sigma0 rests on slow slips only; add presliding runs")
    return out


def offset_warnings(offsets: Mapping[str, Mapping[str, float]], lugre: LuGre) -> list[str]:
    """One line when the force offsets found are large: beyond OFFSET_WARNING of Fc (a third of
    the issue's Fc tolerance) they would have biased the map had they not been estimated."""
    big = {log: o for log, o in offsets.items() if abs(o["N"]) > OFFSET_WARNING * lugre.Fc}
    if not big:
        return []
    worst = max(big, key=lambda log: abs(big[log]["N"]))
    o = big[worst]
    return [f"force offsets above {100 * OFFSET_WARNING:g} % of Fc in {len(big)} of {len(offsets)} logs (largest "
            f"{o['N']:+.3g} +- {o['stderr_N']:.2g} N, {o['Pa']:+.4g} Pa of p1 - p2, in {worst}): the pressure "
            f"sensors are offset or drift; removed assuming symmetric friction; zero both sensors at one common "
            f"pressure before logging"]


def passivity_warning(lugre: LuGre) -> str | None:
    """One line if the parameters violate the passivity condition sigma2 > sigma1 (Fs - Fc)/Fc
    (docs/explanation/models.md#lugre-friction-eqs-79; Astrom & Canudas de Wit 2008), else None."""
    if lugre.is_passive():
        return None
    return (f"not passive: sigma2 = {lugre.sigma2:.4g} N s/m, expected > sigma1 (Fs - Fc)/Fc = "
            f"{lugre.sigma1 * (lugre.Fs - lugre.Fc) / lugre.Fc:.4g} N s/m (Astrom & Canudas de Wit 2008); "
            f"a controller using this model may inject energy at low speed")
