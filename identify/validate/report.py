"""The validation's files: ``report.html`` (one self-contained page, figures as PNG data URIs),
``metrics.json`` and one ``<log stem>.csv`` per log (docs/reference/cli.md), written atomically.

Every text taken from a log, a rig file or a bundle goes through :func:`html.escape`; the page
has no script, no stylesheet link and no URL, so it reads the same from a file without a server.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from servopneu.plant import Bundle
from servopneu.plant.files import atomic_write_text
from servopneu.plant.fitrecord import FitRecord, is_record
from servopneu.plant.json_values import json_ready

from . import verdict as vd
from .errors import ValidationError

if TYPE_CHECKING:  # annotations only: core's Validation.write calls this module's write_outputs
    from .core import LogValidation, Validation

_STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;padding:0 1em;max-width:1100px;color:#222;line-height:1.4;
overflow-wrap:break-word}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;max-width:100%}td,th{border:1px solid #ccc;padding:.25em .6em;
text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}
.warn{background:#fff4e0;border-left:4px solid #e69500;padding:.4em .8em}
.ok{color:#11772d}.bad{color:#b3261e}.none{color:#666}img{max-width:100%;height:auto;display:block;margin:.5em 0}
code{background:#f5f5f5}.scroll{overflow-x:auto;max-width:100%}details{margin:.6em 0}summary{cursor:pointer}
.verdict{border:1px solid #ccc;border-radius:4px;padding:.2em 1em;margin:1em 0}.verdict h3{margin:.4em 0}
td.n,th.n{white-space:nowrap}
"""

