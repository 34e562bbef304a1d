"""``identify_valve``: clamped-piston logs -> the fitted valve map, with its records and segments.

Both families (Perondi-Guenther, ISO 6358) are fitted to the same points; ``model="auto"`` keeps
the one of lower BIC and records both families' AIC/BIC. The rig comes from the rig file, the logs and
the target bundle (:func:`~servopneu.identify.logs.rig_resolution.resolve_rig`). The supply pressure of the
map is the logged one (median over the used steps) where ps is logged, the rig's otherwise; it is the valve
section's own condition (``valve.conditions``), and a bundle created here gets it as its rig's supply too.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant.errors import InputError
from servopneu.plant.rig import RigGeometry
from servopneu.plant.valve import PATHS

from .checks import check_frame, check_log, check_paths, fit_failure, log_agreement, settled_levels
from .data import LogData, Settings, ValveWarning, extract_log, path_data, supply_pressure
from .families import FAMILIES, FamilyFit, fit_families
from .paths import PATH_OF, PathData, path_name
from .segments import ValveDataError
from .separability import doubtful, rank_one_share

MODELS = ("auto", "perondi-guenther", "iso6358")


@dataclass
class ValveFit:
    """The result of :func:`identify_valve`.

    model : the fitted ValveModel (its ``fit`` holds :attr:`record`); family : its family name;
    families : both families' fits (FamilyFit, with aic/bic); record : the fit record of the
    bundle's valve section; segments : per log, per step: t0, t1, u, used, reason; warnings :
    what to look at; rig : the rig geometry with the map's supply pressure (what the bundle gets);
    logs : per log name, path and sha256 (None for frames given directly); points : the fitted points.
    """

    model: Any
    family: str
    families: dict[str, FamilyFit]
    record: dict[str, Any]
    segments: list[dict[str, Any]]
    warnings: list[str]
    rig: RigGeometry
    logs: list[dict[str, Any]]
    points: pd.DataFrame = field(repr=False)
    separability: dict[str, dict[str, Any]] = field(default_factory=dict)
    dead_zones: dict[str, float] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        """The points fitted, one row per flow sample.

        Returns
        -------
        pandas.DataFrame
            t [s], log, chamber, p [Pa], u [V], q_measured, q_fit [kg/s] (and step, sigma_q [kg/s]); a copy.
        """
        return self.points.copy()

    def summary(self) -> str:
        """The one-screen text the ``identify valve`` command prints.

        Returns
        -------
        str
            Logs and steps used, the differentiator, the supply, both families' statistics, per path
            fit %, dead zone and rank-1 %, and the opening knots.
        """
        rec = self.record
        used = sum(1 for s in self.segments if s["used"])
        lines = [f"valve map from {len(self.logs)} clamped-piston log(s): {used} of {len(self.segments)} steps used, "
                 f"{len(self.points)} flow points"]
        for d in rec["settings"]["logs"]:
            lines.append(f"  {d['path']}: clamp at {d['clamp_position_m'] * 1e3:.1f} mm, pressure noise "
                         f"{d['pressure_noise_Pa']['p1']:.0f}/{d['pressure_noise_Pa']['p2']:.0f} Pa")
        det = rec["settings"]
        diff = det["differentiator"]
        lines.append(f"  dp/dt: Savitzky-Golay, window {diff['window_samples']} samples ({diff['window_s'] * 1e3:.3g} ms), "
                     f"order {diff['polyorder']}, no lag, noise gain {diff['noise_gain_per_s']:.4g} /s")
        lines.append(f"  supply pressure {det['supply_pressure']['value_Pa'] / 1e5:.4f} bar ({det['supply_pressure']['source']})")
        lines.append("family              fit %          AIC          BIC  params")
        for name, st in rec["families"].items():
            mark = "  <- chosen" if name == self.family else ""
            lines.append(f"  {name:<16}{st['fit_percent']:>7.2f}  {st['aic']:>11.1f}  {st['bic']:>11.1f}  "
                         f"{self.families[name].k:>6}{mark}")
        lines.append("path                    fit %     dead zone [V]  rank-1 %   model")
        for name in PATHS:
            sep = self.separability.get(name, {}).get("share_percent")
            pd_ = det["paths"][name]
            if self.family == "perondi-guenther":
                what = f"P of degree {pd_['degree']}"
            else:
                what = f"C = {pd_['C']:.3e} m^3/(s Pa), b = {pd_['b']:.3f}"
            fp = pd_["fit_percent_vs_measured"]
            se = pd_.get("dead_zone_stderr_V")
            dz = f"{det['dead_zone_V'][name]:.3f}" + ("" if se is None else f" +- {se:.3f}")
            lines.append(f"  {name:<21}{'-' if fp is None else f'{fp:6.2f}':>7}   {dz:>14}  "
                         f"{'-' if sep is None else f'{sep:8.3f}':>8}   {what}")
        lines.append("  (fit % = 100 (1 - NRMSE) against the measured, noisy flow; rank-1 % = what a product map "
                     "a(u) B(p) explains of the binned flow)")
        op = self.model.opening
        lines.append(f"opening knots [V]: {', '.join(f'{u:g}' for u in op.u)}")
        for w in self.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The fit as JSON values.

        Returns
        -------
        dict
            ``family``, ``valve`` (the bundle's valve section, its fit record included), ``logs``
            ({path, sha256}), ``dead_zones_V`` (per path [V]), ``warnings``.
        """
        from servopneu.plant.json_values import json_ready

        return json_ready({"family": self.family, "valve": self.model.to_dict(), "logs": [dict(e) for e in self.logs],
                           "dead_zones_V": dict(self.dead_zones), "warnings": list(self.warnings)}, "valve_fit")

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the valve section into the bundle at ``path`` (:func:`write_valve`).

        Parameters
        ----------
        path : the bundle file

        Returns
        -------
        Path : the bundle written
        """
        return write_valve(self, path)


def _frames(logs: Any, rig: Any, salvage: bool) -> tuple[list[pd.DataFrame], list[dict[str, Any]]]:
    from servopneu.identify.logs.provenance import load_logs
    from servopneu.identify.logs.reader import split_rig

    loaded = load_logs(logs, split_rig(rig)[0], salvage=salvage, what="clamped-piston logs")
    return [entry.frame for entry in loaded], [entry.record for entry in loaded]


def _geometry(frames: Sequence[pd.DataFrame], rig: Any, bundle: Any) -> tuple[RigGeometry, list[str]]:
    """The rig of the fit (:func:`~servopneu.identify.logs.rig_resolution.resolve_rig`) and its notes."""
    from servopneu.identify.logs.rig_resolution import resolve_rig

    resolved = resolve_rig(rig, frames, bundle, purpose="identify valve (the chamber volumes and the flows)")
    return resolved.geometry, list(resolved.notes)


def _cross_check(experiment: Any, log: LogData) -> str | None:
    """The workbench's experiment record, where a log carries one, against what the signals say
    (a cross-check only: nothing above depends on it)."""
    if not isinstance(experiment, dict) or experiment.get("kind") != "valve-step":
        return None
    recorded = experiment.get("clamp_position")
    if isinstance(recorded, (int, float)) and abs(recorded - log.clamp["y_clamp"]) > 1e-3:
        return (f"log {log.name}: its experiment record says clamped at {recorded:.4f} m, the position signal "
                f"{log.clamp['y_clamp']:.4f} m; the volumes use the signal")
    amps = experiment.get("amplitudes")
    if isinstance(amps, list) and amps:
        found = {round(abs(s.u), 2) for s in log.steps if s.used}
        missing = [a for a in amps if isinstance(a, (int, float)) and round(float(a), 2) not in found]
        if missing:
            return (f"log {log.name}: its experiment record lists amplitudes {amps} V; no usable step found at "
                    f"{missing} V")
    return None


def _check_signs(points: pd.DataFrame, names: Sequence[str]) -> None:
    signs = set(points["sign"].unique()) if len(points) else set()
    label = ", ".join(names) if len(names) <= 3 else f"{names[0]} and {len(names) - 1} more"
    if not signs:
        raise ValveDataError(f"logs {label}: no usable valve step (no stretch of constant non-zero command in which "
                             f"the chamber pressures change); expected clamped-piston valve steps")
    if len(signs) == 1:
        which = "u > 0" if 1 in signs else "u < 0"
        other = "u < 0" if 1 in signs else "u > 0"
        raise ValveDataError(f"logs {label}: steps of one sign only: every usable step has {which}; the valve map needs "
                             f"steps with {other} too (each chamber charges on one side of the null and discharges on "
                             f"the other)")
    for chamber in (1, 2):
        for sign in (1, -1):
            if not ((points["chamber"] == chamber) & (points["sign"] == sign)).any():
                raise ValveDataError(f"logs {label}: no usable data for {path_name(chamber, sign)} (chamber {chamber}, "
                                     f"u {'>' if sign > 0 else '<'} 0): its pressure never changes above noise")


def identify_valve(logs: Sequence[Any], rig: Any = None, *, model: str = "auto",
                   polytropic_exponent: float | None = None, settings: Settings | None = None,
                   salvage: bool = False, bundle: Any = None) -> ValveFit:
    """Fit the valve mass-flow maps from clamped-piston logs.

    Parameters
    ----------
    logs : MCAP log paths (or frames from :func:`servopneu.identify.read_log`, with ``attrs["rig"]``)
    rig : a rig file (path or RigFile; needed for logs without the workbench layout) or a RigGeometry
    model : "auto" (the family of lower BIC), "perondi-guenther" or "iso6358"
    polytropic_exponent : r in q = V/(r R T) dp/dt (default: the rig's heat capacity ratio, the paper's
        adiabatic chambers; 1.0 for isothermal)
    settings : :class:`Settings` (differentiator window, degrees, ...); salvage : read damaged logs' readable part
    bundle : the bundle the valve section is to be written into (``-o``; a Bundle or a path, None or a path
        that does not exist yet for none): a rig file that contradicts its rig fails here, before the fit

    Returns
    -------
    ValveFit

    Raises
    ------
    InputError : a moving piston, a saturated pressure sensor, steps of one sign only, a log too
        short to differentiate, unreadable logs, an unknown model, a wiring or unit mistake the data
        show (checks.py: command sign or chambers inverted, a signal mapped twice, a null away from
        0 V, steps beyond +-10 V, pressures outside [p_atm, ps]), a path with one amplitude, logs far
        apart, a numerical failure of the fit (one line each)
    """
    if model not in MODELS:
        raise InputError(f"model: expected one of {', '.join(MODELS)}, found {model!r}")
    if isinstance(logs, (str, os.PathLike, pd.DataFrame)):
        logs = [logs]
    if not logs:
        raise InputError("logs: expected at least one clamped-piston log, found none")
    settings = settings or Settings()
    if polytropic_exponent is not None:
        settings = replace(settings, polytropic_exponent=polytropic_exponent)  # checked by Settings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frames, info = _frames(logs, rig, salvage)
    read_warnings = [str(w.message) for w in caught]
    geo, rig_notes = _geometry(frames, rig, bundle)
    names = [e["path"] for e in info]
    for f, name in zip(frames, names):
        check_frame(f, name, geo)
    extracted = [extract_log(f, i, names[i], geo, settings) for i, f in enumerate(frames)]
    for f, e in zip(frames, extracted):
        check_log(f, e)
    points = pd.concat([e.points for e in extracted], ignore_index=True)
    _check_signs(points, names)
    check_paths(points, names, settings.degrees)
    cross_check = [m for f, e in zip(frames, extracted) if (m := _cross_check(f.attrs.get("experiment"), e))]
    ps, ps_source, notes = supply_pressure(extracted, geo)
    notes = rig_notes + notes + settled_levels(frames, extracted, geo) + cross_check
    pa, T = geo.atmospheric_pressure, geo.temperature
    paths: dict[tuple[int, int], PathData] = {}
    for (chamber, sign) in PATH_OF:
        d = path_data(points, chamber, sign, ps, pa, T)
        assert d is not None  # _check_signs
        paths[(chamber, sign)] = d
    amps = points.groupby("sign")["u"].agg(lambda s: float(np.max(np.abs(s))))
    command_range = (-float(amps[-1]), float(amps[1]))
    conditions = {"supply_pressure": ps, "atmospheric_pressure": pa, "supply_temperature": T}
    wanted = FAMILIES if model == "auto" else (model,)
    try:
        families = fit_families(paths, conditions, command_range, degrees=settings.degrees, iso_m=settings.iso_m,
                                fit_iso_m=settings.fit_iso_m, families=wanted)
    except (ValueError, ArithmeticError) as exc:  # LinAlgError, FitError and the solvers' own
        raise fit_failure(exc, names, paths) from None
    if model == "auto":
        chosen = min(families, key=lambda f: families[f].bic)
        by_aic = min(families, key=lambda f: families[f].aic)
        if by_aic != chosen:
            notes.append(f"AIC prefers {by_aic} while BIC prefers {chosen}; kept {chosen} (BIC)")
    else:
        chosen = model
    fam = families[chosen]
    sep = {d.name: rank_one_share(d) for d in paths.values()}
    for name, s in sep.items():
        if doubtful(s, settings.separability_threshold):
            notes.append(f"{name}: a product map a(u) B(p) explains only {s['share_percent']:.2f} % of the binned flow "
                         f"(threshold {settings.separability_threshold:g} %, residual {s['residual_rms'] * 1e3:.3g} g/s "
                         f"against noise {s['noise_rms'] * 1e3:.3g} g/s): the separable form, and the controller's "
                         f"exact inverse built on it, are doubtful")
    points = _with_fit(points, fam.model)
    notes += log_agreement(points, fam.model, names, ps, pa)
    segments = [dict(s.to_dict(), log=names[e_i]) for e_i, e in enumerate(extracted) for s in e.steps]
    from .report import fit_record

    record = fit_record(fam, families, extracted, info, segments, points, settings, ps_source, sep, notes + read_warnings)
    fitted = replace(fam.model, fit=record)
    rig_out = replace(geo, supply_pressure=ps) if ps != geo.supply_pressure else geo
    for n in notes:
        warnings.warn(ValveWarning(n), stacklevel=2)
    return ValveFit(fitted, chosen, families, record, segments, notes + read_warnings, rig_out, list(info), points,
                    sep, dict(fam.dead_zones))


def _with_fit(points: pd.DataFrame, model: Any) -> pd.DataFrame:
    out = points.copy()
    out["q_fit"] = np.nan
    for chamber in (1, 2):
        m = out["chamber"] == chamber
        out.loc[m, "q_fit"] = model.mass_flow(chamber, out.loc[m, "p"].to_numpy(), out.loc[m, "u"].to_numpy())
    return out[["t", "log", "step", "chamber", "sign", "p", "u", "q_measured", "q_fit", "sigma_q"]]


def write_valve(fit: ValveFit, path: str | os.PathLike[str]) -> Path:
    """Write the fit's valve section (and its rig) into the bundle at ``path``: created, or only the
    valve section replaced, atomically and under the bundle's lock
    (:func:`~servopneu.plant.bundle_section.write_bundle_section`); the logs read from files are its
    provenance.

    Parameters
    ----------
    fit : the result of :func:`identify_valve`
    path : the bundle file

    Returns
    -------
    Path : the bundle written

    Raises
    ------
    BundleError
        An existing bundle that cannot be read, or whose rig disagrees with the logs' rig.
    """
    from servopneu.plant import write_bundle_section

    from ..logs.provenance import file_provenance

    logs = file_provenance(fit.logs)
    return Path(write_bundle_section(path, "valve", fit.model, rig=fit.rig, logs=logs, source="identify valve"))


#: the former name of :func:`write_valve`
write_valve_bundle = write_valve
