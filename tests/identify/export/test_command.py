"""``identify export`` as a user runs it: a rig file with its own gains and the complementary
filter, --check on the rig's logs; and every input it cannot export is one line with exit status 2."""

from __future__ import annotations

import hashlib
import re

import pytest

from servopneu.identify.cli import main
from servopneu.identify.export import ExportError, export_controller
from servopneu.plant import Bundle
from servopneu.plant.valve import ValveModel

from .conftest import U_UNITS

USER_CONTROLLER = """
[controller]
KD = 52.0
lambda = 23.0
Kp = 135.0
K = 1.8e-6
kv = 850.0
velocity_filter_tau = 0.004
friction_compensation = true
inverse_blend = 4.0e5
complementary_tau = 0.02
"""


def _user_rig(tmp_path, iso_tracking, controller: str = USER_CONTROLLER):
    """A rig file as a lab writes it: geometry, the ROS 2 topics, a 0-10 V valve, its own controller."""
    from servopneu.datasets.logformat import ros2_rig_toml
    from servopneu.datasets.rigs import iso_valve_rig

    text = ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=iso_valve_rig().geometry, units=U_UNITS)
    path = tmp_path / "lab.rig.toml"
    path.write_text(text + controller)
    return path


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line_error(capsys, status: int, *words: str) -> str:
    captured = capsys.readouterr()
    assert status == 2, captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("identify: error: "), captured.err
    assert "Traceback" not in captured.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.mark.slow
def test_a_new_user_exports_and_checks_a_rig_file_with_own_gains(tmp_path, iso_tracking, capsys):
    rig = _user_rig(tmp_path, iso_tracking)
    out = tmp_path / "target"
    logs = [str(p) for p in iso_tracking["logs"].values()]
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(rig), "--out", str(out), "--check", *logs])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    checks = re.findall(r"^check (\S+): (\d+) ticks, max \|du\| (\S+) V", captured.out, re.M)
    assert [c[0] for c in checks] == logs
    assert all(int(n) > 3000 and float(du) <= 1e-9 for _, n, du in checks)
    assert "complementary_tau 0.02 s" in captured.out and "iso6358" in captured.out
    header = (out / "servopneu_controller.h").read_text()
    assert re.search(r"^#define SERVOPNEU_PERIOD_S 0\.001$", header, re.M)
    source = (out / "servopneu_controller.c").read_text()
    for name, value in (("KD", "52.0"), ("LAMBDA", "23.0"), ("KP", "135.0"), ("K", "1.8e-06"), ("KV", "850.0"),
                        ("COMPLEMENTARY_TAU", "0.02"), ("INVERSE_BLEND", "400000.0"), ("RAW_OFFSET", "-5.0")):
        assert re.search(rf"^static const double SP_{name} = {re.escape(value)};", source, re.M), name
    readme = (out / "README.md").read_text()
    for needle in (_sha(iso_tracking["truth"]), _sha(rig), str(rig), "0.001 s", "[Pa, absolute]", "[m]", "[V]",
                   "servopneu_reset", "`complementary_tau` | 0.02"):
        assert needle in readme, needle


def test_the_export_is_the_same_bytes_for_the_same_inputs(tmp_path, iso_tracking):
    rig = _user_rig(tmp_path, iso_tracking)
    first = export_controller(iso_tracking["truth"], rig, tmp_path / "a")
    second = export_controller(iso_tracking["truth"], rig, tmp_path / "b")
    for a, b in zip(first.files, second.files):
        assert a.read_bytes() == b.read_bytes()


def test_a_bundle_without_friction_is_one_line(tmp_path, iso_tracking, capsys):
    bundle = Bundle.paper().replace(friction=None).save(tmp_path / "valve-only.json")
    status = main(["export", str(bundle), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out", str(tmp_path / "o")])
    _one_line_error(capsys, status, str(bundle), "'friction'", "identify friction")
    assert not (tmp_path / "o").exists()


def test_a_bundle_without_valve_is_one_line(tmp_path, iso_tracking, capsys):
    bundle = Bundle.paper().replace(valve=None).save(tmp_path / "friction-only.json")
    status = main(["export", str(bundle), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out", str(tmp_path / "o")])
    _one_line_error(capsys, status, str(bundle), "'valve'", "identify valve")


def test_a_rig_file_without_controller_is_one_line(tmp_path, iso_tracking, capsys):
    rig = _user_rig(tmp_path, iso_tracking, controller="")
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(rig), "--out", str(tmp_path / "o")])
    _one_line_error(capsys, status, str(rig), "[controller]")


def test_a_model_bundle_without_friction_is_one_line(tmp_path, iso_tracking, capsys):
    """The rig file's model_bundle is the controller's model: its missing section is named."""
    Bundle.paper().replace(friction=None).save(tmp_path / "nominal.json")
    rig = _user_rig(tmp_path, iso_tracking, controller=USER_CONTROLLER + 'model_bundle = "nominal.json"\n')
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(rig), "--out", str(tmp_path / "o")])
    _one_line_error(capsys, status, "nominal.json", "'friction'")


