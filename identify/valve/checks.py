"""What the clamped-piston data must show before a valve map is fitted to them, and after.

Before the fit, per log (the physics of a closed chamber, docs/explanation/identification.md): each pressure
is its own sensor and stays between the atmosphere and the supply; with the piston clamped a chamber's
pressure rises only while the valve connects it to the supply and falls only while it vents it, so
(docs/reference/rig-file.md) a positive u fills chamber 1 and empties chamber 2, a negative u the
reverse, and the chambers turn at the valve's null, u = 0; a proportional valve's command spans at most
+-10 V about its null. Over all logs: each of the four paths needs steps at two or more amplitudes (the
opening a(u) and its dead zone) and more flow points than the largest model has parameters. After the
fit: the logs of one valve agree with the pooled map within their scatter (two valves, or a changed
supply or volume, do not). A numerical failure of the fit becomes a clear error naming the data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from servopneu.plant.rig import RigGeometry

from .. import frame_checks
from .paths import PATH_OF, group_amplitudes, path_name
from .segments import ValveDataError

if TYPE_CHECKING:  # pragma: no cover
    from .data import LogData
    from .paths import PathData

#: largest |u| about the null a proportional valve accepts [V] (MPYE class 0-10 V: +-5 V; +-10 V inputs)
COMMAND_LIMIT = 10.0
#: chamber pressures may exceed [p_atm, ps] by this share of ps - p_atm (sensor noise and offset) [-]
PRESSURE_MARGIN = 0.05
#: a settled chamber may miss the supply or the atmosphere by this share of ps - p_atm before a warning [-]
SETTLE_MARGIN = 0.025
#: samples at the end of a step over which a settled chamber's pressure is taken
SETTLED_SAMPLES = 50
#: a step's pressure change counts as a direction when it exceeds this many times the sensor noise ...
DIRECTION_NOISE = 20.0
#: ... and its |u| is at least this share of the log's largest [-]
DIRECTION_AMPLITUDE = 0.2
#: share of the pressure change [-] that may move against the sign of u before the wiring is doubted
AGAINST_SHARE = 0.25
#: the chambers turn this far [V] from u = 0 at most (dead zone and null offset of a real valve)
NULL_TOLERANCE = 1.0
#: logs whose flow at the reference point differs by more than this share disagree [-] ...
AGREEMENT = 0.05
#: ... and by more than this many standard errors of the difference
AGREEMENT_SIGMAS = 3.0
#: logs that disagree by more than this share are refused: no two valves of one type and no one valve's logs
#: differ so much; wrong chamber volumes (y inverted or in another unit) or supplies far apart do [-]
REFUSAL = 0.5


def _where(name: str) -> str:
    return f"log {name}"


def check_frame(frame: pd.DataFrame, name: str, rig: RigGeometry) -> None:
    """A log frame's signals against each other and the rig, before anything is extracted.

    Parameters
    ----------
    frame : the log (t [s], y [m], p1, p2 [Pa], u [V], optionally ps [Pa]); name : the log, for
    messages; rig : its geometry

    Raises
    ------
    ValveDataError : a signal mapped twice, a pressure outside [p_atm, ps], a unit the reader would refuse
    """
    for problem in (frame_checks.units(frame, rig), frame_checks.same_signal(frame),
                    frame_checks.pressure_range(frame, rig, margin=PRESSURE_MARGIN)):
        if problem:
            raise ValveDataError(f"{_where(name)}: {problem}")


def step_directions(frame: pd.DataFrame, log: LogData) -> pd.DataFrame:
    """Which way each chamber's pressure went in each step where it changed well above its noise (steps
    at |u| of a fifth of the log's largest or more).

    Parameters
    ----------
    frame : the log; log : what :func:`~.data.extract_log` found in it (steps, active ranges, noise)

    Returns
    -------
    DataFrame : one row per step and chamber: u [V], t0 [s], chamber, dp [Pa] (pressure change over
    the step's active range), filling (+1 where the change is the one that moves the piston towards
    larger y: chamber 1 rising or chamber 2 falling, else -1)
    """
    rows = []
    largest = max((abs(s.u) for s in log.steps), default=0.0)
    for step in log.steps:
        if abs(step.u) < DIRECTION_AMPLITUDE * largest:
            continue  # near the null a leaking spool moves the chambers towards its own equilibrium
        for chamber in (1, 2):
            rng = step.chambers.get(chamber)
            if rng is None:
                continue
            p = frame[f"p{chamber}"].to_numpy(dtype=float)
            i0, i1 = rng
            k = max(1, min(10, (i1 - i0) // 4))
            dp = float(np.mean(p[i1 - k:i1]) - np.mean(p[i0:i0 + k]))
            if abs(dp) < DIRECTION_NOISE * max(log.pressure_noise.get(f"p{chamber}", 0.0), 1.0):
                continue
            filling = int(np.sign(dp)) * (1 if chamber == 1 else -1)
            rows.append({"u": step.u, "t0": step.t0, "chamber": chamber, "dp": dp, "filling": filling})
    return pd.DataFrame(rows, columns=["u", "t0", "chamber", "dp", "filling"])


def _against(d: pd.DataFrame, null: float = 0.0) -> float:
    """Share of the pressure change moving against sign(u - null) [-]."""
    w = d["dp"].abs().to_numpy()
    bad = d["filling"].to_numpy() != np.sign(d["u"].to_numpy() - null)
    return float(w[bad].sum() / w.sum()) if w.sum() > 0 else 0.0


def _example(d: pd.DataFrame) -> str:
    """The largest step at u > 0 (else u < 0) in words: what each chamber did."""
    pos = d[d["u"] > 0]
    pick = pos if len(pos) else d
    step = pick.loc[pick["dp"].abs().idxmax()]
    same = d[(d["t0"] == step["t0"])]
    moves = [f"p{int(r.chamber)} {'rises' if r.dp > 0 else 'falls'} {abs(r.dp) / 1e5:.3g} bar"
             for r in same.sort_values("chamber").itertuples()]
    return f"at u = {step['u']:+.3g} V (t = {step['t0']:.3f} s) {' and '.join(moves)}"


def check_directions(frame: pd.DataFrame, log: LogData) -> None:
    """The chambers must move as the valve's wiring says: u > 0 fills chamber 1 and empties chamber 2.

    Parameters
    ----------
    frame : the log; log : what :func:`~.data.extract_log` found in it

    Raises
    ------
    ValveDataError : the command sign or the chamber mapping inverted, two pressures that move
        together, a command whose null is not at 0 V (a 0-10 V command without its offset), or
        pressures that do not follow the command
    """
    d = step_directions(frame, log)
    if d.empty or _against(d) <= AGAINST_SHARE:
        return
    where = _where(log.name)
    by_chamber = {c: _against(d[d["chamber"] == c]) for c in (1, 2) if (d["chamber"] == c).any()}
    steps = int(d["t0"].nunique())
    if len(by_chamber) == 2 and min(by_chamber.values()) >= 1 - AGAINST_SHARE:
        raise ValveDataError(f"{where}: positive u empties chamber 1 and fills chamber 2: {_example(d)}, and so "
                             f"{100 * _against(d):.0f} % of the pressure change in {steps} steps; the command sign or "
                             f"the chamber mapping is inverted: expected u > 0 to fill chamber 1 (check the sign of "
                             f"scale in [signals.u], and that [signals.p1] is the chamber at y = 0)")
    if len(by_chamber) == 2 and max(by_chamber.values()) >= 1 - AGAINST_SHARE \
            and min(by_chamber.values()) <= AGAINST_SHARE:
        wrong = max(by_chamber, key=by_chamber.get)
        raise ValveDataError(f"{where}: p1 and p2 rise and fall together ({_example(d)}): expected one chamber to "
                             f"fill while the other empties; chamber {wrong}'s pressure moves the wrong way: is "
                             f"[signals.p{wrong}] another sensor of chamber {3 - wrong}, or are the valve's ports crossed?")
    # the chambers may turn at another command than 0: a null offset
    u = np.sort(d["u"].unique())
    candidates = np.concatenate([[u[0] - 1.0], (u[1:] + u[:-1]) / 2, [u[-1] + 1.0]])
    against = np.array([_against(d, c) for c in candidates])
    best = float(candidates[int(np.argmin(against))])
    if against.min() <= AGAINST_SHARE and abs(best) > NULL_TOLERANCE:
        below = d[(d["u"] < best) & (d["filling"] < 0)]["u"]
        above = d[(d["u"] > best) & (d["filling"] > 0)]["u"]
        lo = float(below.max()) if len(below) else float(u[0])
        hi = float(above.min()) if len(above) else float(u[-1])
        null = 0.5 * (lo + hi)
        spec = (frame.attrs.get("signals") or {}).get("u")
        offset = float(spec.get("offset", 0.0)) if isinstance(spec, dict) else 0.0
        now = f" (it is {offset:g})" if isinstance(spec, dict) else ""
        hint = "; a 0-10 V valve has its null at 5 V" if offset == 0.0 and abs(null - 5.0) < NULL_TOLERANCE else ""
        raise ValveDataError(f"{where}: the chambers turn at u = {null:.3g} V, not at 0 V (chamber 1 empties at "
                             f"u <= {lo:.3g} V and fills at u >= {hi:.3g} V): u must be the command relative to the "
                             f"valve's null; set offset = {offset - null:.3g} in [signals.u]{now}{hint}")
    raise ValveDataError(f"{where}: the chamber pressures do not follow the command: {100 * _against(d):.0f} % of "
                         f"their change in {steps} steps goes against the sign of u ({_example(d)}); expected u > 0 "
                         f"to fill chamber 1 and empty chamber 2: check [signals.u], [signals.p1], [signals.p2]")


def check_command(log: LogData) -> None:
    """A proportional valve's command stays within +-:data:`COMMAND_LIMIT` about its null.

    Parameters
    ----------
    log : what :func:`~.data.extract_log` found in a log (its steps' commands [V])

    Raises
    ------
    ValveDataError : a step beyond the limit (names the log, the commands and the likely cause)
    """
    beyond = sorted({round(s.u, 3) for s in log.steps if abs(s.u) > COMMAND_LIMIT * (1 + 1e-3)})
    if not beyond:
        return
    shown = ", ".join(f"{v:+.3g}" for v in beyond[:4]) + (" ..." if len(beyond) > 4 else "")
    raise ValveDataError(f"{_where(log.name)}: steps at u = {shown} V about the valve's null; a proportional valve "
                         f"accepts at most +-{COMMAND_LIMIT:g} V about its null (a 0-10 V valve +-5 V): check the "
                         f"scale and offset of [signals.u]; the bundle's command range would be the logged one")


def check_log(frame: pd.DataFrame, log: LogData) -> None:
    """:func:`check_directions` and :func:`check_command` of one extracted log.

    Parameters
    ----------
    frame : the log; log : what :func:`~.data.extract_log` found in it

    Raises
    ------
    ValveDataError : as the two checks
    """
    check_directions(frame, log)
    check_command(log)


def settled_levels(frames: Sequence[pd.DataFrame], logs: Sequence[LogData], rig: RigGeometry) -> list[str]:
    """Where the chambers settle in the steps of each log's largest amplitudes: at the supply when the valve
    fills them, at the atmosphere when it vents them. Elsewhere the pressure axis of the map,
    x = (p - p_atm)/(ps - p_atm), is off: a sensor offset, a supply that is not the rig's stated one
    (no ps logged), or a lab's atmosphere away from the rig's atmospheric_pressure.

    Parameters
    ----------
    frames : the logs; logs : what :func:`~.data.extract_log` found in each; rig : their geometry

    Returns
    -------
    list of str : a warning per chamber and end that misses its end pressure by more than
    :data:`SETTLE_MARGIN` of ps - p_atm (the logs that do, the median level of each)
    """
    pa = float(rig.atmospheric_pressure)
    misses: dict[tuple[int, bool], list[tuple[str, float, float, str]]] = {}
    for frame, log in zip(frames, logs):
        ps, source = frame_checks.supply_of(frame, rig)
        amps = [abs(s.u) for s in log.steps if s.u != 0.0]
        if not amps:
            continue
        large = 0.5 * max(amps)
        levels: dict[tuple[int, bool], list[float]] = {}
        for step in log.steps:
            if abs(step.u) < large:
                continue
            for chamber in (1, 2):
                if chamber not in step.chambers:
                    continue
                rng = step.chambers[chamber]
                start = step.i0 if rng is None else rng[1]
                if step.i1 - start < SETTLED_SAMPLES:
                    continue
                p = frame[f"p{chamber}"].to_numpy(dtype=float)[step.i1 - SETTLED_SAMPLES:step.i1]
                fills = (chamber == 1) == (step.u > 0)
                levels.setdefault((chamber, fills), []).append(float(np.median(p)))
        for key, values in levels.items():
            level, end = float(np.median(values)), ps if key[1] else pa
            if abs(level - end) > SETTLE_MARGIN * (ps - pa):
                misses.setdefault(key, []).append((log.name, level, end, source))
    out = []
    for (chamber, fills), found in sorted(misses.items()):
        names = ", ".join(f"{name} {level / 1e5:.4g} bar" for name, level, _, _ in found)
        end, source = found[0][2], found[0][3]
        offset = float(np.median([level - e for _, level, e, _ in found]))
        what = (f"the supply {end / 1e5:.4g} bar ({source})" if fills
                else f"the atmosphere {end / 1e5:.4g} bar (the rig's atmospheric_pressure)")
        cause = ("a supply other than the stated one (log ps, or correct [rig] supply_pressure)" if fills
                 else "another atmosphere (set [rig] atmospheric_pressure)")
        out.append(f"chamber {chamber} settles away from {what} when the valve {'fills' if fills else 'vents'} it "
                   f"(steps at the largest amplitudes; log {names}): a p{chamber} sensor offset of about "
                   f"{offset / 1e5:+.3g} bar, or {cause}; the map's pressure axis is off by as much")
    return out


def _label(names: Sequence[str]) -> str:
    return ", ".join(names) if len(names) <= 3 else f"{names[0]} and {len(names) - 1} more"


def check_paths(points: pd.DataFrame, names: Sequence[str], degrees: Sequence[int], tolerance: float = 0.02) -> None:
    """Each path needs steps at two or more amplitudes and more points than its largest fit has parameters.

    One amplitude fixes the flow at that opening only: the opening a(u) between the dead zone and
    it, and the dead zone itself, are then not in the data (a one-step log).

    Parameters
    ----------
    points : the flow points of all logs (chamber, sign, u); names : the logs; degrees : candidate
    degrees of the pressure polynomial (the largest sets the parameter count); tolerance : amplitudes
    closer than this are one [V]

    Raises
    ------
    ValveDataError : names every path short of amplitudes or points, and what the fit needs
    """
    short = []
    for (chamber, sign) in PATH_OF:
        sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
        if sel.empty:
            continue  # the pipeline's own check names a path without data
        amps, _ = group_amplitudes(np.abs(sel["u"].to_numpy(dtype=float)), tolerance)
        need = max(degrees) + amps.size
        side = f"{path_name(chamber, sign)} (u {'>' if sign > 0 else '<'} 0)"
        if amps.size < 2:
            short.append(f"{side} has steps at {amps[0]:.3g} V only")
        elif len(sel) < need:
            short.append(f"{side} has {len(sel)} flow points (the degree-{max(degrees)} fit needs {need})")
    if short:
        raise ValveDataError(f"logs {_label(names)}: {'; '.join(short)}; the valve map needs, on each side of the "
                             f"null, steps at two or more amplitudes (the opening a(u) and its dead zone), e.g. "
                             f"0.6, 0.9, 1.5, 2.5, 5 V with a reset to the other side between them (identify plan "
                             f"writes such runs)")


def fit_failure(exc: Exception, names: Sequence[str], paths: Mapping[tuple[int, int], PathData]) -> ValveDataError:
    """A numerical failure of the fit as an error that names the logs and the data each path had.

    Parameters
    ----------
    exc : the solver's exception; names : the logs; paths : the four paths' data

    Returns
    -------
    ValveDataError : to raise
    """
    data = "; ".join(f"{d.name}: {d.p.size} points at {', '.join(f'{a:.3g}' for a in d.amplitudes)} V"
                     for d in paths.values())
    return ValveDataError(f"logs {_label(names)}: the valve map cannot be fitted to these data ({type(exc).__name__}: "
                          f"{exc}); the paths hold {data}; check the logs with 'identify inspect' and the signal "
                          f"mapping of the rig file")


def _per_log_ratio(sel: pd.DataFrame) -> tuple[float, float]:
    """Least-squares scale of the measured against the pooled flow, and its stderr from the scatter
    of the steps' own scales (a step's samples share its differentiator error, so steps are the units)."""
    qm, qf = sel["q_measured"].to_numpy(float), sel["q_fit"].to_numpy(float)
    total = float(np.sum(qf * qf))
    r = float(np.sum(qm * qf) / total)
    w, rs = [], []
    for _, s in sel.groupby("step"):
        ws = float(np.sum(s["q_fit"].to_numpy(float) ** 2))
        if ws > 0:
            w.append(ws)
            rs.append(float(np.sum(s["q_measured"].to_numpy(float) * s["q_fit"].to_numpy(float)) / ws))
    w, rs = np.array(w), np.array(rs)
    if w.size < 2:
        return r, float("inf")
    se = float(np.sqrt(np.sum(w**2 * (rs - r) ** 2) / w.sum() ** 2 * w.size / (w.size - 1)))
    return r, se


def log_agreement(points: pd.DataFrame, model: Any, names: Sequence[str], ps: float, pa: float) -> list[str]:
    """Whether the logs agree with each other about each path, measured against the pooled map.

    Per log and path the measured flow's least-squares scale against the fitted one, r; two logs
    of one valve give the same r within their scatter. Where two logs differ by more than
    :data:`AGREEMENT` and :data:`AGREEMENT_SIGMAS` standard errors, the warning names them and
    their flows at a reference point: the path's largest amplitude, half-way between p_atm and ps.

    Parameters
    ----------
    points : the fitted points (log index, chamber, sign, step, u, q_measured, q_fit [kg/s]);
    model : the fitted valve model (``mass_flow``); names : the logs by index; ps, pa : supply and
    atmospheric pressure of the map [Pa]

    Returns
    -------
    list of str : one warning naming, per path where logs disagree, the two furthest apart (or none)

    Raises
    ------
    ValveDataError : logs that disagree by more than :data:`REFUSAL` on a path
    """
    if points["log"].nunique() < 2:
        return []
    parts, worst = [], 0.0
    for (chamber, sign) in PATH_OF:
        sel = points[(points["chamber"] == chamber) & (points["sign"] == sign)]
        ratios = {int(k): _per_log_ratio(g) for k, g in sel.groupby("log") if np.sum(g["q_fit"] ** 2) > 0}
        if len(ratios) < 2:
            continue
        lo = min(ratios, key=lambda k: ratios[k][0])
        hi = max(ratios, key=lambda k: ratios[k][0])
        (r_lo, se_lo), (r_hi, se_hi) = ratios[lo], ratios[hi]
        diff, se = r_hi - r_lo, float(np.hypot(se_lo, se_hi))
        rel = diff / r_lo if r_lo > 0 else float("inf")
        if rel <= AGREEMENT or diff <= AGREEMENT_SIGMAS * se:
            continue
        u_ref = sign * float(np.max(np.abs(sel["u"].to_numpy(float))))
        p_ref = pa + 0.5 * (ps - pa)
        q = abs(float(np.asarray(model.mass_flow(chamber, np.array([p_ref]), np.array([u_ref])))[0]))
        parts.append(f"on {path_name(chamber, sign)} at u = {u_ref:+.3g} V and p{chamber} = {p_ref / 1e5:.3g} bar, "
                     f"{names[hi]} gives {1e3 * q * r_hi:.4g} g/s and {names[lo]} {1e3 * q * r_lo:.4g} g/s "
                     f"({100 * rel:.0f} % apart, {diff / se:.0f} standard errors; the pooled map "
                     f"{1e3 * q:.4g} g/s)")
        worst = max(worst, rel)
    if not parts:
        return []
    if worst > REFUSAL:
        raise ValveDataError(f"logs {_label(names)}: they disagree about the valve by up to {100 * worst:.0f} %, more "
                             f"than one valve's logs or two valves of one type do: {'; '.join(parts)}; the flows come "
                             f"from the chamber volumes, so check y in each log (its sign and unit: the clamp "
                             f"position), [rig] piston_area and dead volumes, and that the logs are of one valve at "
                             f"one supply; fit each valve's logs on their own")
    return [f"the logs disagree about the valve: {'; '.join(parts)}: two different valves, or another supply, "
            f"temperature or chamber volume in one log? The map fits them as one; fit each valve's logs on their own"]
