"""The exported C gives the workbench controller's commands on logged inputs (issue: "verified, not assumed").

Each case exports a controller, compiles it with each compiler (-Werror, -std=c99 -Wall -Wextra
-pedantic), feeds it a logged closed-loop run's measured y, p1, p2 and its reference rebuilt as
``identify validate`` rebuilds it, and compares every tick's u with the compiled Python
controller's on the same inputs: within 1e-9 V. Both valve families, compensation on and off,
the project's rigs and bundles that differ from them (knots, asymmetry, command range, friction,
gains, the complementary filter, the exact inverse).
"""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.controller import CascadeController, controller_commands
from servopneu.identify.export import (
    CHECK_TOLERANCE,
    CompiledController,
    build,
    check_export,
    compare,
    export_controller,
    replay_inputs,
)
from servopneu.identify.logs.rigfile import load_rig_file
from servopneu.plant import Bundle

from .conftest import varied_iso, varied_perondi

OWN_GAINS = {"KD": 55.0, "lambda": 24.0, "Kp": 130.0, "K": 1.6e-6, "kv": 700.0, "velocity_filter_tau": 0.003,
             "friction_compensation": True, "inverse_blend": 3.0e5, "complementary_tau": 0.02}
EXACT_INVERSE = {"KD": 45.0, "lambda": 18.0, "Kp": 170.0, "K": 3.0e-6, "kv": 1200.0, "velocity_filter_tau": 0.0,
                 "friction_compensation": True, "inverse_blend": 0.0, "complementary_tau": 0.0}


@pytest.fixture(scope="module")
def cases(paper_tracking, iso_tracking, tmp_path_factory):
    """(name, Export, readings, reference, the workbench's u) per case, replayed once for every compiler."""
    from servopneu.identify.logs.reader import read_log

    tmp = tmp_path_factory.mktemp("exports")
    exports = []
    for stem in ("tracking-paper-polynomial-comp", "tracking-paper-sine-nocomp"):
        log = paper_tracking[stem]
        recorded = read_log(log).attrs["experiment"]["controller"]     # the controller that ran
        exports.append((f"paper PG {stem}", export_controller(Bundle.paper(), _rig(recorded), tmp / f"paper-{stem}"), log))
    for name, log in iso_tracking["logs"].items():
        rig = load_rig_file(log.with_suffix(".rig.toml"))
        exports.append((f"iso {name}", export_controller(iso_tracking["truth"], rig, tmp / f"iso-{name}"), log))
    log = paper_tracking["tracking-paper-polynomial-comp"]
    exports.append(("varied PG, own gains, complementary",
                    export_controller(varied_perondi(11), _rig(OWN_GAINS), tmp / "varied-pg"), log))
    log = iso_tracking["logs"]["tracking-paper-sine-comp"]
    rig = load_rig_file(log.with_suffix(".rig.toml"))
    table = {"controller": EXACT_INVERSE, "signals": {n: {"topic": s.topic, "field": s.field, "scale": s.scale,
                                                          "offset": s.offset} for n, s in rig.signals.items()}}
    from servopneu.identify.logs.rigfile import parse_rig_dict

    exports.append(("varied ISO, exact inverse, raw difference",
                    export_controller(varied_iso(12), parse_rig_dict(table), tmp / "varied-iso"), log))
    out = []
    for name, export, log in exports:
        measured, reference = replay_inputs(log, export)
        u = controller_commands(export.controller, measured, reference, export.period)["u"].to_numpy()
        out.append((name, export, measured, reference, u))
    return out


def test_exported_commands_equal_the_workbench_controllers_on_logged_inputs(cases, compiler):
    assert {c[1].controller.bundle.valve.model for c in cases} == {"perondi-guenther", "iso6358"}
    assert {c[1].controller.friction_compensation for c in cases} == {True, False}
    worst = {}
    for name, export, measured, reference, u_workbench in cases:
        u_c = build(export.source_path, compiler).commands(measured, reference)
        worst[name] = float(np.max(np.abs(u_c - u_workbench)))
        assert u_c.size == measured.shape[1] > 3000
        assert np.ptp(u_workbench) > 1.0           # commands that span the valve's range, not a resting valve
    assert all(du <= CHECK_TOLERANCE for du in worst.values()), worst


def test_check_compares_the_same_way(cases):
    """:func:`compare` (what --check runs) reports the per-tick worst of the same comparison."""
    name, export, measured, reference, u_workbench = cases[-1]
    result = compare(export, build(export.source_path), measured, reference, shown=name)
    assert result.ok and result.ticks == u_workbench.size and result.max_abs_du <= CHECK_TOLERANCE