def test_the_rig_files_model_bundle_is_the_controllers_model(tmp_path, iso_tracking, capsys):
    """As validate replays it: a rig file's model_bundle (relative to the rig file) is the exported model."""
    from servopneu.plant import LuGre

    nominal = Bundle.paper().replace(friction=LuGre(sigma0=7100.0, sigma1=70.0, sigma2=80.0, Fc=28.0, Fs=34.0,
                                                    vs=0.03)).save(tmp_path / "nominal.json")
    rig = _user_rig(tmp_path, iso_tracking, controller=USER_CONTROLLER + 'model_bundle = "nominal.json"\n')
    out = tmp_path / "o"
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(rig), "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert f"controller model: {nominal}, sha256 {_sha(nominal)}" in captured.out
    assert "perondi-guenther valve inverse" in captured.out          # the nominal's valve, not the bundle's ISO
    source = (out / "servopneu_controller.c").read_text()
    assert "static const double SP_SIGMA0 = 7100.0;" in source and "sp_iso_flow" not in source


def test_gains_breaking_eq_46_are_one_line(tmp_path, iso_tracking, capsys):
    rig = _user_rig(tmp_path, iso_tracking, controller=USER_CONTROLLER.replace("K = 1.8e-6", "K = 0.05"))
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(rig), "--out", str(tmp_path / "o")])
    _one_line_error(capsys, status, "eq. 46")


def test_a_valve_model_without_an_inverse_is_refused(tmp_path, iso_tracking):
    class Tabulated(ValveModel):
        model = "tabulated"

    iso = Bundle.load(iso_tracking["truth"]).valve
    odd = Tabulated(iso.opening, iso.supply_pressure, iso.atmospheric_pressure, iso.supply_temperature,
                    iso.command_range)
    bundle = Bundle.paper().replace(valve=odd)
    with pytest.raises(ExportError, match=r"valve.model: expected a valve model with an exported inverse.*'tabulated'"):
        export_controller(bundle, _user_rig(tmp_path, iso_tracking), tmp_path / "o")


def test_check_of_a_log_without_reference_is_one_line(tmp_path, iso_tracking, capsys):
    """An open-loop log (no y_ref) cannot be replayed: --check names the log and the signal."""
    from servopneu.datasets.logformat import example_frame, write_ros2_log

    log = write_ros2_log(tmp_path / "open-loop.mcap", example_frame(1.5).drop(columns=["y_ref"]), units=U_UNITS)
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out",
                   str(tmp_path / "o"), "--check", str(log)])
    _one_line_error(capsys, status, str(log), "y_ref")


def test_check_of_a_log_at_another_period_is_one_line(tmp_path, iso_tracking, capsys):
    log = str(iso_tracking["logs"]["tracking-paper-sine-comp"])
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out",
                   str(tmp_path / "o"), "--period", "0.002", "--check", log])
    _one_line_error(capsys, status, log, "control period 1 ms", "2 ms")


def test_check_above_the_tolerance_exits_2(tmp_path, iso_tracking, capsys, monkeypatch):
    """A C file that is not the workbench's controller (here its lambda edited before it is compiled)
    fails --check with the log named and the difference stated."""
    from servopneu.identify.export import check

    real_build = check.build

    def edited_build(source, compiler=None):
        text = source.read_text()
        source.write_text(text.replace("SP_LAMBDA = 23.0;", "SP_LAMBDA = 23.001;"))
        return real_build(source, compiler)

    monkeypatch.setattr(check, "build", edited_build)
    log = str(iso_tracking["logs"]["tracking-paper-sine-comp"])
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out",
                   str(tmp_path / "o"), "--check", log])
    line = _one_line_error(capsys, status, log, "differs from the workbench's", "above 1e-09 V")
    assert float(re.search(r"by (\S+) V", line).group(1)) > 1e-6


def test_an_unknown_compiler_is_one_line(tmp_path, iso_tracking, capsys, monkeypatch):
    monkeypatch.setenv("SERVOPNEU_CC", "no-such-cc-9")
    log = str(iso_tracking["logs"]["tracking-paper-sine-comp"])
    status = main(["export", str(iso_tracking["truth"]), "--rig", str(_user_rig(tmp_path, iso_tracking)), "--out",
                   str(tmp_path / "o"), "--check", log])
    _one_line_error(capsys, status, "SERVOPNEU_CC", "no-such-cc-9")
