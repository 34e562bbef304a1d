"""The experiments a lab runs on a rig, simulated on a :class:`~servopneu.datasets.rigs.SyntheticRig`.

Each experiment returns a list of :class:`Run`: one log's worth of recorded signals (``frame``:
t [s], y [m], p1, p2, ps [Pa absolute], u [V], and y_ref [m] where a controller tracked a
reference), the ``experiment`` record written into the log (kind, parameters, and the truth
needed to check identification later), and the true signals before the sensors (``truth``).

- :func:`valve_steps` — piston clamped (y' = 0, known chamber volumes), voltage steps on both
  sides of the null, each after a reset step of the opposite sign, so that every step sweeps
  chamber 1 from about atmosphere to supply and chamber 2 from supply to atmosphere (u > 0),
  or the reverse (u < 0): the data for q_m = V/(r R T) dp/dt (docs/explanation/models.md#valve-mass-flow, paper eq. 2 with y' = 0).
- :func:`motion_runs` — the lab's cascade controller (nominal parameters, friction compensation
  off) tracking constant-velocity ramps out and back across the stroke, one log per speed:
  the friction-velocity map F_ss(v) = g(v) sign v + sigma2 v (docs/explanation/models.md#lugre-friction-eqs-79, eqs 7-9 at steady state).
- :func:`presliding_runs` — slow sub-millimetre sines: bristle deflection well below Fs/sigma0,
  data for sigma0 and sigma1.
- :func:`tracking_runs` — the paper's polynomial (eqs 55-56) and sine references, with and
  without friction compensation, with the controller settings for validation to replay.

Every run is seeded by its name: :func:`~servopneu.controller.loop.stream_seed` (``seed``, the run's log name), so a run's noise
depends only on the master seed and what the run is, not on which other runs or experiments
are made beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from servopneu.controller import CascadeController, Reference, closed_loop
from servopneu.controller.loop import check_seed, stream_seed
from servopneu.controller.references import RampReference, SlowSine, StepTrain, make_reference
from servopneu.plant import simulate
from servopneu.plant.errors import InputError
from servopneu.plant.json_values import json_ready
from servopneu.plant.parameters import check_number
from servopneu.plant.signals import SAMPLE_PERIOD
from servopneu.plant.simulator import DEFAULT_MAX_STEP

from .rigs import SyntheticRig, get_rig

#: 12 speeds log-spaced from 2 mm/s to 0.5 m/s [m/s]
DEFAULT_SPEEDS: tuple[float, ...] = tuple(float(v) for v in np.round(np.geomspace(0.002, 0.5, 12), 6))
DEFAULT_VALVE_AMPLITUDES: tuple[float, ...] = (0.4, 0.7, 1.2, 2.0, 3.2, 5.0)
#: catch-up distance after a reversal in units of the nominal lag F_ss(v)/(KD lambda) (motion runs)
_CATCH_UP_FACTOR = 3.0
TRUTH_COLUMNS = ("t", "y", "v", "p1", "p2", "z", "u")


@dataclass(frozen=True, eq=False)
class Run:
    """One recorded run.

    name : file stem of its log; frame : the logged signals (t [s], y [m], p1, p2, ps [Pa],
    u [V], y_ref [m] where present); experiment : the record stored in the log
    (``servopneu.experiment``); truth : true signals before the sensors (t, y, v, p1, p2, z, u,
    and for closed-loop runs friction [N], y_ref, v_ref, F_hat).
    """

    name: str
    frame: pd.DataFrame
    experiment: dict[str, Any]
    truth: pd.DataFrame

    @property
    def duration(self) -> float:
        """Logged duration [s]."""
        return float(self.frame["t"].iloc[-1] + SAMPLE_PERIOD) if len(self.frame) else 0.0


def _distinct_names(runs: list[Run], where: str) -> list[Run]:
    """The runs, if their names (log names and seed streams) are distinct."""
    seen: set[str] = set()
    for run in runs:
        if run.name in seen:
            raise InputError(f"{where}: two runs would both be {run.name!r} (same log, same noise); "
                             f"expected distinct values")
        seen.add(run.name)
    return runs


def _int_seed(seq: np.random.SeedSequence) -> int:
    return int(seq.generate_state(1)[0])


def _record(rig: SyntheticRig, kind: str, seed: int, run_index: int, **parameters: Any) -> dict[str, Any]:
    """The experiment record common to all kinds. The truth is not in it: it stays beside the data
    set (``truth.json``) and in ``Run.truth``, so that code reading a log cannot recover it."""
    described = rig.to_dict()
    return {"kind": kind, "rig": rig.name, "seed": int(seed),
            "run_index": run_index, "sample_period": SAMPLE_PERIOD, **parameters,
            "sensors": described["sensors"]}


def _positive(name: str, value: Any, unit: str) -> float:
    return check_number(name, value, unit, lower=0.0, lower_open=True)


# --- valve steps ----------------------------------------------------------------------------------

def _hold_until_settled(truth: Any, u: float, y_clamp: float, state: tuple[float, float],
                        targets: tuple[float, float], tol: float, margin: float, min_hold: float,
                        max_hold: float) -> tuple[pd.DataFrame, tuple[float, float], int | None]:
    """Hold command u [V] on the clamped piston from chamber pressures ``state`` [Pa] until both are
    within tol (relative) of ``targets`` [Pa], then ``margin`` [s] more (at least ``min_hold``, at
    most ``max_hold`` [s]). Returns the held samples, the pressures after them, and the sample
    index at which they settled (None if they did not within max_hold)."""
    dt = SAMPLE_PERIOD
    n_max = int(round(max_hold / dt))
    frame = simulate(truth, np.full(n_max + 1, u), dt, y0=y_clamp, p0=state, clamp=True)
    p1, p2 = frame["p1"].to_numpy(), frame["p2"].to_numpy()
    ok = (np.abs(p1 - targets[0]) <= tol * targets[0]) & (np.abs(p2 - targets[1]) <= tol * targets[1])
    k_settle = int(np.argmax(ok)) if ok.any() else None  # pressures are monotone under a held command
    n_hold = n_max if k_settle is None else \
        min(n_max, max(int(round(min_hold / dt)), k_settle + int(round(margin / dt))))
    return frame.iloc[:n_hold], (float(p1[n_hold]), float(p2[n_hold])), k_settle


def valve_steps(
    rig: SyntheticRig | str,
    clamp_positions: Sequence[float] = (0.25, 0.75),
    amplitudes: Sequence[float] = DEFAULT_VALVE_AMPLITUDES,
    seed: int = 0,
    *,
    reset_amplitude: float = 5.0,
    settle_tolerance: float = 0.005,
    margin: float = 0.2,
    min_hold: float = 0.3,
    max_hold: float = 15.0,
    lead: float = 0.2,
) -> list[Run]:
    """Blocked-piston valve steps, one log per clamp position [m] (kind ``"valve-step"``).

    For each amplitude, ascending, and each sign: a reset step to -sign * reset_amplitude [V], then the step
    to sign * amplitude. Each is held, as an automated test bench does, until both chamber pressures are
    within ``settle_tolerance`` (relative) of where that command drives them (supply for the charging
    chamber, atmosphere for the discharging one), then ``margin`` [s] more; at least ``min_hold`` [s], at
    most ``max_hold`` [s] (a step that does not settle is recorded with ``t_settled = None``). The log
    starts with ``lead`` [s] at u = 0 with both chambers at the mean of supply and atmosphere.

    Parameters
    ----------
    rig : a :class:`SyntheticRig` or a ``RIGS`` name; seed : master seed (noise stream per log name)
    clamp_positions : piston positions [m], inside the stroke; amplitudes : step amplitudes [V], all
        beyond the 0.2 V dead zone, within the command range; reset_amplitude : [V]
    settle_tolerance : relative [-]; margin, min_hold, max_hold, lead : [s]

    Returns
    -------
    list of Run : ``experiment["steps"]`` lists every command: u [V], role ("reset"/"step"), t_start,
        t_end, t_settled [s] and the end pressures p1_target, p2_target [Pa]

    Raises
    ------
    InputError : an unknown rig, a bad seed, amplitude or clamp position, or two clamp positions
        that give the same log name.
    """
    rig = get_rig(rig)
    check_seed(seed)
    truth = rig.truth
    geo = truth.rig
    ps, pa = geo.supply_pressure, geo.atmospheric_pressure
    op = truth.valve.opening
    dead = max([abs(u) for u, a1, a2 in zip(op.u, op.chamber_1, op.chamber_2) if a1 == 0.0 and a2 == 0.0] or [0.0])
    u_max = max(abs(v) for v in truth.valve.command_range)
    amps = [check_number("valve step amplitude", a, "V", lower=dead, upper=u_max, lower_open=True)
            for a in list(amplitudes) + [reset_amplitude]]
    amps, reset_amplitude = amps[:-1], amps[-1]
    dt = SAMPLE_PERIOD
    runs = []
    for index, y_clamp in enumerate(clamp_positions):
        y_clamp = check_number("clamp position", y_clamp, "m", lower=0.0, upper=geo.stroke, lower_open=True,
                               upper_open=True)
        name = f"valve-clamp-{y_clamp * 1e3:03.0f}mm"
        p_mid = 0.5 * (ps + pa)
        state = (p_mid, p_mid)
        pieces = [simulate(truth, np.zeros(int(round(lead / dt))), dt, y0=y_clamp, p0=state, clamp=True)]
        commands: list[tuple[float, str]] = []
        for a in sorted(amps):
            for sign in (1.0, -1.0):
                commands += [(-sign * reset_amplitude, "reset"), (sign * a, "step")]
        steps = []
        t_now = lead
        for u, role in commands:
            targets = (ps, pa) if u > 0 else (pa, ps)
            piece, state, k_settle = _hold_until_settled(truth, u, y_clamp, state, targets, settle_tolerance,
                                                         margin, min_hold, max_hold)
            pieces.append(piece)
            t_end = t_now + len(piece) * dt
            steps.append({"u": u, "role": role, "t_start": round(t_now, 9), "t_end": round(t_end, 9),
                          "t_settled": None if k_settle is None else round(t_now + k_settle * dt, 9),
                          "p1_target": targets[0], "p2_target": targets[1]})
            t_now = t_end
        true = pd.concat([p[list(TRUTH_COLUMNS)] for p in pieces], ignore_index=True)
        true["t"] = np.arange(len(true)) * dt
        logged = rig.apply(true[["t", "y", "p1", "p2", "u"]], np.random.default_rng(stream_seed(seed, name)))
        experiment = _record(rig, "valve-step", seed, index, clamp_position=y_clamp, amplitudes=sorted(amps),
                             reset_amplitude=float(reset_amplitude), settle_tolerance=float(settle_tolerance),
                             chamber_volumes=list(geo.volumes(y_clamp)), steps=steps)
        runs.append(Run(name, logged[["t", "y", "p1", "p2", "ps", "u"]], experiment, true))
    return _distinct_names(runs, "clamp positions")


# --- closed-loop experiments ----------------------------------------------------------------------

def _closed_loop_run(rig: SyntheticRig, name: str, kind: str, reference: Reference, t_end: float,
                     compensation: bool, seed: int, index: int, y0: float | None = None,
                     max_step: float = DEFAULT_MAX_STEP, **parameters: Any) -> Run:
    """The lab's cascade controller (on ``rig.controller_bundle``) tracking ``reference`` on the truth;
    its noise from the stream named ``name`` (the controller's sensors, then the recorder's);
    ``max_step`` [s]: the plant's internal step (recorded as ``plant_max_step`` when not the default)."""
    max_step = _positive("max_step", max_step, "s")
    if max_step != DEFAULT_MAX_STEP:
        parameters["plant_max_step"] = max_step
    controller = CascadeController(rig.controller_bundle, friction_compensation=compensation)
    cl_seed, log_seed = stream_seed(seed, name).spawn(2)
    log_rng = np.random.default_rng(log_seed)
    n = int(round(t_end / SAMPLE_PERIOD))
    offsets, supply_offset = rig.sensors.closed_loop_offsets(np.arange(n) * SAMPLE_PERIOD, log_rng)
    result = closed_loop(rig.truth, controller, reference, t_end, SAMPLE_PERIOD, rig.sensors.closed_loop_noise(),
                         _int_seed(cl_seed), y0=y0, check_stability=False, sensor_offsets=offsets,
                         max_step=max_step)
    logged = rig.sensors.log_closed_loop(result, rig.truth.rig.supply_pressure, log_rng, supply_offset)
    v_max = float(np.max(np.abs(result["v_ref"].to_numpy())))
    model = rig.controller_bundle.to_dict()
    model.pop("provenance", None)
    experiment = _record(rig, kind, seed, index, reference=reference.name, duration=float(t_end), **parameters,
                         controller=controller.settings(), controller_model=model,
                         stability=json_ready(asdict(controller.stability(v_max)), "stability"))
    truth = result[["t", "y", "v", "p1", "p2", "z", "u", "friction", "y_ref", "v_ref", "F_hat"]].copy()
    return Run(name, logged, experiment, truth)