def test_the_replay_reproduces_the_logged_commands_of_the_workbench_log(paper_tracking, tmp_path, compiler):
    """On a workbench log the readings are the ones the controller read, so with the original reference
    (not the spline) the exported controller gives the logged u itself: the replay is the run."""
    from servopneu.controller.references import make_reference, sample_reference
    from servopneu.identify.logs.reader import read_log
    from servopneu.identify.logs.rigfile import parse_rig_dict

    log = paper_tracking["tracking-paper-polynomial-comp"]
    frame = read_log(log)
    experiment = frame.attrs["experiment"]
    export = export_controller(Bundle.paper(), parse_rig_dict({"controller": experiment["controller"]}), tmp_path)
    measured = frame[["y", "p1", "p2"]].to_numpy().T
    reference = sample_reference(make_reference(experiment["reference"], 1.0), frame["t"].to_numpy(), 1.0)
    u = build(export.source_path, compiler).commands(measured, reference)
    assert np.max(np.abs(u - frame["u"].to_numpy())) <= CHECK_TOLERANCE


def test_two_controllers_in_one_library_do_not_share_state(paper_tracking, tmp_path):
    """No hidden static state: two controllers of one loaded library (the loader shares its code and
    data), stepped alternately on two logs, give what each gives alone."""
    export = export_controller(varied_perondi(11), _rig(OWN_GAINS), tmp_path)   # state in v_hat, acc, z_hat
    first = build(export.source_path)
    second = CompiledController(first.library_path)
    inputs = [replay_inputs(paper_tracking[stem], export) for stem in
              ("tracking-paper-polynomial-comp", "tracking-paper-sine-nocomp")]
    alone = [first.commands(*io) for io in inputs]
    n = min(io[0].shape[1] for io in inputs)
    both = np.empty((2, n))
    for c in (first, second):
        c.reset()
    for k in range(n):
        for i, (c, (meas, ref)) in enumerate(zip((first, second), inputs)):
            both[i, k] = c.step(*meas[:, k], *ref[:, k])
    assert np.array_equal(both[0], alone[0][:n]) and np.array_equal(both[1], alone[1][:n])
    assert np.max(np.abs(alone[0][:n] - alone[1][:n])) > 1.0       # the two runs are not alike


def test_a_changed_constant_fails_the_check(paper_tracking, tmp_path):
    """The check can fail: KD edited in the C file by 1e-6 relative shows in u above 1e-9 V."""
    log = paper_tracking["tracking-paper-polynomial-comp"]
    export = export_controller(Bundle.paper(), _rig({"KD": 40.0}), tmp_path)
    text = export.source_path.read_text()
    assert "static const double SP_KD = 40.0;" in text
    export.source_path.write_text(text.replace("SP_KD = 40.0;", "SP_KD = 40.00004;"))
    (result,) = check_export(export, [log])
    assert not result.ok and result.max_abs_du > 10 * CHECK_TOLERANCE


def test_raw_command_undoes_the_rig_files_scale_and_offset(iso_tracking, tmp_path, compiler):
    log = iso_tracking["logs"]["tracking-paper-sine-comp"]
    rig = load_rig_file(log.with_suffix(".rig.toml"))
    spec = rig.signals["u"]
    assert (spec.scale, spec.offset) == (1.0, -5.0)
    export = export_controller(iso_tracking["truth"], rig, tmp_path)
    compiled = build(export.source_path, compiler)
    for u in (-5.0, -0.37, 0.0, 2.5, 5.0):
        assert spec.to_si(compiled.command_raw(u)) == pytest.approx(u, abs=1e-12)
    assert compiled.command_raw(0.0) == 5.0                    # the null of a 0-10 V valve


def test_gains_of_the_rig_file_are_the_ones_exported(paper_tracking, tmp_path):
    """The rig file's own gains reach the C: its commands follow them, not the defaults (which differ by volts)."""
    log = paper_tracking["tracking-paper-polynomial-comp"]
    model = varied_perondi(11)
    export = export_controller(model, _rig(OWN_GAINS), tmp_path)
    measured, reference = replay_inputs(log, export)
    u_c = build(export.source_path).commands(measured, reference)
    default = controller_commands(CascadeController(model), measured, reference, 1e-3)["u"].to_numpy()
    assert np.max(np.abs(u_c - default)) > 0.5


def _rig(controller: dict):
    from servopneu.identify.logs.rigfile import parse_rig_dict

    return parse_rig_dict({"controller": controller})