def _png(fig: Any) -> str:
    """An <img> with the figure as a PNG data URI (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=72)
    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any, fmt: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, fmt)


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]], left: int = 1) -> str:
    head = "".join(f'<th class="{"l" if i < left else ""}">{_e(h)}</th>' for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{_e(c)}</td>' for i, c in enumerate(r))
                   + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


# --- figures -----------------------------------------------------------------------------------

def _figure(rows: int, cols: int, height: float = 2.6) -> tuple[Any, Any]:
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=(11, height * rows), squeeze=False, layout="constrained")
    return fig, axes


def _thin(frame: Any, points: int = 1500) -> Any:
    """Every k-th row so that a curve has at most ``points`` points (plots only; metrics use all)."""
    return frame.iloc[::max(1, len(frame) // points)]


def compare_figure(log: LogValidation) -> str:
    """Logged vs simulated y, p1, p2, u (fit % in the legend)."""
    s, sig = _thin(log.series), log.metrics["signals"]
    fig, ax = _figure(2, 2)
    units = {"y": ("y [m]", 1.0), "p1": ("p1 [bar]", 1e-5), "p2": ("p2 [bar]", 1e-5), "u": ("u [V]", 1.0)}
    for a, name in zip(ax.ravel(), ("y", "p1", "p2", "u")):
        label, k = units[name]
        a.plot(s["t"], k * s[f"{name}_log"], lw=0.8, label="logged")
        a.plot(s["t"], k * s[f"{name}_sim"], lw=0.8, label=f"simulated (fit {_num(sig[name]['fit_percent'], '.1f')} %)")
        if name == "y":
            a.plot(s["t"], s["y_ref"], "k:", lw=0.8, label="y_ref")
        a.set_ylabel(label)
        a.legend(fontsize=7, loc="best")
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    return _png(fig)


def tracking_figure(log: LogValidation) -> str:
    """Tracking error logged and simulated (top), and simulated with compensation toggled (bottom)."""
    s = _thin(log.series)
    cf, tr = log.metrics["counterfactual"], log.metrics["tracking"]
    fig, ax = _figure(2, 1, 2.4)
    top, bottom = ax[0, 0], ax[1, 0]
    top.plot(s["t"], 1e3 * (s["y_log"] - s["y_ref"]), lw=0.8, label=f"logged (RMS {1e3 * tr['logged']['rms_m']:.3g} mm)")
    top.plot(s["t"], 1e3 * (s["y_sim"] - s["y_ref"]), lw=0.8,
             label=f"simulated (RMS {1e3 * tr['simulated']['rms_m']:.3g} mm)")
    other = _thin(log.counterfactual)
    state = "off" if cf["logged_setting"] else "on"
    rms_other = cf["rms_without_compensation_m"] if cf["logged_setting"] else cf["rms_with_compensation_m"]
    bottom.plot(s["t"], 1e3 * (s["y_sim"] - s["y_ref"]), lw=0.8, color="tab:orange",
                label=f"simulated as logged (RMS {1e3 * tr['simulated']['rms_m']:.3g} mm)")
    bottom.plot(other["t"], 1e3 * (other["y_meas"] - other["y_ref"]), lw=0.8, color="tab:green",
                label=f"simulated, friction compensation {state} (RMS {1e3 * rms_other:.3g} mm)")
    for a in (top, bottom):
        a.set_ylabel("y - y_ref [mm]")
        a.legend(fontsize=7)
    bottom.set_xlabel("t [s]")
    return _png(fig)


def residual_figure(log: LogValidation) -> str:
    """Residuals logged - simulated and their auto-correlation with the 99 % band."""
    s = _thin(log.series)
    fig, ax = _figure(2, 3, 2.4)
    scale = {"y": (1e3, "mm"), "p1": (1e-3, "kPa"), "p2": (1e-3, "kPa")}
    for j, name in enumerate(("y", "p1", "p2")):
        k, unit = scale[name]
        ax[0, j].plot(s["t"], k * (s[f"{name}_log"] - s[f"{name}_sim"]), lw=0.6)
        ax[0, j].set_title(f"residual {name} [{unit}]", fontsize=9)
        ax[0, j].set_xlabel("t [s]")
        lags, acf, band = log.acf[name]
        frac = log.metrics["signals"][name]["whiteness"]["fraction_outside"]
        ax[1, j].vlines(lags, 0, acf, lw=0.6)
        ax[1, j].axhspan(-band, band, color="tab:orange", alpha=0.3, label=f"99 % band ({100 * frac:.0f} % outside)")
        ax[1, j].set_xlabel("lag [samples]")
        ax[1, j].legend(fontsize=7)
    ax[1, 0].set_ylabel("auto-correlation")
    return _png(fig)


def open_loop_figure(log: LogValidation) -> str:
    """The k-step-ahead windows: logged (grey) and predicted (colour)."""
    ol, dt = log.open_loop, log.metrics["dt_s"]
    fig, ax = _figure(2, 3, 2.6)
    scale = {"y": (1.0, "y [m]"), "p1": (1e-5, "p1 [bar]"), "p2": (1e-5, "p2 [bar]")}
    tk = np.arange(ol["k"] + 1) * dt
    for j, name in enumerate(("y", "p1", "p2")):
        if name in ol.get("acf", {}):
            lags, acf, band = ol["acf"][name]
            frac = log.metrics["open_loop"]["signals"][name]["whiteness"]["fraction_outside"]
            ax[1, j].vlines(lags, 0, acf, lw=1.0)
            ax[1, j].axhspan(-band, band, color="tab:orange", alpha=0.3, label=f"99 % band ({100 * frac:.0f} % outside)")
            ax[1, j].set_xlabel("lag [windows]")
            ax[1, j].set_title(f"auto-correlation of the {name} end errors", fontsize=9)
            ax[1, j].legend(fontsize=7)
    for a, name in zip(ax[0], ("y", "p1", "p2")):
        k, label = scale[name]
        # all windows as one curve each, separated by NaN (one artist instead of one per window)
        w = ol["starts"].size
        tt = np.concatenate([ol["starts"][:, None] + tk[None, :], np.full((w, 1), np.nan)], axis=1).ravel()
        for key, style in (("logged", dict(color="0.6", lw=0.8)), ("predicted", dict(color="tab:red", lw=0.8))):
            yy = np.concatenate([k * ol[key][name], np.full((w, 1), np.nan)], axis=1).ravel()
            a.plot(tt, yy, label=key, **style)
        a.legend(fontsize=7)
        fit = log.metrics["open_loop"]["signals"][name]["fit_percent"]
        a.set_title(f"{label}: {ol['k']}-step-ahead, fit {_num(fit, '.1f')} %", fontsize=9)
        a.set_xlabel("t [s]")
    return _png(fig)


def logged_friction(log: LogValidation, bundle: Bundle) -> tuple[np.ndarray, np.ndarray]:
    """The friction the logged run shows by the force balance (paper eq. 6): F = A (p1 - p2) - M a,
    against v, with v and a from Savitzky-Golay fits of the logged y [m/s, N]; thinned for plotting."""
    from .replay import velocity_estimate

    s, dt, rig = log.series, log.metrics["dt_s"], bundle.rig
    y = s["y_log"].to_numpy()
    v = velocity_estimate(y, dt, window=51)
    a = velocity_estimate(y, dt, window=51, deriv=2)
    force = rig.piston_area * (s["p1_log"].to_numpy() - s["p2_log"].to_numpy()) - rig.moving_mass * a
    step = max(1, y.size // 1500)
    return v[::step], force[::step]


def friction_figure(bundle: Bundle, models: dict[str, Bundle], logs: tuple[LogValidation, ...] = ()) -> str:
    """The friction-velocity map F_ss(v) = g(v) sign v + sigma2 v (LuGre eqs 7-9 at steady state),
    with the force balance of the logged runs (grey dots; transients scatter off the map)."""
    fig, ax = _figure(1, 1, 3.2)
    a = ax[0, 0]
    for i, log in enumerate(logs):
        lv, lf = logged_friction(log, bundle)
        a.plot(lv, lf, ".", color="0.65", ms=1.5, label="logged: A (p1 - p2) - M a" if i == 0 else None)
    reach = max([0.5] + [float(np.max(np.abs(log.series["y_ref"].diff().to_numpy()[1:]))) / log.metrics["dt_s"]
                         for log in logs])
    v = np.linspace(-reach, reach, 801)
    a.plot(v, bundle.friction.steady_state(v), lw=1.5, label="bundle under validation")
    for name, model in models.items():
        if model.friction != bundle.friction:
            a.plot(v, model.friction.steady_state(v), "--", lw=1.0, label=f"controller model ({name})")
    a.set_xlabel("v [m/s]")
    a.set_ylabel("steady-state friction [N]")
    a.legend(fontsize=7)
    return _png(fig)


def valve_figure(bundle: Bundle) -> str:
    """Net mass flow into each chamber against its pressure, for several commands."""
    fig, ax = _figure(1, 2, 3.2)
    valve, rig = bundle.valve, bundle.rig
    p = np.linspace(rig.atmospheric_pressure, rig.supply_pressure, 200)
    u_max = min(abs(valve.command_range[0]), valve.command_range[1])
    for j, chamber in enumerate((1, 2)):
        for frac in (-1.0, -0.5, -0.2, 0.2, 0.5, 1.0):
            u = frac * u_max
            ax[0, j].plot(p * 1e-5, 1e3 * valve.mass_flow(chamber, p, np.full_like(p, u)), lw=1.0, label=f"u = {u:+.2g} V")
        ax[0, j].set_title(f"chamber {chamber}", fontsize=9)
        ax[0, j].set_xlabel(f"p{chamber} [bar abs]")
        ax[0, j].set_ylabel("mass flow in [g/s]")
        ax[0, j].legend(fontsize=6)
    return _png(fig)


def benefit_figure(validation: Validation) -> str:
    """Predicted tracking RMS with and without friction compensation, per log."""
    fig, ax = _figure(1, 1, 3.0)
    a = ax[0, 0]
    names = [log.name for log in validation.logs]
    x = np.arange(len(names))
    w = [1e3 * log.metrics["counterfactual"]["rms_with_compensation_m"] for log in validation.logs]
    wo = [1e3 * log.metrics["counterfactual"]["rms_without_compensation_m"] for log in validation.logs]
    a.bar(x - 0.2, wo, 0.4, label="without compensation")
    a.bar(x + 0.2, w, 0.4, label="with compensation")
    a.set_xticks(x, names, rotation=15, fontsize=7)
    a.set_yscale("log")
    a.set_ylabel("predicted tracking RMS [mm]")
    a.legend(fontsize=7)
    return _png(fig)


def monte_carlo_figure(validation: Validation) -> str:
    """Per log: the histogram of the Monte Carlo tracking RMS, its 5-95 % band and the logged RMS."""
    logs = [log for log in validation.logs if "monte_carlo" in log.metrics]
    cols = min(3, len(logs))
    rows = -(-len(logs) // cols)
    fig, ax = _figure(rows, cols, 2.4)
    for a in ax.ravel()[len(logs):]:
        a.set_visible(False)
    for a, log in zip(ax.ravel(), logs):
        m = log.metrics["monte_carlo"]
        runs, dist, logged = 1e3 * np.asarray(m["runs_rms_m"]), m["rms_m"], 1e3 * m["logged"]["rms_m"]
        a.hist(runs, bins=max(5, min(30, runs.size // 2)), color="tab:blue", alpha=0.7, label=f"{m['runs']} runs")
        a.axvspan(1e3 * dist["p05"], 1e3 * dist["p95"], color="tab:orange", alpha=0.25, label="5-95 %")
        a.axvline(logged, color="k", lw=1.2, label=f"logged {logged:.3g} mm")
        a.set_title(log.name, fontsize=8)
        a.set_xlabel("tracking RMS [mm]")
        a.legend(fontsize=6)
    return _png(fig)


def _monte_carlo_section(validation: Validation) -> str:
    logs = [log for log in validation.logs if "monte_carlo" in log.metrics]
    if not logs:
        return ""
    d = validation.settings.get("monte_carlo", {})
    valve = d.get("sections", {}).get("valve", {})
    rows = []
    for log in logs:
        m = log.metrics["monte_carlo"]
        for key, label in (("rms", "RMS"), ("max_abs", "max |e|")):
            dist = m[f"{key}_m"]
            rows.append((log.name, label, _num(1e3 * dist["median"]), _num(1e3 * dist["p05"]), _num(1e3 * dist["p95"]),
                         _num(1e3 * m["logged"][f"{key}_m"]), "yes" if m["inside_band"][key] else "no"))
    return "\n".join([
        "<h3>Monte Carlo: the calibration's uncertainty as tracking error</h3>",
        f"<p>{_e(d.get('runs'))} closed-loop replays per log, plants drawn from {_e(d.get('distribution'))} with "
        f"covariance_scale {_e(d.get('covariance_scale'))} (friction: {_e(', '.join(d.get('sections', {}).get('friction', {}).get('parameters', [])))}; "
        f"valve: {_e(str(valve.get('parameters')) + ' parameters' if valve.get('drawn') else valve.get('note'))}); "
        f"{_e(d.get('rejected'))} draws outside the physical bounds rejected and drawn "
        f"again. The controller's model is the ordinary replay's, the same for every draw. Sensor noise: {_e(d.get('noise'))}.</p>",
        _table(["log", "tracking error", "median [mm]", "5 % [mm]", "95 % [mm]", "logged [mm]", "logged inside 5-95 %"],
               rows, 2),
        monte_carlo_figure(validation)])


# --- page ---------------------------------------------------------------------------------------

def _bundle_section(bundle: Bundle, source: str) -> str:
    parts = [f"<p>Bundle: <code>{_e(source)}</code>; valve model <code>{_e(bundle.valve.to_dict().get('model'))}"
             f"</code>.</p>"]
    rig = bundle.rig.to_dict()
    parts.append(_table(["rig", "value"], [(k, _num(v)) for k, v in rig.items()]))
    rows = [(p.name, _num(p.value), _num(p.stderr), _num(100 * p.stderr / abs(p.value) if p.stderr and p.value else None, ".2g"),
             p.unit) for p in bundle.friction.parameters().values()]
    parts.append("<h3>Friction (LuGre, eqs 7-9)</h3>" + _table(["parameter", "value", "stderr", "stderr %", "unit"], rows))
    for section, fit in (("friction", bundle.friction.fit), ("valve", bundle.valve.fit)):
        if not fit:
            parts.append(f"<p>{section}: no fit record (not identified from logs; no uncertainties).</p>")
            continue
        if not is_record(fit):
            parts.append(f"<p>{section}: note: <code>{_e(json.dumps(json_ready(dict(fit)))[:400])}</code></p>")
            continue
        record = FitRecord.from_dict(fit, f"{section}.fit")
        if section == "valve":
            parts.append(f"<details><summary>Valve fit parameters ({len(record.parameters)})</summary>" + _table(
                ["parameter", "value", "stderr", "unit"],
                [(n, _num(d.get("value")), _num(d.get("stderr")), d.get("unit", "")) for n, d in record.parameters.items()])
                + "</details>")
        stats = record.statistics
        parts.append(f"<p>{section} fit: {_e(record.method)}; points {_e(stats.get('points'))}, fit "
                     f"{_e(_num(stats.get('fit_percent'), '.1f'))} %, residual RMS {_e(_num(stats.get('residual_rms')))} "
                     f"{_e(stats.get('residual_unit') or '')}.</p>")
        corr = record.correlation()
        if corr:
            names = corr["parameters"]
            parts.append(f"<details><summary>{_e(section)} parameter correlations ({len(names)} x {len(names)})"
                         '</summary><div class="scroll">' + _table(
                             [""] + names, [[n] + [_num(v, "+.2f") for v in row] for n, row in zip(names, corr["matrix"])])
                         + "</div></details>")
        for w in record.warnings:
            parts.append(f'<p class="warn">{_e(section)} fit: {_e(w)}</p>')
    return "\n".join(parts)


_VERDICT_CLASS = {vd.REPRODUCED: "ok", vd.NOT_REPRODUCED: "bad", vd.INCONCLUSIVE: "none"}


def _measure_value(m: dict[str, Any]) -> str:
    if m["value"] is None:
        return "–"
    if m["unit"] == "m":
        return f"{1e3 * m['value']:.3g} mm"
    return f"{m['value']:.2f} %" if m["unit"] == "%" else f"{m['value']:.3g}"


def _verdict_block(log: LogValidation) -> str:
    """Does the bundle predict this run: the status, each measure against its band, why not."""
    m = log.metrics
    v, ctl = m["verdict"], m["controller"]
    result = {True: '<span class="ok">in band</span>', False: '<span class="bad">outside</span>',
              None: '<span class="none">no test</span>'}
    rows = "".join(f'<tr><td class="l">{_e(x["name"])}</td><td class="n">{_e(_measure_value(x))}</td><td class="l">'
                   f'{_e(x["band"])}</td><td class="l n">{result[x["passed"]]}</td><td class="l">{_e(x["note"])}</td>'
                   "</tr>" for x in v["measures"])
    table = ('<table><tr><th class="l">measure</th><th class="n">value</th><th class="l">band</th>'
             f'<th class="l n">result</th><th class="l">note</th></tr>{rows}</table>')
    comp = "on" if ctl["settings"]["friction_compensation"] else "off"
    parts = [f'<div class="verdict"><h3><code>{_e(log.name)}</code>: '
             f'<span class="{_VERDICT_CLASS[v["status"]]}">{_e(v["status"])}</span></h3>',
             f"<p>{_e(m['reference']['name'])}, {m['duration_s']:.3g} s, friction compensation {comp}; tracking RMS "
             f"logged {1e3 * m['tracking']['logged']['rms_m']:.3g} mm, replayed "
             f"{1e3 * m['tracking']['simulated']['rms_m']:.3g} mm. Controller from {_e(ctl['source'])}; its model from "
             f"{_e(ctl['model'])}.</p>", table]
    if v["status"] != vd.REPRODUCED:
        parts += [f'<p class="warn">Why: {_e(r)}</p>' for r in v["reasons"]]
    parts.append("</div>")
    return "\n".join(parts)


def _log_figures(log: LogValidation) -> str:
    return "\n".join([f"<h3>Log <code>{_e(log.path)}</code></h3>", compare_figure(log), tracking_figure(log),
                      residual_figure(log), open_loop_figure(log)])


def _log_details(log: LogValidation) -> str:
    m = log.metrics
    tr, sig, ol, cf = m["tracking"], m["signals"], m["open_loop"], m["counterfactual"]
    ctl = m["controller"]
    parts = [f"<h3>Log <code>{_e(log.path)}</code></h3>",
             f"<p>Kind {_e(m.get('kind'))}, reference {_e(m['reference']['name'])}, {m['duration_s']:.3g} s at "
             f"dt = {1e3 * m['dt_s']:.3g} ms, sha256 {_e((m.get('sha256') or '–')[:12])}. Controller from "
             f"{_e(ctl['source'])}, its model from {_e(ctl['model'])}: "
             + _e(", ".join(f"{k} = {v}" for k, v in ctl["settings"].items())) + ".</p>",
             "<p>Sensor model estimated from the log: " + _e(", ".join(f"{k} = {v:.3g}" for k, v in m["sensors"].items()))
             + f"; reference spline stated error dy_d {m['reference']['stated_error']['dy_d_m_s']:.2g} m/s.</p>"]
    parts.append(_table(["tracking error", "RMS [mm]", "max [mm]", "mean [mm]"], [
        ("logged", _num(1e3 * tr["logged"]["rms_m"]), _num(1e3 * tr["logged"]["max_abs_m"]), _num(1e3 * tr["logged"]["mean_m"])),
        ("simulated", _num(1e3 * tr["simulated"]["rms_m"]), _num(1e3 * tr["simulated"]["max_abs_m"]),
         _num(1e3 * tr["simulated"]["mean_m"]))]))
    parts.append('<div class="scroll">' + _table(
        ["signal", "fit %", "RMS error", "max error", "residual lags outside 99 %", "k-step fit %", "k-step RMS at end",
         "k-step end-error lags outside 99 %"],
        [(n, _num(sig[n]["fit_percent"], ".2f"), _num(sig[n]["rms_error"]), _num(sig[n]["max_error"]),
          _num(100 * sig[n]["whiteness"]["fraction_outside"], ".0f") + " %" if "whiteness" in sig[n] else "–",
          _num(ol["signals"][n]["fit_percent"], ".2f") if n in ol["signals"] else "–",
          _num(ol["signals"][n]["rms_end"]) if n in ol["signals"] else "–",
          _num(100 * ol["signals"][n]["whiteness"]["fraction_outside"], ".0f") + " %"
          if n in ol["signals"] and ol["signals"][n]["whiteness"] else "–") for n in sig]) + "</div>")
    parts.append(f"<p>Units SI (m, Pa, V). The closed-loop residual is not expected to be white (the replay's "
                 f"noise is its own, and small state differences persist). Open loop: {ol['windows']} windows of "
                 f"{1e3 * ol['horizon_s']:.3g} ms from logged states under the logged command (pressure errors "
                 "point at the valve map, position errors at friction and mass); with the right model their end "
                 "errors are sensor noise, independent from window to window.</p>")
    parts.append(f"<p>Counterfactual on this bundle: tracking RMS {1e3 * cf['rms_with_compensation_m']:.3g} mm with "
                 f"friction compensation, {1e3 * cf['rms_without_compensation_m']:.3g} mm without "
                 f"(x{_num(cf['benefit'], '.3g')}).</p>")
    if m["holds"]:
        parts.append(_table(["hold", "y_ref [m]", "logged error [mm]", "simulated error [mm]"],
                            [(f"{h['t0_s']:.2f}-{h['t1_s']:.2f} s", _num(h["y_ref_m"]), _num(1e3 * h["logged_m"]),
                              _num(None if h["simulated_m"] is None else 1e3 * h["simulated_m"])) for h in m["holds"]]))
    return "\n".join(parts)


def render_html(validation: Validation) -> str:
    """The report page: self-contained HTML (figures as PNG data URIs, no script, no URL).

    The verdict per log first (does the bundle predict it, by which measure, against which band,
    why not), then the warnings, the figures, the numbers per log, and the bundle's parameters with
    the long listings (valve fit parameters, correlation matrices) folded away in ``<details>``.
    Nothing is wider than the page: figures scale down, wide tables scroll inside their own box.

    Parameters
    ----------
    validation : Validation
        The result of :func:`~servopneu.identify.validate.validate_bundle`.

    Returns
    -------
    str
        The page; every name taken from a log, rig file or bundle is HTML-escaped.
    """
    b = validation.bundle
    models: dict[str, Bundle] = {}
    for log in validation.logs:
        if log.model is not None and log.model.friction != b.friction:
            models.setdefault(str(log.metrics["controller"]["model"]), log.model)
    counts = {status: sum(log.metrics["verdict"]["status"] == status for log in validation.logs)
              for status in (vd.REPRODUCED, vd.NOT_REPRODUCED, vd.INCONCLUSIVE)}
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             "<title>servopneu validation report</title>", f"<style>{_STYLE}</style></head><body>",
             "<h1>Bundle validation: closed-loop replay of logged runs</h1>",
             f"<p>Bundle <code>{_e(validation.bundle_source)}</code>: {len(validation.logs)} log(s) validated "
             f"({', '.join(f'{n} {s}' for s, n in counts.items() if n)}), {len(validation.skipped)} not validated. "
             "The rig's cascade controller (paper eqs 21-38) runs on the simulated plant with this bundle, tracking "
             "the logged reference from each log's first state with a sensor model estimated from the log; the "
             f"open-loop check runs the logged command on the plant alone. Seed {validation.settings.get('seed')}.</p>",
             "<h2>Verdict per log</h2>"]
    parts += [_verdict_block(log) for log in validation.logs]
    if validation.skipped:
        parts.append("<h3>Logs not validated</h3>" + _table(["log", "reason"], [(s.path, s.reason) for s in validation.skipped], 2))
    parts.append("<h2>Warnings</h2>" + ("".join(f'<p class="warn">{_e(w)}</p>' for w in validation.warnings) or "<p>None.</p>"))
    parts += ["<h2>Figures</h2>"] + [_log_figures(log) for log in validation.logs]
    parts += ["<h3>Friction-velocity map</h3>", friction_figure(b, models, validation.logs),
              "<h3>Valve maps</h3>", valve_figure(b),
              "<h3>Predicted benefit of friction compensation</h3>", benefit_figure(validation),
              _monte_carlo_section(validation)]
    parts += ["<h2>Numbers per log</h2>"] + [_log_details(log) for log in validation.logs]
    parts += ["<h2>Parameters of the bundle</h2>", _bundle_section(b, validation.bundle_source)]
    parts.append("</body></html>")
    return "\n".join(parts)


def write_outputs(validation: Validation, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``report.html``, ``metrics.json`` and ``<log stem>.csv`` into ``out_dir`` (created if
    needed); each file atomically, other files in the folder left alone.

    Parameters
    ----------
    validation : Validation
    out_dir : str or PathLike

    Returns
    -------
    dict
        ``report``, ``metrics`` and each log's stem -> the path written.

    Raises
    ------
    ValidationError
        Two logs with the same stem (their CSVs would collide), or a stem named ``report`` /
        ``metrics``... (only the CSV names matter), or ``out_dir`` is a file.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValidationError(f"--out {out}: expected a folder, found a file")
    stems = [log.name for log in validation.logs]
    dupes = sorted({s for s in stems if stems.count(s) > 1})
    if dupes:
        raise ValidationError(f"logs: two logs named {dupes[0]!r} would write the same {dupes[0]}.csv; "
                              "expected distinct log names")
    page = render_html(validation)     # before any file is written: a failure leaves the folder as it was
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for log in validation.logs:
        written[log.name] = atomic_write_text(out / f"{log.name}.csv",
                                              log.series.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
    written["metrics"] = atomic_write_text(out / "metrics.json",
                                           json.dumps(validation.to_dict(), indent=1, allow_nan=False) + "\n")
    written["report"] = atomic_write_text(out / "report.html", page)
    return written