def motion_runs(
    rig: SyntheticRig | str,
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    seed: int = 0,
    *,
    span: tuple[float, float] = (0.1, 0.9),
    cruise_time: float = 10.0,
    lag_distance: float = 0.05,
    max_accel: float = 2.0,
    min_accel_time: float = 0.2,
    hold: float = 1.0,
    lead: float = 0.5,
    max_step: float = DEFAULT_MAX_STEP,
) -> list[Run]:
    """Constant-velocity runs for the friction-velocity map, one log per speed [m/s] (kind ``"motion"``).

    A lab scripts one recorded run per speed: out and back across the stroke under the cascade
    controller (``rig.controller_bundle``, friction compensation off: friction is not yet
    identified), on a :class:`RampReference`; both directions in one log share the history a
    reversal gives. The move is centred in ``span`` [m]. Acceleration time:
    max(min_accel_time, 2.1875 v / max_accel) [s] (2.1875 = peak of ds/dtau, so the reference
    acceleration stays below max_accel [m/s^2]).

    Without compensation the loop is a spring of KD lambda = 800 N/m (eqs 26-27): the piston
    lags the reference by about F_ss(v) / (KD lambda) (4.6 cm at low speed, 10 cm at 0.5 m/s on
    the paper's rig), and after a reversal must first unwind about twice that. The lab plans
    with its nominal model: each move is longer than ``cruise_time`` [s] at speed needs by the
    catch-up distance 3 F_ss,nominal(v) / (KD lambda) + ``lag_distance`` [m] (a margin),
    capped by the span. ``experiment["segments"]`` gives each move's direction, nominal speed
    and times: the reference's constant-velocity part is [t_cruise_start, t_cruise_end], and
    the lab's measuring window [t_measure_start, t_cruise_end] starts after the catch-up (at
    most 90 % into the cruise). On the paper's rig the true velocity there is within 1.5 % of
    nominal on average (tests/datasets/test_experiments.py). The friction still carries
    whatever the piston does (stick-slip where the rig has it): identification should
    check for steady velocity itself.

    Parameters
    ----------
    rig : a :class:`SyntheticRig` or a ``RIGS`` name; seed : master seed (noise stream per log name)
    speeds : nominal speeds [m/s], positive; span : [low, high] [m] within the stroke
    cruise_time : [s]; lag_distance : margin [m]; max_accel : [m/s^2]; min_accel_time : [s]
    hold, lead : rest at each waypoint and before the first move [s] (:class:`RampReference`)
    max_step : the plant simulation's internal step [s] (default the simulator's; finer to tell a
        method's error from the synthetic plant's integration error)

    Returns
    -------
    list of Run : one per speed, ``experiment["segments"]`` as above

    Raises
    ------
    InputError : an unknown rig, a bad seed, span or speed, a span too short to accelerate and brake,
        or two speeds that give the same log name.
    """
    rig = get_rig(rig)
    check_seed(seed)
    lo, hi = (float(s) for s in span)
    if not 0.0 <= lo < hi <= rig.truth.rig.stroke:
        raise InputError(f"span: expected 0 <= low < high <= {rig.truth.rig.stroke:g} m, found {span!r}")
    speeds = [_positive("speed", v, "m/s") for v in speeds]
    runs = []
    stiffness = CascadeController(rig.controller_bundle).KD * CascadeController(rig.controller_bundle).lam
    for index, v in enumerate(speeds):
        ta = max(min_accel_time, 2.1875 * v / max_accel)
        # what the lab plans from its nominal model: after a reversal the uncompensated loop unwinds
        # about twice the lag F_ss(v)/(KD lambda), a bit more with the nominal-acceleration feed-forward
        catch_up = _CATCH_UP_FACTOR * float(rig.controller_bundle.friction.steady_state(v)) / stiffness + lag_distance
        travel = min(hi - lo, v * (cruise_time + ta) + catch_up)
        if travel < v * ta:
            raise InputError(f"speed {v:g} m/s: the span {lo:g}-{hi:g} m is too short to accelerate and brake")
        mid = 0.5 * (lo + hi)
        a, b = mid - travel / 2, mid + travel / 2
        ref = RampReference((a, b, a), v, ta, hold=hold, lead=lead)
        segments = ref.segments()
        for seg in segments:  # the lab's measuring window: after the piston has caught up
            cruise = seg["t_cruise_end"] - seg["t_cruise_start"]
            seg["t_measure_start"] = seg["t_cruise_start"] + min(catch_up / v, 0.9 * cruise)
        runs.append(_closed_loop_run(
            rig, f"motion-{v * 1e3:07.2f}mm_s".replace(".", "p"), "motion", ref, ref.duration, False, seed, index,
            y0=a, max_step=max_step, speed=v, speeds=speeds, accel_time=ta, travel=travel, waypoints=[a, b, a],
            segments=segments))
    return _distinct_names(runs, "speeds")


