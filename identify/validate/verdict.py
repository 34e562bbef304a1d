"""The verdict on one validated log: which measures test the bundle, against which band, and why a
replay that differs differs.

Measures and bands (per log):

- tracking: simulated / logged tracking-error RMS in [0.85, 1.15]. When the logged error is
  within :data:`NOISE_MULTIPLE` times the position noise, that ratio compares two noise
  levels, not the model; the simulated error is then held to the same level instead
  (simulated RMS <= :data:`NOISE_MULTIPLE` x the position noise).
- closed-loop fit of p1 and p2 >= :data:`PRESSURE_FIT_MIN` (replayed sensor readings against
  the logged ones), and of the command u >= :data:`COMMAND_FIT_MIN`.
- command noise ratio (white noise of the replayed command / of the logged one) inside
  :data:`COMMAND_NOISE_RANGE`: the replayed loop passes the sensor noise to the valve with the
  gain of the loop that ran.
- 50 ms open-loop prediction of p1 and p2 (logged command, no controller) fit >=
  :data:`OPEN_LOOP_PRESSURE_FIT_MIN`, and of the distance the piston moves in each window
  (y - y at the window's start) >= :data:`OPEN_LOOP_DISPLACEMENT_FIT_MIN`: the pressures test
  the valve map, the displacement the friction and the mass.

A fit % compares a signal's residual with its spread; a signal that hardly moves above its
noise (standard deviation < :data:`NOISE_MULTIPLE` x its noise) gives no test. Independent
noise on two records of a signal whose spread is exactly that multiple of its noise already
gives 100 (1 - sqrt(2) / 3) = 53 %: the command band of 50 % is what noise alone can reach there,
while the replayed command of the right bundle and controller fits 79-97 % on the synthetic rigs
of the tests (its residual the two noise realisations, their RMS within 10 % of that).

Why a replay differs, checked in this order: the command's mapping (a logged command that fits the
replayed one only with another sign, scale or null); the open loop (the plant, no controller); then,
when the plant predicts the pressures and the closed loop does not, the controller: the
replays of the other friction-compensation setting and of the other model (``model_bundle`` /
the bundle under validation) against the logged error, else the gains, extensions and
discretisation of the controller that ran.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: tracking-error RMS band, simulated / logged [1]
TRACKING_BAND = (0.85, 1.15)
#: closed-loop pressure fit band [%]
PRESSURE_FIT_MIN = 90.0
#: closed-loop command fit band [%]
COMMAND_FIT_MIN = 50.0
#: 50 ms open-loop pressure fit band [%]: the plant predicts the pressures
OPEN_LOOP_PRESSURE_FIT_MIN = 97.0
#: 50 ms open-loop displacement fit band [%]: the plant predicts how far the piston moves (98.4-99.7 % with
#: the true parameters on the synthetic rigs of the tests, 84-86 % with the paper's friction on the sticky rig)
OPEN_LOOP_DISPLACEMENT_FIT_MIN = 95.0
#: a signal within this multiple of its noise gives no test [1]
NOISE_MULTIPLE = 3.0
#: replayed / logged command noise outside this range: the replayed loop amplifies sensor noise differently [1]
#: (1.2-1.4 with the controller that ran on the paper rig's tracking logs, 2.3-11 with doubled KD and
#: lambda or three times Kp)
COMMAND_NOISE_RANGE = (0.5, 2.0)
#: a logged command that fits the replayed one only after a line u_log = a u_sim + b with |a - 1| above this
#: [1], or |b| above this fraction of the command's spread [1], is mapped otherwise (sign, scale, null)
COMMAND_SCALE_TOLERANCE = 0.2
COMMAND_OFFSET_TOLERANCE = 0.2
#: ... and only when that line raises its fit by this much [% points]: an inverted sign or a null moved by
#: the command's spread costs 100 points and more, other gains or compensation tens
COMMAND_REMAP_GAIN = 50.0
#: command noise below this fraction of the command's spread on both sides: no noise test [1]
COMMAND_NOISE_FLOOR = 0.01

REPRODUCED, NOT_REPRODUCED, INCONCLUSIVE = "reproduced", "not reproduced", "inconclusive"


def _measure(name: str, value: float | None, unit: str, band: str, passed: bool | None,
             note: str = "") -> dict[str, Any]:
    return {"name": name, "value": value, "unit": unit, "band": band, "passed": passed, "note": note}


def shown(measure: Mapping[str, Any]) -> str:
    """``<name> <value><unit>`` of a measure (``p1 fit 98.5 %``, ``tracking RMS ratio 1.02``).

    Parameters
    ----------
    measure : dict
        One of :func:`judge`'s measures.

    Returns
    -------
    str
    """
    value, unit = measure["value"], measure["unit"]
    if value is None:
        return f"{measure['name']} –"
    if unit == "m":
        return f"{measure['name']} {1e3 * value:.3g} mm"
    if unit == "%":
        return f"{measure['name']} {value:.4g} %"
    return f"{measure['name']} {value:.3g}" + (f" {unit}" if unit else "")


def _fit_measure(name: str, fit: float | None, minimum: float, spread: float, noise: float) -> dict[str, Any]:
    band = f">= {minimum:g} %"
    if fit is None:
        return _measure(name, None, "%", band, None, "the logged signal is constant")
    if spread < NOISE_MULTIPLE * noise:
        return _measure(name, fit, "%", band, None, f"the logged signal's spread {spread:.3g} is within "
                        f"{NOISE_MULTIPLE:g}x its noise {noise:.3g} (SI): no test")
    return _measure(name, fit, "%", band, fit >= minimum)


def _mm(x: float) -> str:
    return f"{1e3 * x:.3g} mm"


def _settings_text(controller: Mapping[str, Any]) -> str:
    settings = ", ".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}"
                         for k, v in controller["settings"].items())
    return f"{controller['source']}: {settings}; its model: {controller['model']}"


def judge(where: str, tracking: Mapping[str, Any], signals: Mapping[str, Any], open_loop: Mapping[str, Any],
          noise: Mapping[str, float], spread: Mapping[str, float], controller: Mapping[str, Any], dt: float,
          alternatives: Mapping[str, float],
          command_map: Mapping[str, float | None] | None = None) -> tuple[dict[str, Any], list[str]]:
    """The verdict of one log and the warnings that explain it.

    Parameters
    ----------
    where : str
        ``"log <path>"``, for messages.
    tracking, signals, open_loop : dict
        The log's metrics (layout of :meth:`~.core.Validation.to_dict`).
    noise : dict
        White noise of ``y`` [m], ``p`` [Pa] (the sensors'), ``u`` and ``u_sim`` [V] (the logged and
        the replayed command's).
    spread : dict
        Standard deviation of the logged ``y - y_ref`` [m], ``p1``, ``p2`` [Pa] and ``u`` [V].
    controller : dict
        The log's ``controller`` record (settings, source, model).
    dt : float
        Control period [s].
    alternatives : dict
        Label (``"friction_compensation = false"``, ...) -> tracking RMS [m] of a replay with that
        one change; compared with the logged RMS when the replay as configured misses it.
    command_map : dict, optional
        ``scale`` [1], ``offset`` [V] of the least-squares line logged command ~ scale x replayed
        command + offset, and ``fit_percent`` of the logged command after it [%]: a command that fits
        only after a sign, scale or null change is mapped otherwise than the rig file says.

    Returns
    -------
    (dict, list of str)
        ``{"status", "measures": [{name, value, band, passed, note}], "reasons"}`` (``passed`` None:
        no test; ``reasons``: why not reproduced, or why inconclusive) and the warnings.
    """
    warns: list[str] = []
    reasons: list[str] = []
    rms_log, rms_sim, ratio = tracking["logged"]["rms_m"], tracking["simulated"]["rms_m"], tracking["rms_ratio"]
    lo, hi = TRACKING_BAND
    at_noise = rms_log <= NOISE_MULTIPLE * noise["y"]
    if at_noise:
        limit = NOISE_MULTIPLE * noise["y"]
        track = _measure("simulated tracking RMS", rms_sim, "m", f"<= {_mm(limit)} ({NOISE_MULTIPLE:g}x the "
                         "position noise)", rms_sim <= limit,
                         f"the logged error is at the noise level: the ratio {ratio:.3g} compares noise, not the model")
        warns.append(f"{where}: the logged tracking error (RMS {_mm(rms_log)}) is within {NOISE_MULTIPLE:g}x the "
                     f"position noise ({_mm(noise['y'])}): the RMS ratio ({ratio:.3g}) is noise, not a test; the replay "
                     f"is held to that level instead (simulated RMS {_mm(rms_sim)}, band <= {_mm(limit)})")
    else:
        track = _measure("tracking RMS ratio", ratio, "", f"{lo:g} to {hi:g}", lo <= ratio <= hi,
                         "simulated / logged tracking-error RMS")
        if not track["passed"]:
            warns.append(f"{where}: simulated tracking RMS is {100 * (ratio - 1):+.0f} % off the logged one "
                         f"(outside ±{100 * (hi - 1):.0f} %)")
    closed = [track]
    for name in ("p1", "p2"):
        m = _fit_measure(f"{name} fit", signals[name]["fit_percent"], PRESSURE_FIT_MIN,
                         spread[name], noise["p"])
        closed.append(m)
        if m["passed"] is False:
            warns.append(f"{where}: {name} fit {m['value']:.1f} % in the closed-loop replay (below "
                         f"{PRESSURE_FIT_MIN:g} %); the open-loop k-step check separates valve from friction errors")
    command = _fit_measure("u fit", signals["u"]["fit_percent"], COMMAND_FIT_MIN, spread["u"],
                           noise["u"])
    closed.append(command)
    if command["passed"] is False:
        warns.append(f"{where}: the replayed command u fits {command['value']:.1f} % against the logged one (below "
                     f"{COMMAND_FIT_MIN:g} %): the replayed controller does not issue the commands that ran")
    gain = noise["u_sim"] / noise["u"] if noise["u"] > 0 else math.inf
    g_lo, g_hi = COMMAND_NOISE_RANGE
    if max(noise["u"], noise["u_sim"]) < COMMAND_NOISE_FLOOR * spread["u"]:
        closed.append(_measure("command noise ratio", gain, "", f"{g_lo:g} to {g_hi:g}", None,
                               "both commands are smooth: no test"))
    else:
        closed.append(_measure("command noise ratio", gain, "", f"{g_lo:g} to {g_hi:g}", g_lo <= gain <= g_hi,
                               "white noise of the replayed / the logged command: the loop's gain on sensor noise"))
        if not g_lo <= gain <= g_hi:
            warns.append(f"{where}: the replayed command carries {gain:.2g}x the logged command's noise "
                         f"({noise['u_sim']:.3g} V against {noise['u']:.3g} V; band {g_lo:g} to {g_hi:g}): the "
                         "replayed loop passes sensor noise through with another gain than the one that ran")
    horizon = 1e3 * open_loop["horizon_s"]
    plant = [_fit_measure(f"{name} {horizon:.3g} ms open-loop fit", open_loop["signals"][name]["fit_percent"],
                          OPEN_LOOP_PRESSURE_FIT_MIN, spread[name], noise["p"]) for name in ("p1", "p2")]
    # a displacement is the difference of two position readings: its noise is sqrt(2) sigma_y
    plant.append(_fit_measure(f"y {horizon:.3g} ms open-loop displacement fit",
                              open_loop["signals"]["y"].get("displacement_fit_percent"), OPEN_LOOP_DISPLACEMENT_FIT_MIN,
                              spread["moved"], math.sqrt(2.0) * noise["y"]))
    measures = closed + plant
    tested = [m for m in measures if m["passed"] is not None]
    if not tested or (tested == [track] and at_noise and track["passed"]):
        status = INCONCLUSIVE
        reasons.append("the run stays within the sensors' noise (tracking error, pressures, command), and so does "
                       "the replay: that tests little; record a run that moves the piston and the pressures")
    elif all(m["passed"] for m in tested):
        status = REPRODUCED
    else:
        status = NOT_REPRODUCED
    plant_failed = [m for m in plant if m["passed"] is False]
    closed_failed = [m for m in closed if m["passed"] is False]
    fits = ", ".join(shown(m).replace(f" {horizon:.3g} ms open-loop", "").replace(" fit", "") for m in plant)
    mapped = command_map or {}
    remapped = (command["passed"] is False and mapped.get("fit_percent") is not None
                and mapped["fit_percent"] >= max(COMMAND_FIT_MIN, command["value"] + COMMAND_REMAP_GAIN)
                and (abs(mapped["scale"] - 1.0) > COMMAND_SCALE_TOLERANCE
                     or abs(mapped["offset"]) > COMMAND_OFFSET_TOLERANCE * spread["u"]))
    if remapped:
        # a wrong command mapping also spoils the open loop, which applies the logged command
        reasons.append(f"the command: the logged u is the replayed one x {mapped['scale']:.3g} "
                       f"{mapped['offset']:+.3g} V (fit {mapped['fit_percent']:.1f} % after that line, "
                       f"{command['value']:.1f} % without): the logged command's sign, scale or null differs from "
                       "what [signals.u] maps (scale, offset) or from the valve's null; the open-loop check applies "
                       "the logged command and is off for the same reason")
    elif plant_failed:
        blame = []
        if any(m is not plant[-1] for m in plant_failed):
            blame.append("the pressures point at the valve map or the chamber volumes")
        if plant[-1]["passed"] is False:
            blame.append("the position points at the friction or the moving mass")
        reasons.append(f"the plant: the {horizon:.3g} ms open-loop predictions (logged command, no controller) fit "
                       f"{fits} (bands >= {OPEN_LOOP_PRESSURE_FIT_MIN:g} % pressures, >= "
                       f"{OPEN_LOOP_DISPLACEMENT_FIT_MIN:g} % displacement): {'; '.join(blame)}")
    elif closed_failed:
        missed = ", ".join(shown(m) for m in closed_failed)
        plant_fits = all(m["passed"] is True for m in plant)
        if plant_fits:
            lead = (f"the bundle predicts the plant open loop ({horizon:.3g} ms fit {fits}, inside the bands) but not "
                    f"the closed loop ({missed})")
        else:
            lead = (f"the closed loop is not reproduced ({missed}) and the open loop is no full test on this run "
                    "(a signal within its noise): the bundle's plant and the controller are both candidates")
        fitting = {} if at_noise else {label: rms for label, rms in alternatives.items() if lo <= rms / rms_log <= hi}
        if fitting and not lo <= ratio <= hi:
            label, rms = min(fitting.items(), key=lambda kv: abs(math.log(kv[1] / rms_log)))
            reasons.append(f"{lead}: the log looks recorded with {label}: the replay with it tracks at RMS "
                           f"{_mm(rms)} against {_mm(rms_log)} logged, the replay as configured at {_mm(rms_sim)} "
                           f"({_settings_text(controller)}); give this log the rig file of the controller that "
                           "ran (a <run>.rig.toml beside it, or its own --rig)")
        else:
            reason = (f"{lead}{':' if plant_fits else ';'} the controller that ran may differ from the one replayed "
                      f"({_settings_text(controller)}; control period {1e3 * dt:.3g} ms). Check its gains against [controller], the extensions it "
                      "runs (inverse_blend, complementary_tau; 0 turns each off), its velocity filter "
                      "(velocity_filter_tau), its sample rate and discretisation, and the parameter set its "
                      "friction compensation and valve inverse ran with ([controller] model_bundle)")
            if not g_lo <= gain <= g_hi:
                reason += (f"; the replayed command carries {gain:.2g}x the logged command's noise: the gains on "
                           "sensor noise differ (KD, lambda, Kp, the velocity filter)")
            reasons.append(reason)
    warns += [f"{where}: {r}" for r in reasons if status == NOT_REPRODUCED]
    return {"status": status, "measures": measures, "reasons": reasons}, warns


def summary_line(name: str, verdict: Mapping[str, Any]) -> str:
    """The verdict in one line: ``verdict <stem>: reproduced (N measures in their bands)``,
    ``... not reproduced: <measure> <value> outside <band>; ...`` or ``... inconclusive: <reason>``.

    Parameters
    ----------
    name : str
        The log's stem.
    verdict : dict
        :func:`judge`'s verdict.

    Returns
    -------
    str
        One line (the reasons in full are among the warnings).
    """
    measures = verdict["measures"]
    untested = [m["name"] for m in measures if m["passed"] is None]
    tail = f"; no test: {', '.join(untested)}" if untested else ""
    if verdict["status"] == REPRODUCED:
        return f"verdict {name}: {REPRODUCED} ({sum(m['passed'] is True for m in measures)} measures in their bands{tail})"
    if verdict["status"] == INCONCLUSIVE:
        return f"verdict {name}: {INCONCLUSIVE}: {verdict['reasons'][0]}"
    failed = "; ".join(f"{shown(m)} outside {m['band']}" for m in measures if m["passed"] is False)
    return f"verdict {name}: {NOT_REPRODUCED}: {failed}{tail}"
