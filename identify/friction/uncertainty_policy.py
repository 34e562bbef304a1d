"""What the friction standard errors cover: every threshold, floor and Type B term of ``identify friction``.

The covariance of the six LuGre parameters starts from the cluster-robust covariance of the joint fit
(:func:`.uncertainty.cluster_covariance`, clusters = logs) and is then raised where other evidence says
the data know less (:func:`friction_covariance`):

1. Type B terms in quadrature, relative to each value: the sensors' calibration (:data:`CALIBRATION`, all
   six) and the simulation-error method's own error (:data:`METHOD_UNCERTAINTY`, sigma0 and sigma1);
2. floors, each standard deviation raised to them with the correlations kept (:func:`stderr_floors`):
   the friction-velocity map's own stderr, its delete-one-log jackknife and the joint-vs-map shift for
   Fc, Fs, vs, sigma2; the windows' cluster-robust stderr with the start states profiled out (plus the
   Type B terms) for sigma0, sigma1, and for vs where the windows fitted it (plus
   :data:`WINDOW_VS_UNCERTAINTY` and the joint stage's shift); the break-away peaks' spread for Fs; on
   stiff bristles without ring-downs (:data:`SIGMA1_SAMPLES`) sigma1's own value;
3. sigma1 (and sigma0 where the sample rate resolves the ring, :data:`RINGDOWN_MIN_SAMPLES`) from
   presliding ring-downs: their own stderr plus calibration and :data:`RINGDOWN_UNCERTAINTY`, no
   correlation with the others.

Each constant says where its value comes from: a measurement (which truths, what scatter) or a
convention. ``scripts/friction_type_b.py`` measures the Type B terms on synthetic truths drawn at random
(seeded), none of which a test uses: the relative error ``e`` of an estimate and its statistical stderr
``s`` (the fit run with every Type B term zero) give the term as the root of the mean excess
``e^2 - s^2``. Only :data:`METHOD_UNCERTAINTY` has been measured so (six truths); the other Type B
terms come from the cases their comments name, some of which the tests use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from servopneu.plant import LuGre

from .uncertainty import cluster_covariance, raised_to

#: default relative calibration uncertainty of the sensors (pressure and position gain) [-], added in
#: quadrature to every relative stderr. A convention: 0.1 %, a calibrated pressure transducer's gain
#: (``identify_friction(calibration=...)`` takes the rig's own)
CALIBRATION = 1e-3
#: Type B (systematic) relative uncertainty of the simulation-error method itself [-], added in quadrature:
#: an error common to all logs (the start-state priors, the left-out chaotic windows, the force's linear
#: interpolation between samples), so no scatter between logs can reveal it. First set from the tests' own
#: truths and scripts/friction_acceptance.py: sigma0 up to ~1 % off, sigma1 up to 22 % (the stiff truth,
#: sigma2/sigma0 = 4.7 samples: +22 % in both log formats) with cluster-robust stderr of 7-8 %. Measured by
#: scripts/friction_type_b.py (seed 2026, six random truths no test uses, M 2.3-5.8 kg, sigma0 7.4e3-3.6e4
#: N/m; the five whose bristles are not stiff count): sigma0 errors -0.3 ... +8.4 % (RMS 3.8 %) against a
#: median statistical stderr of 0.6 %, a Type B term of 3.1 %: sigma0 is set to 3 %. sigma1 errors
#: -30.8 ... +7.9 % on four, their mean square below that of their statistical stderr (no excess measured;
#: two of the four were off by 1.3 and 2.6 stderr), and on the fifth sigma1 fell to zero (truth 97 N s/m),
#: a failure no Type B term describes; sigma1 keeps the 15 % set from the stiff test truth
METHOD_UNCERTAINTY: Mapping[str, float] = MappingProxyType({"sigma0": 0.03, "sigma1": 0.15})
#: Type B relative uncertainty of vs where the windows' stick-slip fitted it (the map leaving it free) [-]:
#: the plan rehearsed on the sticky rig with seeds 3-6 gave vs -6.8, +6.9, -4.5, +3.6 % with cluster-robust
#: stderr of 0.7-1 %: the scatter between data sets, which no scatter within one shows
WINDOW_VS_UNCERTAINTY = 0.07
#: Type B (systematic) relative uncertainty of the ring-down estimates [-], added in quadrature to their
#: cluster-robust stderr (which sees only the scatter within one data set): three stiff truths, 0.1 and
#: 0.3 mm steps, the other four known, sigma0 -3.7 ... +0.8 % with stderr ~1 %; sigma1 -6.4 ... +12.5 % and
#: on the sticky plan rehearsals (four seeds) -12.6 ... +8.3 %
RINGDOWN_UNCERTAINTY: Mapping[str, float] = MappingProxyType({"sigma0": 0.03, "sigma1": 0.15})
#: sigma0 is taken from the ring-downs only where the bristle period 2 pi sqrt(M/sigma0) spans at least this
#: many samples. Measured (ringdown.py): the ring-downs' sigma0 was -7.8 % off at 14 samples, -3.7 % at 27,
#: within 3.3 % from 42 up, while the joint fit's was +0.1 % at 14 samples and 18-33 % high at 89
RINGDOWN_MIN_SAMPLES = 20.0
#: below sigma2/sigma0 of this many samples the windows do not identify sigma1: sigma1 damps the bristle
#: mode within ~ (sigma1 + sigma2)/sigma0, and a stick's position then moves by ~1 um, below the position
#: noise, so only the slips' break-away timing carries it. A cut-off between measured cases: at 4.7 samples
#: (15000 N/m, 70 N s/m, 1 kHz) sigma1 came within 22 %; at 1.2 (the sticky rig) and 2.3 samples (a heavy
#: stiff truth) it scattered -70 ... +200 % between data sets. Below it the ring-downs give sigma1 where
#: the data hold them; else its stderr is :data:`UNDETERMINED_STDERR` of its value
SIGMA1_SAMPLES = 3.0
#: a parameter the data leave undetermined (the map's profile likelihood open on a side; sigma1 on stiff
#: bristles without ring-downs) gets a stderr of at least this fraction of its value [-]. A convention:
#: such a number is read by its interval, not its digits
UNDETERMINED_STDERR = 1.0
#: a stderr above this fraction of its value is reported as "poorly identifiable" with the experiment that
#: fixes it [-]. A convention (a 30 % parameter is no calibration)
POORLY_IDENTIFIABLE = 0.3
#: |correlation| of Fs and vs above which the Stribeck bump is reported as seen only below ~2 vs [-]. A
#: convention
STRONG_CORRELATION = 0.9
#: degrees of freedom the map keeps at least: with fewer, the per-log force offsets are pooled into one
#: common offset, and a jackknife refit with fewer is no replicate. A convention with a measured reason: a
#: map fitted exactly (residual zero) claims zero noise, and on a sticky truth logged at four speeds the
#: replicates left with < 2 degrees of freedom put sigma2's stderr at 104 % while its error was 2 %
MIN_MAP_DOF = 2
#: the delete-one-log jackknife of the map gives a stderr only with at least this many replicates. A
#: convention (two values are no spread)
MIN_JACKKNIFE_REPLICATES = 3
#: the break-away peaks' spread floors Fs's stderr only with at least this many peaks (break-away falls with
#: the loading rate, docs/explanation/models.md#lugre-friction-eqs-79, so their spread, not their mean's stderr,
#: is how well they locate Fs). A convention
MIN_BREAKAWAY_PEAKS = 2
#: the map's parameters (their floors come from the map), in the LuGre order
MAP_PARAMETERS = ("sigma2", "Fc", "Fs", "vs")


@dataclass(frozen=True)
class ErrorSources:
    """What the friction covariance is built from (:func:`friction_covariance`).

    Attributes
    ----------
    jacobian, residual : numpy.ndarray
        The joint fit's resolved Jacobian (n, 6) in ``x`` order (sigma0, sigma1, sigma2, Fc, Fs_excess, vs)
        and its residual (n,) at the solution.
    x : numpy.ndarray
        The joint fit's values in that order (their magnitudes scale the covariance's computation).
    clusters, fine : sequence of numpy.ndarray
        Residual indices per log (independent of each other) and per window or map point (finer).
    map_stderr : mapping
        Per map parameter, the map's own stderr: the larger of the linearised and the profile likelihood's.
    map_values, map_jackknife : mapping
        The map-only estimates and their delete-one-log jackknife stderr (empty without enough replicates).
    window_stderr : mapping
        The windows' cluster-robust stderr with the start states profiled out (sigma0, sigma1, and vs where
        the windows fitted it).
    window_vs : float
        vs [m/s] of the windows' fit (its shift from the joint one is a measured error where they fitted vs).
    ringdown_stderr : mapping
        The ring-downs' stderr of sigma1 (and sigma0) where those came from ring-downs; empty otherwise.
    breakaway_peaks : tuple of float
        |friction| [N] of every break-away peak.
    stiff_bristles : bool
        sigma2/sigma0 below :data:`SIGMA1_SAMPLES` samples and no ring-downs: sigma1 undetermined.
    """

    jacobian: np.ndarray
    residual: np.ndarray
    x: np.ndarray
    clusters: Sequence[np.ndarray]
    fine: Sequence[np.ndarray]
    map_stderr: Mapping[str, float]
    map_values: Mapping[str, float]
    map_jackknife: Mapping[str, float]
    window_stderr: Mapping[str, float]
    window_vs: float
    ringdown_stderr: Mapping[str, float] = field(default_factory=dict)
    breakaway_peaks: tuple[float, ...] = ()
    stiff_bristles: bool = False


def type_b_variances(lugre: LuGre, calibration: float) -> np.ndarray:
    """The Type B variances of the six (LuGre order) [SI^2]: calibration on all, the method on sigma0, sigma1.

    Parameters
    ----------
    lugre : the identified parameters (the terms are relative to them)
    calibration : relative calibration uncertainty of the sensors [-]

    Returns
    -------
    numpy.ndarray : (6,) ``(calibration x)^2 + (METHOD_UNCERTAINTY x)^2``
    """
    values = np.array([getattr(lugre, n) for n in lugre.names])
    method = np.array([METHOD_UNCERTAINTY.get(n, 0.0) for n in lugre.names])
    return (calibration * values) ** 2 + (method * values) ** 2


def stderr_floors(sources: ErrorSources, lugre: LuGre, calibration: float) -> np.ndarray:
    """The standard deviation each parameter is raised to at least (module docstring, point 2) [SI].

    Parameters
    ----------
    sources : the evidence (:class:`ErrorSources`)
    lugre : the identified parameters
    calibration : relative calibration uncertainty of the sensors [-]

    Returns
    -------
    numpy.ndarray : (6,) floors in the LuGre order (0 where none)
    """
    names = lugre.names
    values = np.array([getattr(lugre, n) for n in names])
    # the map's scatter between segments measures the force-level errors (pressure offsets, slow drift)
    # that the windows share but cannot see within themselves; the profile likelihood sees a Fs-vs valley
    # (the map's break-away peaks bound its Fs; the windows' break-aways do not replace them: on a sticky
    # truth logged only above 1.5 vs they agreed with the map's Fs 13 % low, stderr 1 %)
    floor = np.array([sources.map_stderr[n] if n in MAP_PARAMETERS else 0.0 for n in names])
    for n in MAP_PARAMETERS:
        # a log's points may be off the steady map (a plateau still oscillating in the Stribeck region): the
        # delete-one-log spread shows it where the residual scatter does not; and where the windows and the
        # map disagree (the model or the force balance is off) the joint estimate's shift from the map-only
        # one is a measured systematic error of either
        i = names.index(n)
        floor[i] = math.hypot(max(floor[i], sources.map_jackknife.get(n, 0.0)), getattr(lugre, n) - sources.map_values[n])
    for n, se in sources.window_stderr.items():
        if n in sources.ringdown_stderr:
            continue
        # the windows' stderr with the same Type B terms; vs (the windows fitted it, the map leaving it free)
        # also the scatter between data sets and the joint stage's shift
        i = names.index(n)
        floor[i] = math.hypot(se, math.hypot(calibration, METHOD_UNCERTAINTY.get(n, 0.0)) * values[i])
        if n == "vs":
            floor[i] = math.hypot(floor[i], WINDOW_VS_UNCERTAINTY * values[i], lugre.vs - sources.window_vs)
    if len(sources.breakaway_peaks) >= MIN_BREAKAWAY_PEAKS:
        floor[names.index("Fs")] = max(floor[names.index("Fs")], float(np.std(sources.breakaway_peaks)))
    if sources.stiff_bristles:
        # sigma1 rests on the break-away timing of a few slip windows: with the start states estimated the
        # +130-300 % bias of the measured starts is gone, but on stick-slip truths sigma1 still scatters
        # -70 ... +100 % between data sets, a spread no scatter between the logs of one data set shows
        i = names.index("sigma1")
        floor[i] = max(floor[i], UNDETERMINED_STDERR * lugre.sigma1)
    return floor


def friction_covariance(sources: ErrorSources, lugre: LuGre, calibration: float) -> np.ndarray:
    """The covariance of the six LuGre parameters (module docstring) [SI units of the names].

    Parameters
    ----------
    sources : the evidence (:class:`ErrorSources`)
    lugre : the identified parameters (LuGre order; Fs = Fc + Fs_excess of the joint fit's ``x``)
    calibration : relative calibration uncertainty of the sensors [-]

    Returns
    -------
    numpy.ndarray : (6, 6) in the LuGre order (sigma0, sigma1, sigma2, Fc, Fs, vs)
    """
    cov_x = cluster_covariance(sources.jacobian, sources.residual, sources.clusters, scale=sources.x,
                               fine=sources.fine)
    T = np.eye(6)
    T[4, 3] = 1.0     # Fs = Fc + Fs_excess
    cov = T @ cov_x @ T.T
    cov = cov + np.diag(type_b_variances(lugre, calibration))
    cov = raised_to(cov, stderr_floors(sources, lugre, calibration))
    values = np.array([getattr(lugre, n) for n in lugre.names])
    for n in sources.ringdown_stderr:
        # fitted on the ring-downs with the others held: no correlation estimated
        i = lugre.names.index(n)
        cov[i, :] = cov[:, i] = 0.0
        cov[i, i] = sources.ringdown_stderr[n] ** 2 + (calibration ** 2 + RINGDOWN_UNCERTAINTY[n] ** 2) * values[i] ** 2
    return cov


def log_clusters(logs: Sequence[tuple[str, int]], point_logs: Sequence[str], n: int) -> list[np.ndarray]:
    """Residual indices per log (the clusters of :func:`friction_covariance`): the log's window samples, then
    its map points (the joint residual's layout).

    Clusters are logs: a log's windows and map points share its slow sensor drift (pressure offsets wander
    over tens of seconds), so they are not independent of each other, while logs are.

    Parameters
    ----------
    logs : (log name, samples) per window, in the residual's order
    point_logs : the log of each map point, in the residual's order (after the windows)
    n : the residual's length (checked)

    Returns
    -------
    list of numpy.ndarray : one index array per log
    """
    by_log: dict[str, list[np.ndarray]] = {}
    start = 0
    for log, size in logs:
        by_log.setdefault(log, []).append(np.arange(start, start + size))
        start += size
    for k, log in enumerate(point_logs):
        by_log.setdefault(str(log), []).append(np.array([start + k]))
    out = [np.concatenate(v) for v in by_log.values()]
    assert sum(c.size for c in out) == n
    return out


def unit_clusters(sizes: Sequence[int], n: int) -> list[np.ndarray]:
    """Residual indices per window, then per map point (the joint residual's layout): the fine clusters.

    Parameters
    ----------
    sizes : samples per window, in the residual's order
    n : the residual's length

    Returns
    -------
    list of numpy.ndarray
    """
    bounds = np.cumsum([0] + list(sizes))
    return [np.arange(a, b) for a, b in zip(bounds[:-1], bounds[1:])] + [np.array([k]) for k in range(bounds[-1], n)]
