"""The simulated lab experiments (datasets/experiments.py)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from servopneu.controller import CascadeController
from servopneu.datasets.experiments import (
    DEFAULT_SPEEDS,
    RampReference,
    SlowSine,
    motion_runs,
    presliding_runs,
    tracking_runs,
    valve_steps,
)
from servopneu.datasets.rigs import get_rig
from servopneu.plant.errors import InputError

LOGGED = ["t", "y", "p1", "p2", "ps", "u"]


def _derivative_check(ref, t_end: float) -> None:
    t = np.arange(0.0, t_end, 1e-4)
    out = ref.evaluate(t)
    for k in range(3):  # each row is the time derivative of the one above (central differences)
        num = np.gradient(out[k], t)
        scale = max(np.max(np.abs(out[k + 1])), 1e-12)
        assert np.max(np.abs(num - out[k + 1])) < 1e-3 * scale + 1e-9, k
    # y_d, v_d, a_d and jerk have no jumps bigger than one sample's change
    for k in range(3):
        assert np.max(np.abs(np.diff(out[k]))) < 1e-4 * np.max(np.abs(out[k + 1])) * 1.01 + 1e-12, k


def test_ramp_reference_is_smooth_and_reaches_its_waypoints():
    ref = RampReference((0.1, 0.9, 0.1), speed=0.5, accel_time=0.55, hold=1.0, lead=0.5)
    _derivative_check(ref, ref.duration)
    segs = ref.segments()
    assert [s["direction"] for s in segs] == [1.0, -1.0]
    y = ref.evaluate(np.array([0.0, segs[0]["t_end"], segs[1]["t_end"], ref.duration]))
    np.testing.assert_allclose(y[0], [0.1, 0.9, 0.1, 0.1], atol=1e-12)
    mid = 0.5 * (segs[0]["t_cruise_start"] + segs[0]["t_cruise_end"])
    assert ref.evaluate(mid)[1, 0] == pytest.approx(0.5, rel=1e-12)
    assert np.max(np.abs(ref.evaluate(np.arange(0, ref.duration, 1e-3))[2])) <= 2.1875 * 0.5 / 0.55 * (1 + 1e-9)
    with pytest.raises(InputError, match="shorter than"):
        RampReference((0.1, 0.11), speed=0.5, accel_time=0.5)


def test_slow_sine_starts_at_rest():
    ref = SlowSine(0.5, 1e-3, 0.5, lead=1.0)
    out = ref.evaluate(np.array([0.0, 0.99]))
    np.testing.assert_allclose(out[0], 0.499)
    np.testing.assert_array_equal(out[1:], 0.0)
    t = np.arange(1.0, 5.0, 1e-4)
    out = ref.evaluate(t)
    np.testing.assert_allclose(np.gradient(out[0], t)[1:-1], out[1][1:-1], atol=1e-3 * 1e-3 * np.pi)


@pytest.fixture(scope="module")
def valve_runs():
    return valve_steps("paper", clamp_positions=(0.25, 0.75), amplitudes=(0.7, 5.0), seed=11)


def test_valve_logs_are_clamped(valve_runs):
    rig = get_rig("paper")
    for run, clamp in zip(valve_runs, (0.25, 0.75)):
        assert list(run.frame.columns) == LOGGED
        assert run.experiment["kind"] == "valve-step" and run.experiment["clamp_position"] == clamp
        np.testing.assert_array_equal(run.truth["y"], clamp)
        np.testing.assert_array_equal(run.truth["v"], 0.0)
        y = run.frame["y"].to_numpy()
        # y is constant up to sensor noise: mean within 3 sigma/sqrt(N) + lsb/2, spread = noise (+ quantisation)
        assert abs(y.mean() - clamp) < 3 * rig.sensors.position_std / np.sqrt(y.size) + rig.sensors.position_lsb / 2
        assert np.std(y) == pytest.approx(np.hypot(rig.sensors.position_std, rig.sensors.position_lsb / np.sqrt(12)),
                                          rel=0.05)
        assert np.max(np.abs(y - clamp)) < 6 * rig.sensors.position_std


def test_valve_steps_sweep_the_whole_pressure_range(valve_runs):
    ps, pa = 7.0e5, 101_325.0
    for run in valve_runs:
        for name in ("p1", "p2"):
            p = run.frame[name].to_numpy()  # logged, with noise
            assert p.min() < pa + 2e3 and p.max() > ps - 2e3, name
        steps = [s for s in run.experiment["steps"] if s["role"] == "step"]
        assert sorted({abs(s["u"]) for s in steps}) == [0.7, 5.0]
        assert {np.sign(s["u"]) for s in steps} == {-1.0, 1.0}
        t = run.truth["t"].to_numpy()
        for s in steps:
            start = np.searchsorted(t, s["t_start"] - 1e-9)
            p1, p2 = run.truth["p1"].to_numpy()[start], run.truth["p2"].to_numpy()[start]
            # the reset left each chamber at the far end of what this step drives it to
            far = (pa, ps) if s["u"] > 0 else (ps, pa)
            assert p1 == pytest.approx(far[0], rel=0.01) and p2 == pytest.approx(far[1], rel=0.01), s


def test_valve_steps_settle_where_physics_says(valve_runs):
    """Charging chamber -> supply, discharging chamber -> atmosphere, within 1 %, at the end of each step."""
    ps, pa = 7.0e5, 101_325.0
    for run in valve_runs:
        t = run.truth["t"].to_numpy()
        for s in run.experiment["steps"]:
            end = np.searchsorted(t, s["t_end"] - 1e-9) - 1
            p1, p2 = run.truth["p1"].to_numpy()[end], run.truth["p2"].to_numpy()[end]
            if s["u"] > 0:   # chamber 1 charges, chamber 2 discharges
                assert p1 == pytest.approx(ps, rel=0.01) and p2 == pytest.approx(pa, rel=0.01), s
            else:
                assert p1 == pytest.approx(pa, rel=0.01) and p2 == pytest.approx(ps, rel=0.01), s
            assert s["t_settled"] is not None and s["t_start"] < s["t_settled"] + 1e-9 <= s["t_end"] + 1e-9


def test_valve_steps_settle_on_the_iso_valve_rig_too():
    (run,) = valve_steps("iso-valve", clamp_positions=(0.5,), amplitudes=(1.5,), seed=2)
    t, p1, p2 = (run.truth[c].to_numpy() for c in ("t", "p1", "p2"))
    for s in run.experiment["steps"]:
        end = np.searchsorted(t, s["t_end"] - 1e-9) - 1
        hi, lo = (p1[end], p2[end]) if s["u"] > 0 else (p2[end], p1[end])
        assert hi == pytest.approx(7.0e5, rel=0.01) and lo == pytest.approx(101_325.0, rel=0.01)


def test_valve_steps_are_seeded(valve_runs):
    again = valve_steps("paper", clamp_positions=(0.25,), amplitudes=(0.7, 5.0), seed=11)[0]
    pd.testing.assert_frame_equal(again.frame, valve_runs[0].frame)
    other = valve_steps("paper", clamp_positions=(0.25,), amplitudes=(0.7, 5.0), seed=12)[0]
    assert not np.array_equal(other.frame["p1"], again.frame["p1"])
    np.testing.assert_array_equal(other.frame["u"], again.frame["u"])  # only the noise differs


def test_valve_steps_reject_amplitudes_inside_the_dead_zone():
    with pytest.raises(InputError, match=r"^valve step amplitude: expected a finite number in \(0.2, 5\] \[V\], found 0.1$"):
        valve_steps("paper", amplitudes=(0.1,))
    with pytest.raises(InputError, match=r"^clamp position: expected a finite number in \(0, 1\) \[m\], found 1.0$"):
        valve_steps("paper", clamp_positions=(1.0,))


def test_experiments_reject_bad_numbers_and_seeds():
    with pytest.raises(InputError, match=r"^speed: expected a positive finite number \[m/s\], found -0.1$"):
        motion_runs("paper", speeds=(-0.1,))
    with pytest.raises(InputError, match=r"^duration: expected a positive finite number \[s\], found inf$"):
        tracking_runs("paper", duration=float("inf"))
    with pytest.raises(InputError, match=r"^seed: expected a non-negative integer, found 1.5$"):
        presliding_runs("paper", seed=1.5)


def test_two_runs_of_the_same_name_are_refused():
    """Same name, same log file and same noise stream: an error, not a silent overwrite."""
    with pytest.raises(InputError, match=r"^amplitudes and frequencies: two runs would both be "
                                         r"'presliding-10000um-0500mHz'"):
        presliding_runs("paper", amplitudes=(1e-2, 1e-2), frequencies=(0.5,), cycles=0.5)


def _window(run, seg):
    t = run.frame["t"].to_numpy()
    return (t >= seg["t_measure_start"]) & (t < seg["t_cruise_end"])


def _stick_episodes(v: np.ndarray, speed: float, dt: float = 1e-3, min_duration: float = 0.02) -> int:
    """Separate stretches of at least min_duration [s] with |v| < 0.2 speed."""
    stuck = np.abs(v) < 0.2 * speed
    edges = np.diff(np.r_[0, stuck.astype(int), 0])
    lengths = (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) * dt
    return int(np.sum(lengths >= min_duration))


def test_motion_runs_reach_the_nominal_speed():
    runs = motion_runs("paper", speeds=(0.05, 0.15, 0.4), seed=5, cruise_time=3.0, lag_distance=0.1)
    for run, v in zip(runs, (0.05, 0.15, 0.4)):
        assert list(run.frame.columns) == LOGGED + ["y_ref"]
        exp = run.experiment
        assert exp["kind"] == "motion" and exp["speed"] == v and exp["controller"]["friction_compensation"] is False
        assert [s["direction"] for s in exp["segments"]] == [1.0, -1.0]
        for seg in exp["segments"]:
            m = _window(run, seg)
            slope = np.polyfit(run.frame["t"].to_numpy()[m], run.frame["y"].to_numpy()[m], 1)[0]  # logged y
            assert slope == pytest.approx(seg["direction"] * v, rel=0.10), (v, seg)
        np.testing.assert_array_equal(run.frame["u"], run.truth["u"])
        np.testing.assert_array_equal(run.frame["y_ref"], run.truth["y_ref"])


def test_stick_slip_at_low_speed_on_the_sticky_rig():
    """Stiff bristles (sigma0 = 1e5 N/m) and a steep Stribeck drop (vs = 0.01 m/s): at 5.5 mm/s the
    piston sticks and slips again and again, peaking at several times the reference speed."""
    speed = DEFAULT_SPEEDS[2]  # 5.46 mm/s
    (run,) = motion_runs("sticky", speeds=(speed,), seed=1, cruise_time=10.0)
    for seg in run.experiment["segments"]:
        v = run.truth["v"].to_numpy()[_window(run, seg)]
        assert _stick_episodes(v, speed) >= 10, seg
        assert np.max(np.abs(v)) > 3 * speed
        # it still travels at the reference speed on average
        y = run.truth["y"].to_numpy()[_window(run, seg)]
        assert (y[-1] - y[0]) / (v.size * 1e-3) == pytest.approx(seg["direction"] * speed, rel=0.15)


def test_no_stick_slip_on_the_paper_rig_at_2_mm_s():
    """The paper's soft bristles (sigma0 = 4500 N/m) remember slowly (g/(sigma0 v) ~ 4 s at 2 mm/s):
    the piston creeps up to speed and then slides steadily, without stick-slip."""
    speed = DEFAULT_SPEEDS[0]
    (run,) = motion_runs("paper", speeds=(speed,), seed=1, cruise_time=5.0)
    for seg in run.experiment["segments"]:
        v = run.truth["v"].to_numpy()[_window(run, seg)]
        assert _stick_episodes(v, speed) == 0
        assert np.mean(v) == pytest.approx(seg["direction"] * speed, rel=0.05)


def test_presliding_runs_stay_below_the_static_force():
    rig = get_rig("paper")
    fr = rig.truth.friction
    runs = presliding_runs(rig, amplitudes=(1e-3, 3e-2), frequencies=(0.5,), seed=4)
    peaks = []
    for run in runs:
        assert run.experiment["kind"] == "presliding"
        f = run.truth["friction"].to_numpy()  # true friction, before any sensor
        assert np.mean(np.abs(f) < fr.Fs) > 0.95
        assert np.max(np.abs(run.truth["z"])) < fr.Fs / fr.sigma0  # bristles never reach their steady deflection
        peaks.append(np.max(np.abs(f)) / fr.Fs)
    assert peaks[0] < 0.1 and peaks[1] > 0.5  # 1 mm barely loads the bristles, 30 mm loads them to > Fs/2


def test_presliding_steps_stay_in_presliding_and_ring():
    """The plan's presliding step trains on the sticky rig (sigma0 = 1e5 N/m, M = 4.4 kg): the true friction
    stays below Fs and the bristles inside Fs/sigma0 (no slip), and after each step the piston rings at the
    bristle mode's damped frequency sqrt(sigma0/M) sqrt(1 - zeta^2)/(2 pi), zeta = (sigma1 + sigma2)/
    (2 sqrt(sigma0 M)) (paper eqs 7-8 linearised about z = 0, v = 0): 23.7 Hz; the zero crossings of the true
    velocity over the 150 ms after each rise give it within 10 % (1 ms sampling)."""
    rig = get_rig("sticky")
    fr, mass = rig.truth.friction, rig.truth.rig.moving_mass
    (run,) = presliding_runs(rig, amplitudes=(), frequencies=(), step_amplitudes=(3e-4,), steps=6, seed=2)
    assert run.name == "presliding-steps-0300um" and run.experiment["test"] == "steps"
    assert run.experiment["kind"] == "presliding" and run.experiment["reference"] == "step-train"
    f, z = run.truth["friction"].to_numpy(), run.truth["z"].to_numpy()
    assert np.max(np.abs(f)) < fr.Fs and np.max(np.abs(z)) < fr.Fs / fr.sigma0
    zeta = (fr.sigma1 + fr.sigma2) / (2 * np.sqrt(fr.sigma0 * mass))
    f_d = np.sqrt(fr.sigma0 / mass) * np.sqrt(1 - zeta**2) / (2 * np.pi)
    t, v = run.truth["t"].to_numpy(), run.truth["v"].to_numpy()
    for k in range(6):
        after = t0 = run.experiment["lead"] + k * (run.experiment["rise"] + run.experiment["hold"]) + run.experiment["rise"]
        window = (t >= after) & (t < t0 + 0.15)
        crossings = t[window][1:][np.diff(np.sign(v[window])) != 0]
        assert crossings.size >= 5
        assert 1 / (2 * np.median(np.diff(crossings))) == pytest.approx(f_d, rel=0.1), k


def test_tracking_runs_carry_the_controller_settings():
    rig = get_rig("paper")
    runs = tracking_runs(rig, duration=4.0, seed=9)
    assert [r.name for r in runs] == ["tracking-paper-polynomial-nocomp", "tracking-paper-polynomial-comp",
                                      "tracking-paper-sine-nocomp", "tracking-paper-sine-comp"]
    keys = {"KD", "lambda", "Kp", "K", "kv", "velocity_filter_tau", "friction_compensation"}
    for run, reference in zip(runs, ["paper-polynomial"] * 2 + ["paper-sine"] * 2):
        settings = run.experiment["controller"]
        assert keys <= set(settings)
        comp = run.name.endswith("-comp")
        assert settings["friction_compensation"] is comp
        replay = CascadeController.from_settings(rig.controller_bundle, settings)
        assert replay.settings() == settings
        assert run.experiment["reference"] == reference
        assert run.experiment["duration"] == 4.0 and len(run.frame) == 4000
    # the paper's claim, on its own rig: compensation shrinks the polynomial tracking error
    rms = [np.sqrt(np.mean((r.truth["y"] - r.truth["y_ref"]) ** 2)) for r in runs[:2]]
    assert rms[1] < 0.1 * rms[0]


def test_experiment_records_name_the_rig_but_keep_the_truth_out():
    """The truth stays beside the data set (truth.json), never in the log's metadata, so that an
    identification reading the log cannot recover it from there."""
    (run,) = presliding_runs("sticky", amplitudes=(1e-2,), frequencies=(0.5,), cycles=1.0, seed=0)
    assert "truth" not in run.experiment and "rig_description" not in run.experiment
    # what the log does carry about friction is the controller's nominal model, not the truth
    truth = get_rig("sticky").truth.friction
    nominal = run.experiment["controller_model"]["friction"]["parameters"]
    assert nominal["vs"]["value"] != truth.vs and nominal["sigma0"]["value"] != truth.sigma0
    assert "100000.0" not in json.dumps(run.experiment)  # the true sigma0 appears nowhere
    assert run.experiment["rig"] == "sticky" and run.experiment["sensors"]["pressure_offset_std"] == 1000.0


def test_different_experiments_with_the_same_seed_do_not_share_noise():
    """Each experiment kind mixes its name into the seed: position noise of a presliding and a
    tracking run called with seed 0 is uncorrelated (|r| < 0.1; it was 0.955 when shared)."""
    (pre,) = presliding_runs("paper", amplitudes=(1e-2,), frequencies=(0.5,), cycles=1.0, seed=0)
    trk = tracking_runs("paper", references=("paper-sine",), compensation=(True,), duration=4.0, seed=0)[0]
    n = min(len(pre.frame), len(trk.frame))
    a = (pre.frame["y"] - pre.truth["y"]).to_numpy()[:n]
    b = (trk.frame["y"] - trk.truth["y"]).to_numpy()[:n]
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.1


def test_motion_measuring_windows_are_at_constant_velocity():
    """On the paper's rig the true velocity inside each segment's measuring window
    [t_measure_start, t_cruise_end] is within 3 % of nominal on average and never below 90 %
    (quick settings; measured: mean 0.986-1.001, min >= 0.94). Before the catch-up was planned
    from the nominal friction, a 15 mm/s return window ran at 18-29 % of nominal."""
    for run in motion_runs("paper", seed=0, speeds=(0.015, 0.05, 0.15, 0.4), cruise_time=2.0, lag_distance=0.03,
                           hold=0.5, lead=0.3):
        t, v = run.truth["t"].to_numpy(), run.truth["v"].to_numpy()
        for seg in run.experiment["segments"]:
            window = (t >= seg["t_measure_start"]) & (t <= seg["t_cruise_end"])
            ratio = v[window] / (seg["direction"] * seg["speed"])
            assert window.sum() > 300
            assert abs(ratio.mean() - 1.0) < 0.03, (run.name, seg)
            assert ratio.min() > 0.9, (run.name, seg)