def presliding_runs(
    rig: SyntheticRig | str,
    amplitudes: Sequence[float] = (1e-3, 1e-2, 3e-2),
    frequencies: Sequence[float] = (0.1, 0.25, 0.5),
    seed: int = 0,
    *,
    centre: float = 0.5,
    cycles: float = 2.0,
    lead: float = 1.0,
    max_step: float = DEFAULT_MAX_STEP,
    step_amplitudes: Sequence[float] = (),
    step_rise: float = 0.02,
    step_hold: float = 0.6,
    steps: int = 16,
) -> list[Run]:
    """Slow small sines of ``amplitudes`` [m] at ``frequencies`` [Hz] about ``centre`` [m], one log per
    pair (kind ``"presliding"``): the data for sigma0 (stiffness) and sigma1 (damping); and one log of
    position steps per ``step_amplitudes`` [m] (a :class:`~servopneu.controller.references.StepTrain` of
    ``steps`` steps up and back, ``step_rise`` [s], ``step_hold`` [s]; ``identify plan``'s presliding
    steps), whose ring-downs carry sigma1 on stiff bristles.

    The cascade controller (compensation off) tracks a :class:`SlowSine` for ``cycles`` periods
    after ``lead`` [s] at rest. Without an integrator the loop is a spring (KD lambda = 800 N/m,
    eqs 26-27 at rest, softened to about 650 N/m by the nominal-acceleration feed-forward) in
    series with the bristles. On the paper's rig 1, 10, 30 mm give friction peaks of about 3 %,
    29 %, 79 % of Fs: no break-away, but at 30 mm the bristles deflect to ~0.8 Fs/sigma0 and the
    motion is mostly plastic, not elastic. On the sticky rig (sigma0 = 1e5 N/m) a 1 mm run moves
    the piston only tens of micrometres (1-3 ADC steps), too little for sigma0. Sub-millimetre
    amplitudes leave the friction below the
    pressure sensors' resolution (A * 300 Pa = 0.13 N). The true friction is in ``Run.truth``.

    Parameters
    ----------
    rig : a :class:`SyntheticRig` or a ``RIGS`` name; seed : master seed (noise stream per log name)
    amplitudes : [m], positive; frequencies : [Hz], positive; centre : [m]
    cycles : periods per run [-]; lead : rest before the sine [s]
    max_step : the plant simulation's internal step [s] (as in :func:`motion_runs`)
    step_amplitudes : [m], positive (default none); step_rise, step_hold : [s]; steps : per log

    Returns
    -------
    list of Run : one per (amplitude, frequency) pair

    Raises
    ------
    InputError : an unknown rig, a bad seed, amplitude or frequency, or two pairs that give the same
        log name.
    """
    rig = get_rig(rig)
    check_seed(seed)
    pairs = [(_positive("amplitude", a, "m"), _positive("frequency", f, "Hz")) for a in amplitudes for f in frequencies]
    runs = []
    for index, (amp, freq) in enumerate(pairs):
        ref = SlowSine(centre, amp, freq, lead)
        t_end = lead + cycles / freq
        runs.append(_closed_loop_run(
            rig, f"presliding-{amp * 1e6:04.0f}um-{freq * 1e3:04.0f}mHz", "presliding", ref, t_end, False, seed, index,
            y0=centre - amp, max_step=max_step, amplitude=amp, frequency=freq, centre=centre, cycles=cycles, lead=lead))
    for amp in step_amplitudes:
        ref = StepTrain(centre, _positive("step amplitude", amp, "m"), step_rise, step_hold, steps, lead)
        runs.append(_closed_loop_run(
            rig, f"presliding-steps-{amp * 1e6:04.0f}um", "presliding", ref, ref.duration + 0.5, False, seed,
            len(runs), y0=centre, max_step=max_step, test="steps", amplitude=amp, rise=step_rise, hold=step_hold,
            steps=steps, centre=centre, lead=lead))
    return _distinct_names(runs, "amplitudes and frequencies")


