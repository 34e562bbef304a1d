"""The friction-velocity map stages of ``identify friction`` (stages 2 and 4 of :mod:`.pipeline`).

Stage 2 cuts the logs into segments (:mod:`.segments`) and fits the steady ones' map (:mod:`.static`)
jointly with a force offset per log, which is then removed from that log's forces. Stage 4 re-cuts the
steady segments once the bristle transient is known (TRANSIENT_LENGTHS x Fs/sigma0 of travel skipped)
and refits the map. The delete-one-log jackknife of the map is one of the uncertainty policy's floors
(:mod:`.uncertainty_policy`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from servopneu.plant import LuGre
from servopneu.plant.errors import InputError

from .segments import Segment, Signals, find_segments
from .static import StaticFit, fit_static, friction_points
from .uncertainty_policy import MAP_PARAMETERS, MIN_JACKKNIFE_REPLICATES, MIN_MAP_DOF

#: bristle transient skipped at the start of a steady plateau, in units of g/sigma0 of travel
TRANSIENT_LENGTHS = 5.0


@dataclass(frozen=True)
class FirstMap:
    """Stage 2: the logs' signals with the force offsets removed, their segments and the map.

    Attributes
    ----------
    signals : tuple of Signals
        Per log, with the offset of ``applied`` removed from its force and friction.
    segments : list of Segment
        The segments of every log (transient skipped by half of each plateau).
    static : StaticFit
        The friction-velocity map of the steady segments.
    applied : dict
        The force offset [N] removed per log (empty with ``asymmetric``).
    """

    signals: tuple[Signals, ...]
    segments: list[Segment]
    static: StaticFit
    applied: dict[str, float]


@dataclass(frozen=True)
class FinalMap:
    """Stage 4: the map refitted with the bristle transient skipped.

    Attributes
    ----------
    segments : list of Segment
        The segments the map used (those of stage 2 where the skip left too little).
    static : StaticFit
        The map.
    directions : dict
        The fit record's map-only estimates: ``both``, and ``positive``/``negative`` with ``asymmetric``.
    offsets : dict
        Per log, the force offset removed in all: ``N``, its ``stderr_N``, ``Pa`` (N / A).
    skip : float
        The travel [m] skipped at the start of each plateau.
    """

    segments: list[Segment]
    static: StaticFit
    directions: dict[str, dict[str, Any]]
    offsets: dict[str, dict[str, float]]
    skip: float


def classify_segments(signals: Sequence[Signals], moving: Sequence[bool], skip: float | None) -> list[Segment]:
    """The segments of every log; a log without motion is one "rest" segment.

    Parameters
    ----------
    signals : the logs' signals
    moving : per log, whether it moves (more than the pipeline's MIN_MOTION)
    skip : travel [m] skipped at the start of each steady plateau (None: half of each plateau)

    Returns
    -------
    list of Segment : in log order; a break-away peak below 0.9 of the lowest steady friction, or not
        opposing its move, is marked unused
    """
    out: list[Segment] = []
    for sig, moves in zip(signals, moving):
        if not moves:
            out.append(Segment(sig.name, "rest", float(sig.t[0]), float(sig.t[-1]), False,
                               "no motion (a clamped piston or a log at rest)"))
        else:
            out += find_segments(sig, skip_distance=skip)
    steady = [abs(s.friction_mean) for s in out if s.kind == "steady"]
    if steady:
        # F_ss(v) >= Fc everywhere and a break-away peak is near Fs: a "peak" below the lowest steady
        # friction was a creep during a transient (e.g. catching up after a reversal), not a break-away
        low = 0.9 * min(steady)
        # (signed: a peak must oppose its move)
        out = [dataclasses.replace(s, used=False, reason=f"peak {abs(s.friction_mean):.3g} N below the steady "
                                   f"friction level ({min(steady):.3g} N) or not opposing the move: not a break-away")
               if s.kind == "break-away" and s.friction_mean * math.copysign(1.0, s.v_mean) < low else s
               for s in out]
    return out


def fit_first_map(signals: Sequence[Signals], moving: Sequence[bool], asymmetric: bool,
                  say: Callable[[str], None]) -> FirstMap:
    """Stage 2: segments and the friction-velocity map, the transient skipped by half of each plateau.

    Parameters
    ----------
    signals : the logs' signals; moving : per log, whether it moves
    asymmetric : no force offsets (a per-direction map absorbs an offset as asymmetry)
    say : progress, one line

    Returns
    -------
    FirstMap : where offsets were found they are removed from the signals once and the map refitted, so
        every later stage sees corrected forces (an offset biases the windows' driving force as much as
        the map)

    Raises
    ------
    InputError : too few steady segments for the map (:func:`.static.fit_static`)
    """
    segments = classify_segments(signals, moving, None)
    static = fit_static(friction_points(segments), "logs", offsets=not asymmetric)
    applied = dict(static.offsets)
    if applied:
        signals = [shifted(s, applied.get(s.name, 0.0)) for s in signals]
        segments = classify_segments(signals, moving, None)
        static = fit_static(friction_points(segments), "logs", offsets=True)
    say(f"friction: map from {len(static.points)} steady segments: Fc {static.values['Fc']:.4g} N, "
        f"Fs {static.values['Fs']:.4g} N, vs {1e3 * static.values['vs']:.3g} mm/s, "
        f"sigma2 {static.values['sigma2']:.4g} N s/m")
    return FirstMap(tuple(signals), segments, static, applied)


def fit_final_map(first: FirstMap, moving: Sequence[bool], dynamic: LuGre, asymmetric: bool) -> FinalMap:
    """Stage 4: the map again, TRANSIENT_LENGTHS x Fs/sigma0 of travel skipped on each plateau.

    Parameters
    ----------
    first : stage 2 (its signals carry the offsets removed)
    moving : per log, whether it moves
    dynamic : the windows' fit (stage 3), whose Fs/sigma0 is the bristle transient's length
    asymmetric : also fit the map per direction (reported), no offsets

    Returns
    -------
    FinalMap : stage 2's map and segments kept where the skip left too few steady segments, or cost the
        map its force offsets
    """
    skip = TRANSIENT_LENGTHS * dynamic.Fs / dynamic.sigma0
    segments = classify_segments(first.signals, moving, skip)
    try:
        static = fit_static(friction_points(segments), "logs", offsets=not asymmetric)
        if len(static.points) < len(first.static.points) and len(static.offsets) < len(first.static.offsets):
            raise InputError("the skip cost the map its force offsets")
    except InputError:
        # too little left after the skip: keep pass 1
        static, segments = first.static, first.segments
    directions = {"both": static_record(static)}
    applied, area = first.applied, first.signals[0].area
    offsets = {log: {"N": applied.get(log, 0.0) + b, "stderr_N": static.offset_stderr.get(log, 0.0),
                     "Pa": (applied.get(log, 0.0) + b) / area}
               for log, b in static.offsets.items()}
    if asymmetric:
        pts = static.points
        for label, sel in (("positive", pts["v"] > 0), ("negative", pts["v"] < 0)):
            part = pts[sel].copy()
            part["v"], part["friction"] = part["v"].abs(), part["friction"].abs()
            directions[label] = static_record(fit_static(part.reset_index(drop=True), f"logs ({label} direction)"))
    return FinalMap(segments, static, directions, offsets, skip)


def map_jackknife(points: pd.DataFrame, offsets: bool | str) -> dict[str, float]:
    """Delete-one-log jackknife stderr of the map's Fc, Fs, vs, sigma2.

    Parameters
    ----------
    points : the map's points (:func:`.static.friction_points`)
    offsets : the full fit's offset mode (refits with it)

    Returns
    -------
    dict : stderr [SI] by name; empty with fewer than MIN_JACKKNIFE_REPLICATES refits (those that fail, or
        that keep fewer than MIN_MAP_DOF degrees of freedom, are left out)
    """
    logs = list(dict.fromkeys(str(x) for x in points["log"]))
    estimates = []
    for log in logs:
        rest = points[points["log"].astype(str) != log].reset_index(drop=True)
        try:
            fit = fit_static(rest, "logs", offsets=offsets)
        except InputError:
            continue
        if fit.result.ndata - fit.result.nvarys < MIN_MAP_DOF:
            # a refit left with almost no degrees of freedom scatters by its own indeterminacy, not the data's
            continue
        estimates.append([fit.values[n] for n in MAP_PARAMETERS])
    if len(estimates) < MIN_JACKKNIFE_REPLICATES:
        return {}
    est = np.array(estimates)
    g = len(estimates)
    sd = np.sqrt((g - 1) / g * np.sum((est - est.mean(axis=0)) ** 2, axis=0))
    return {n: float(v) for n, v in zip(MAP_PARAMETERS, sd)}


def map_stderr(static: StaticFit) -> Mapping[str, float]:
    """The map's own stderr of Fc, Fs, vs, sigma2 [SI]: the larger of the linearised one and the profile
    likelihood's half-width along vs (which sees a Fs-vs valley)."""
    return {n: max(static.result[n].stderr or 0.0, static.profile_stderr.get(n, 0.0)) for n in MAP_PARAMETERS}


def shifted(sig: Signals, offset: float) -> Signals:
    """``sig`` with a force offset [N] removed from its pneumatic force and its friction."""
    if offset == 0.0:
        return sig
    return dataclasses.replace(sig, force=sig.force - offset, friction=sig.friction - offset)


def static_record(fit: StaticFit) -> dict[str, Any]:
    """The fit record's entry of one map: value, stderr and profile stderr of Fc, Fs, vs, sigma2, points."""
    return {n: {"value": fit.values[n], "stderr": fit.result[n].stderr, "profile_stderr": fit.profile_stderr.get(n)}
            for n in ("Fc", "Fs", "vs", "sigma2")} | {"points": len(fit.points)}
