"""The result of a friction identification: :class:`FrictionFit`."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant import LuGre, RigGeometry

from .segments import Segment
from .static import UNITS

NAMES = ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs")
_SHOW = {"sigma0": ("N/m", 1.0), "sigma1": ("N s/m", 1.0), "sigma2": ("N s/m", 1.0), "Fc": ("N", 1.0),
         "Fs": ("N", 1.0), "vs": ("mm/s", 1e3)}


@dataclass(frozen=True, eq=False)
class FrictionFit:
    """Identified LuGre friction with its uncertainty and the data behind it.

    Attributes
    ----------
    friction : LuGre
        The LuGre parameters (``stderr`` by name; ``fit`` the bundle's fit record).
    names : tuple of str
        Parameter order of ``covariance`` (sigma0, sigma1, sigma2, Fc, Fs, vs).
    covariance : numpy.ndarray
        (6, 6) cluster-robust covariance [SI units of the names].
    segments : tuple of Segment
        Per log, what each stretch is and whether/why it was used.
    windows : tuple of dict
        The simulation-error windows (log, kind, t0, t1).
    warnings : tuple of str
        Identifiability, passivity, fit problems (one line each).
    curves : dict of pandas.DataFrame
        ``map_points`` (log, t0, t1, v [m/s], friction [N], samples), ``map_fit`` (v, friction of the
        fitted map and of the dynamic fit), ``dynamic`` (log, window, kind, t [s], y_measured,
        y_simulated [m], start-state nuisances removed, friction_measured, friction_simulated [N]), and
        where sigma1 came from presliding ring-downs ``ringdown`` (log, window, t [s], y_measured,
        y_simulated, y_joint [m]: with the ring-down's sigma1 and with the joint fit's).
    static : dict
        The map-only estimates (``{"both": {...}}``, or per direction ``positive``/``negative`` with
        ``asymmetric``), values and stderr.
    rig : RigGeometry
        The rig geometry the logs were read with.
    logs : tuple of dict
        The logs used (``path``, ``sha256`` where read from a file).
    offsets : dict
        Per log with steady motion in both directions, the force offset removed (``N``, its
        ``stderr_N``, and ``Pa`` = N / A, the implied p1 - p2 sensor offset); empty with ``asymmetric``,
        whose per-direction maps cannot tell an offset from an asymmetry.
    """

    friction: LuGre
    names: tuple[str, ...]
    covariance: np.ndarray
    segments: tuple[Segment, ...]
    windows: tuple[Mapping[str, Any], ...]
    warnings: tuple[str, ...]
    curves: Mapping[str, pd.DataFrame]
    static: Mapping[str, Mapping[str, Any]]
    rig: RigGeometry
    logs: tuple[Mapping[str, Any], ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    offsets: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def correlation(self) -> np.ndarray:
        """Correlation matrix of the parameters.

        Returns
        -------
        numpy.ndarray
            (6, 6) in ``names`` order; NaN where a parameter has zero variance.
        """
        sd = np.sqrt(np.diag(self.covariance))
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.covariance / np.outer(sd, sd)

    @property
    def stderr(self) -> dict[str, float]:
        return dict(self.friction.stderr)

    def summary(self) -> str:
        """A few lines for the terminal.

        Returns
        -------
        str
            The parameters with stderr, the strongest correlations, the segments and windows used,
            the warnings.
        """
        lines = ["LuGre friction (paper eqs 7-9), value +- stderr (cluster-robust):"]
        for name in NAMES:
            unit, k = _SHOW[name]
            value = getattr(self.friction, name) * k
            se = self.friction.stderr.get(name, math.nan) * k
            rel = f"({100 * se / value:.2g} %)" if value else ""
            lines.append(f"  {name:<7} {value:12.5g} +- {se:<10.3g} {unit:<6} {rel}")
        corr = self.correlation()
        pairs = sorted(((abs(corr[i, j]), i, j) for i in range(6) for j in range(i + 1, 6)
                        if np.isfinite(corr[i, j])), reverse=True)[:3]
        if pairs:
            lines.append("  strongest correlations: " + ", ".join(
                f"{self.names[i]}-{self.names[j]} {corr[i, j]:+.2f}" for _, i, j in pairs))
        used = [s for s in self.segments if s.used]
        kinds: dict[str, int] = {}
        for s in self.segments:
            kinds[s.kind] = kinds.get(s.kind, 0) + 1
        lines.append(f"  segments: {len(used)} steady used for the map; "
                     + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())))
        wk: dict[str, int] = {}
        for w in self.windows:
            wk[w["kind"]] = wk.get(w["kind"], 0) + 1
        lines.append(f"  simulation windows: {len(self.windows)} (" + ", ".join(f"{n} {k}" for k, n in sorted(wk.items()))
                     + f") from {len({w['log'] for w in self.windows})} logs")
        for direction in ("positive", "negative"):
            if direction in self.static:
                d = self.static[direction]
                lines.append(f"  map, {direction} direction only: Fc {d['Fc']['value']:.5g} N, Fs {d['Fs']['value']:.5g} N, "
                             f"vs {1e3 * d['vs']['value']:.4g} mm/s, sigma2 {d['sigma2']['value']:.5g} N s/m "
                             f"({d['points']} points)")
        if self.offsets:
            worst = max(self.offsets.values(), key=lambda o: abs(o["N"]))
            lines.append(f"  force offsets (pressure sensors) in {len(self.offsets)} logs, removed: largest "
                         f"{worst['N']:+.3g} N ({worst['Pa']:+.4g} Pa)")
        lines.append(f"  passive (sigma2 > sigma1 (Fs - Fc)/Fc): {'yes' if self.friction.is_passive() else 'NO'}")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)

    def to_pandas(self) -> pd.DataFrame:
        """The six LuGre parameters (index: name, paper eqs 7-9).

        Returns
        -------
        pandas.DataFrame
            value, stderr (cluster-robust; NaN where not estimated), unit (SI).
        """
        return pd.DataFrame([{"parameter": n, "value": float(getattr(self.friction, n)),
                              "stderr": float(self.friction.stderr.get(n, math.nan)), "unit": UNITS[n]}
                             for n in NAMES]).set_index("parameter")

    def to_dict(self) -> dict[str, Any]:
        """The fit as JSON values.

        Returns
        -------
        dict
            ``friction`` (the bundle's friction section, its fit record included), ``covariance``
            ({parameters, matrix}), ``static`` (the map-only estimates), ``offsets``, ``windows``,
            ``logs`` ({path, sha256}), ``warnings``.
        """
        from servopneu.plant.json_values import json_ready

        return json_ready({"friction": self.friction.to_dict(),
                           "covariance": {"parameters": list(self.names), "matrix": np.asarray(self.covariance)},
                           "static": dict(self.static), "offsets": dict(self.offsets),
                           "windows": [dict(w) for w in self.windows], "logs": [dict(e) for e in self.logs],
                           "warnings": list(self.warnings)}, "friction_fit")

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the friction section into the bundle at ``path`` (:func:`write_friction`).

        Parameters
        ----------
        path : the bundle file

        Returns
        -------
        Path : the bundle written
        """
        return write_friction(self, path)


def write_friction(fit: FrictionFit, path: str | os.PathLike[str]) -> Path:
    """Write the fit's friction section (and its rig) into the bundle at ``path``: created, or only the
    friction section replaced, atomically and under the bundle's lock
    (:func:`~servopneu.plant.bundle_section.write_bundle_section`); the logs read from files are its
    provenance.

    Parameters
    ----------
    fit : the result of :func:`~servopneu.identify.friction.identify_friction`
    path : the bundle file

    Returns
    -------
    Path : the bundle written

    Raises
    ------
    BundleError
        An existing bundle that cannot be read, or whose rig disagrees with the fit's.
    """
    from servopneu.plant import write_bundle_section

    from ..logs.provenance import file_provenance

    logs = file_provenance(fit.logs)
    return Path(write_bundle_section(path, "friction", fit.friction, rig=fit.rig, logs=logs,
                                     source="identify friction"))


def units_of(names: tuple[str, ...]) -> dict[str, str]:
    return {n: UNITS[n] for n in names}