def tracking_runs(
    rig: SyntheticRig | str,
    references: Sequence[str] = ("paper-polynomial", "paper-sine"),
    compensation: Sequence[bool] = (False, True),
    seed: int = 0,
    *,
    duration: float = 16.0,
) -> list[Run]:
    """The paper's closed-loop tracking runs (kind ``"tracking"``), one log per reference and setting.

    Parameters
    ----------
    rig : a :class:`SyntheticRig` or a ``RIGS`` name; seed : master seed (noise stream per log name)
    references : "paper-polynomial" (eqs 55-56, normalised to 0.05 -> 0.95 m) and/or "paper-sine"
        (0.45 m at 2 rad/s about mid-stroke)
    compensation : friction compensation off/on; duration : [s]

    Returns
    -------
    list of Run : ``experiment["controller"]`` holds ``controller.settings()`` (KD, lambda, Kp,
        K, kv, velocity_filter_tau, friction_compensation) and ``controller_model`` the bundle the
        controller ran on, so that validation can replay the run; ``stability`` the paper's
        conditions 46-48 at the reference's peak speed (the paper's gains do not satisfy them all:
        that is recorded, not warned).

    Raises
    ------
    InputError : an unknown rig or reference, a bad seed or duration, or a repeated combination.
    """
    rig = get_rig(rig)
    check_seed(seed)
    duration = _positive("duration", duration, "s")
    combos = [(r, bool(c)) for r in references for c in compensation]
    runs = []
    for index, (name, comp) in enumerate(combos):
        ref = make_reference(name, rig.truth.rig.stroke)
        runs.append(_closed_loop_run(rig, f"tracking-{ref.name}-{'comp' if comp else 'nocomp'}", "tracking", ref,
                                     duration, comp, seed, index))
    return _distinct_names(runs, "references and compensation")
