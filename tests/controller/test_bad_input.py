"""Bad controller settings and references are refused with a message naming what and where;
the paper's stability conditions (46)-(48) are evaluated and reported.

Numbers of the paper's Experimental Results: sigma0 = 4500 N/m, sigma1 = 93.13 N s/m,
Fc = 32.9 N, Fs = 38.5 N; gains KD = 40, lambda = 20, Kp = 150, K = 2.22e-6; kv = 1000 s/m.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from servopneu.controller import CascadeController, PaperSine, closed_loop
from servopneu.plant import Bundle, InputError, ParameterError, StabilityWarning

GAINS = ("KD", "lam", "Kp", "K", "kv")


@pytest.fixture(scope="module")
def bundle():
    return Bundle.paper()


def m_smooth(v, kv):
    """m(v) = (2/pi) v atan(kv v) [m/s] (paper, text above eq. 23), written out independently."""
    return 2.0 / math.pi * v * math.atan(kv * v)


# ---------------------------------------------------------------------------- gains


@pytest.mark.parametrize("name", GAINS)
@pytest.mark.parametrize("value", [0.0, -1.0, -1e-9, math.nan, math.inf])
def test_nonpositive_or_nonfinite_gain_is_refused(bundle, name, value):
    """Every gain of eqs 23, 26, 27, 31 and the smoothing slope kv must be a positive finite number;
    the ParameterError names the gain and the value found."""
    with pytest.raises(ParameterError, match=rf"\b{name}\b") as info:
        CascadeController(bundle, **{name: value})
    assert str(info.value).endswith(f"found {value!r}")


@pytest.mark.parametrize("name", GAINS)
def test_non_number_gain_is_refused(bundle, name):
    for value in ("40", True, None):
        with pytest.raises(ParameterError, match=rf"\b{name}\b"):
            CascadeController(bundle, **{name: value})


def test_parameter_error_is_an_input_error():
    """The CLI maps InputError to exit status 2 (docs/reference/rig-file.md): ParameterError must be one."""
    assert issubclass(ParameterError, InputError)
    assert issubclass(ParameterError, ValueError)


@pytest.mark.parametrize("factor", [1.0, 1.5, 100.0])
def test_observer_gain_at_or_above_2_over_sigma1_names_eq46(bundle, factor):
    """Eq. 46: K < 2/sigma1 = 2/93.13 = 0.02148; K >= that is refused, naming eq. 46 and the limit."""
    limit = 2.0 / bundle.friction.sigma1
    with pytest.raises(ParameterError, match=r"eq\. 46") as info:
        CascadeController(bundle, K=limit * factor)
    assert "K" in str(info.value)
    assert f"{limit:.4g}" in str(info.value)


def test_observer_gain_just_below_2_over_sigma1_is_accepted(bundle):
    limit = 2.0 / bundle.friction.sigma1
    c = CascadeController(bundle, K=limit * (1 - 1e-9))
    assert c.K < limit


@pytest.mark.parametrize("tau", [-1e-3, -1.0, math.nan, math.inf])
def test_negative_velocity_filter_tau_is_refused(bundle, tau):
    with pytest.raises(ParameterError, match="velocity_filter_tau"):
        CascadeController(bundle, velocity_filter_tau=tau)


def test_zero_velocity_filter_tau_is_the_raw_difference(bundle):
    """tau = 0 is allowed: the raw backward difference of y."""
    assert CascadeController(bundle, velocity_filter_tau=0.0).velocity_filter_tau == 0.0


def test_negative_inverse_blend_is_refused(bundle):
    with pytest.raises(ParameterError, match="inverse_blend"):
        CascadeController(bundle, inverse_blend=-1.0)


def test_friction_compensation_must_be_a_bool(bundle):
    with pytest.raises(ParameterError, match="friction_compensation"):
        CascadeController(bundle, friction_compensation="yes")


def test_bundle_must_be_a_bundle():
    with pytest.raises(ParameterError, match="bundle"):
        CascadeController({"rig": {}})


def test_from_settings_reads_a_rig_file_controller_section(bundle):
    """docs/reference/rig-file.md [controller]: 'lambda' (the TOML key) maps to lam; values are checked as usual."""
    c = CascadeController.from_settings(bundle, {"KD": 10.0, "lambda": 5.0, "friction_compensation": False})
    assert (c.KD, c.lam, c.friction_compensation) == (10.0, 5.0, False)
    assert CascadeController.from_settings(bundle, c.settings()) == c
    with pytest.raises(ParameterError, match=r"\[controller\] lambda\b"):
        CascadeController.from_settings(bundle, {"lambda": -5.0})


# ---------------------------------------------------------------------------- references


def test_sine_leaving_the_stroke_names_time_and_value(bundle):
    """A sine of amplitude 0.6 m about 0.5 m leaves [0, 1] m: the error names the first sample outside."""
    ref = PaperSine(amplitude=0.6, omega=2.0, centre=0.5)
    t = np.arange(4000) * 1e-3
    y = 0.5 + 0.6 * np.sin(2.0 * t)
    i = int(np.argmax(y > 1.0))  # first sample above the stroke, computed independently
    with pytest.raises(InputError) as info:
        closed_loop(bundle, CascadeController(bundle), ref, 4.0, check_stability=False)
    msg = str(info.value)
    assert f"t = {t[i]:g} s" in msg, msg
    assert f"y_d = {y[i]:g} m" in msg, msg
    assert "[0, 1] m" in msg


def test_callable_reference_outside_the_stroke_names_time_and_value(bundle):
    def ref(t):
        return np.vstack([np.where(t < 0.25, 0.5, 1.2), 0 * t, 0 * t, 0 * t])

    with pytest.raises(InputError, match=r"y_d = 1\.2 m at t = 0\.25 s"):
        closed_loop(bundle, CascadeController(bundle), ref, 1.0, check_stability=False)


def test_callable_reference_below_zero_is_refused(bundle):
    with pytest.raises(InputError, match=r"y_d = -0\.1 m at t = 0 s"):
        closed_loop(bundle, CascadeController(bundle), lambda t: (t * 0 - 0.1, t * 0, t * 0, t * 0), 0.1,
                    check_stability=False)


@pytest.mark.parametrize("bad", [
    lambda t: (0 * t + 0.5, 0 * t),                      # 2 rows instead of 4
    lambda t: np.full((4, t.size + 1), 0.5),             # one time too many
    lambda t: 0.5,                                       # a scalar
])
def test_callable_with_wrong_output_shape_is_refused(bundle, bad):
    with pytest.raises(InputError, match=r"shape \(4, 100\)"):
        closed_loop(bundle, CascadeController(bundle), bad, 0.1, check_stability=False)


def test_callable_that_raises_is_reported(bundle):
    def bad(t):
        raise RuntimeError("sensor offline")

    with pytest.raises(InputError, match="RuntimeError: sensor offline"):
        closed_loop(bundle, CascadeController(bundle), bad, 0.1, check_stability=False)


def test_non_finite_reference_names_the_time(bundle):
    def bad(t):
        y = np.full_like(t, 0.5)
        y[t >= 0.05] = np.nan
        return np.vstack([y, 0 * t, 0 * t, 0 * t])

    with pytest.raises(InputError, match=r"non-finite one at t = 0\.05 s"):
        closed_loop(bundle, CascadeController(bundle), bad, 0.1, check_stability=False)


def test_unknown_reference_name_is_refused(bundle):
    with pytest.raises(InputError, match="paper-polynomial"):
        closed_loop(bundle, CascadeController(bundle), "paper-square", 0.1, check_stability=False)


@pytest.mark.parametrize("kwargs, name", [
    ({"t_end": 0.0}, "t_end"), ({"t_end": -1.0}, "t_end"), ({"t_end": math.nan}, "t_end"),
    ({"t_end": 1.0, "dt": 0.0}, "dt"), ({"t_end": 1.0, "y0": 1.5}, "y0"), ({"t_end": 1.0, "y0": -0.1}, "y0"),
])
def test_closed_loop_argument_errors(bundle, kwargs, name):
    with pytest.raises(InputError, match=name):
        closed_loop(bundle, CascadeController(bundle), "paper-polynomial", check_stability=False, **kwargs)


def test_closed_loop_needs_a_controller(bundle):
    with pytest.raises(InputError, match="controller"):
        closed_loop(bundle, {"KD": 40}, "paper-polynomial", 1.0)


# ---------------------------------------------------------------------------- stability (46)-(48)


def test_paper_gains_on_the_polynomial_warn_about_eq47(bundle):
    """With the paper's gains the polynomial's peak speed 0.984 m/s breaks (47): KD = 40 is far below
    sigma0 sigma1 (m_bar/(2 Fc) - K); the StabilityWarning names (47), the required KD and the speed."""
    with pytest.warns(StabilityWarning, match=r"\(47\)") as record:
        closed_loop(bundle, CascadeController(bundle), "paper-polynomial", 1.5)
    msg = str(record[0].message)
    assert "(46)" not in msg and "(48)" not in msg, msg
    assert "0.984 m/s" in msg, msg
    assert re.search(r"KD > 62\d\d N s/m", msg), msg


def test_no_warning_without_compensation(bundle, recwarn):
    """Conditions (46)-(48) concern the friction observer; without it nothing is claimed or warned."""
    closed_loop(bundle, CascadeController(bundle, friction_compensation=False), "paper-polynomial", 1.5)
    assert not [w for w in recwarn if issubclass(w.category, StabilityWarning)]


def test_stability_report_at_polynomial_peak_speed(bundle):
    """CascadeController.stability(v_max) at v = 0.9 * 35/32 = 0.984 m/s against an independent
    evaluation of eqs 46-48 with m_bar = m(v_max) and g at its worst case Fc (paper, Stability Analysis:
    condition (ii) must hold for every g in [Fc, Fs]; the paper's bound by Fs is not conservative)."""
    c = CascadeController(bundle)
    fr = bundle.friction
    v = 0.9 * 35 / 32
    m_bar = m_smooth(v, 1000.0)
    kd_req = fr.sigma0 * fr.sigma1 * (m_bar / (2 * fr.Fc) - 2.22e-6)
    rep = c.stability(v)
    assert rep.v_max == pytest.approx(v, rel=1e-12)
    assert rep.m_bar == pytest.approx(m_bar, rel=1e-12)
    assert rep.KD_required == pytest.approx(kd_req, rel=1e-12)
    assert 6200 < rep.KD_required < 6300  # sigma0 sigma1 = 4.19e5 N^2 s/m^2 times ~0.0149 m/s/N
    assert rep.condition_46          # K = 2.22e-6 < 2/sigma1 = 0.0215
    assert rep.condition_48          # K < m_bar/(2 Fc) = 0.0149
    assert not rep.condition_47      # KD = 40 << 6255
    assert not rep.ok


def test_stability_guaranteed_speed(bundle):
    """v_guaranteed: the speed up to which condition (ii) of the Gershgorin argument holds with g at its
    lower bound Fc: m(v) = 2 Fc (KD + sigma0 sigma1 K)/(sigma0 sigma1), about 7.06 mm/s for the paper."""
    c = CascadeController(bundle)
    fr = bundle.friction
    s0s1 = fr.sigma0 * fr.sigma1
    m_ok = 2 * fr.Fc * (40.0 + s0s1 * 2.22e-6) / s0s1
    v_ok = brentq(lambda v: m_smooth(v, 1000.0) - m_ok, 0.0, 1.0, xtol=1e-15)
    rep = c.stability(0.5)
    assert rep.v_guaranteed == pytest.approx(v_ok, rel=1e-9)
    assert rep.v_guaranteed == pytest.approx(7.06e-3, abs=0.01e-3)


def test_stability_conditions_hold_at_low_speed_and_with_large_KD(bundle):
    """At 1 mm/s the paper's gains satisfy (47); KD above the requirement at 0.984 m/s satisfies it there.
    (48) fails for a K above m_bar/(2 Fc) at low speed."""
    v = 0.984
    kd_req = CascadeController(bundle).stability(v).KD_required
    assert CascadeController(bundle).stability(1e-3).condition_47
    assert CascadeController(bundle, KD=kd_req * 1.01).stability(v).ok
    assert not CascadeController(bundle, KD=kd_req * 0.99).stability(v).condition_47
    low = CascadeController(bundle, K=1e-3).stability(1e-3)   # m(1 mm/s)/(2 Fc) = 6.1e-6
    assert not low.condition_48


def test_stability_report_is_self_consistent(bundle):
    """condition_47 must hold exactly for the speeds the report itself guarantees (v <= v_guaranteed)."""
    c = CascadeController(bundle)
    v_ok = c.stability(0.0).v_guaranteed
    for v in np.linspace(0.5 * v_ok, 2.0 * v_ok, 61):
        if abs(v - v_ok) < 1e-9 * v_ok:
            continue  # on the boundary KD equals the requirement and the strict inequality is undecided
        rep = c.stability(float(v))
        assert rep.condition_47 == (v <= v_ok), (v, rep)


def test_settings_round_trip_keeps_the_inverse_blend(bundle):
    c = CascadeController(bundle, inverse_blend=0.0)
    assert CascadeController.from_settings(bundle, c.settings()) == c


@pytest.mark.parametrize("kwargs, match", [
    ({"p0": (float("nan"), 2e5)}, r"p0\[0\]"),
    ({"p0": (-1.0, 2e5)}, r"p0\[0\]"),
    ({"p0": (1e5,)}, r"p0: expected a pair"),
    ({"t_end": 1e-4}, r"t_end: expected at least one control period"),
    ({"dt": True}, r"dt: expected a positive finite number \[s\], found True"),
    ({"y0": float("nan")}, r"y0"),
])
def test_closed_loop_rejects_bad_initial_state_and_timing(bundle, kwargs, match):
    """Bad initial pressures, a run shorter than one tick, or a boolean dt: one InputError naming it."""
    args = {"t_end": 1.0} | kwargs
    with pytest.raises(InputError, match=match):
        closed_loop(bundle, CascadeController(bundle), "paper-polynomial", check_stability=False, **args)
