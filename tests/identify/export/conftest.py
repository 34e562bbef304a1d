"""Shared inputs of the export tests: the compilers, logged closed-loop runs of both valve
families, bundles that differ from the project's own rigs, and a helper that exports a controller.

The paper rig's logs are the embedded default data set's (cached, shared with other tests); the
ISO 6358 rig's are two 4 s runs written as ROS 2 logs with their rig files, the valve command
logged as a 0-10 V signal (SI u = raw - 5 V).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from servopneu.datasets import default_dataset, tracking_runs
from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
from servopneu.datasets.rigs import iso_valve_rig
from servopneu.identify.export import ExportError, export_controller, find_compiler
from servopneu.identify.logs.rigfile import parse_rig_dict
from servopneu.plant import Bundle, ISO6358Valve, LuGre, PerondiGuenther
from servopneu.plant.valve import PATHS, Opening

#: the valve command of the ROS 2 logs: raw 0-10 V, SI = raw * 1 - 5 V
U_UNITS = {"u": (1.0, -5.0)}


@pytest.fixture(scope="session", autouse=True)
def _zig_cache():
    """ziglang builds its C library stubs once per cache (~20 s); the suite points XDG_CACHE_HOME at a
    temporary folder, so keep zig's cache where zig keeps it without that redirection."""
    if "ZIG_GLOBAL_CACHE_DIR" in os.environ:
        yield
        return
    os.environ["ZIG_GLOBAL_CACHE_DIR"] = str(Path.home() / ".cache" / "zig")
    yield
    os.environ.pop("ZIG_GLOBAL_CACHE_DIR", None)


def _available(choice: str) -> bool:
    try:
        find_compiler(choice)
    except ExportError:
        return False
    return True


@pytest.fixture(params=["system", "zig"])
def compiler(request):
    """Each compiler the export is held to: the system's cc where there is one, and ziglang's (the
    test extra), which is what a machine without a C compiler uses."""
    if request.param == "system" and not _available("system"):
        pytest.skip("no system C compiler on this machine (the zig case covers it)")
    return request.param


@pytest.fixture(scope="session")
def paper_tracking():
    """The paper rig's tracking logs of the default data set (8 s, workbench format), by stem."""
    return {p.stem: p for p in default_dataset().paths("tracking")}


@pytest.fixture(scope="session")
def iso_tracking(tmp_path_factory):
    """The ISO 6358 rig's sine, compensation off and on, 4 s: ROS 2 logs with their rig files
    (the controller that ran in ``[controller]``), and the rig's truth bundle file."""
    out = tmp_path_factory.mktemp("iso-tracking")
    rig = iso_valve_rig()
    logs = {}
    for run in tracking_runs(rig, references=("paper-sine",), compensation=(False, True), seed=3, duration=4.0):
        path = write_ros2_log(out / f"{run.name}.mcap", run.frame, seed=5, units=U_UNITS)
        signals = tuple(c for c in run.frame.columns if c != "t")
        (out / f"{run.name}.rig.toml").write_text(ros2_rig_toml(signals, rig=rig.geometry, units=U_UNITS,
                                                                controller=run.experiment["controller"]))
        logs[run.name] = path
    truth = rig.truth.save(out / "truth.json")
    return {"logs": logs, "truth": truth, "dir": out}


def varied_perondi(seed: int) -> Bundle:
    """A Perondi-Guenther bundle unlike the paper's: 9 opening knots, asymmetric dead zone and
    chambers, branches scaled per path by 0.8-1.2, a narrower command range, other friction."""
    rng = np.random.default_rng(seed)
    paper = Bundle.paper()
    neg = -np.sort(rng.uniform(0.3, 4.8, 4))[::-1]           # four knots below the null, ascending
    pos = np.sort(rng.uniform(0.25, 4.9, 4))
    knots = np.concatenate([neg, [0.0], pos])
    def opening():
        rise = np.sort(rng.uniform(0.0, 1.0, 3))
        values = np.concatenate([[1.0], rise[::-1], [0.0, 0.0], rise[:2], [1.0]])
        values[3] = 0.0                                      # a dead zone down to the knot nearest the null
        return tuple(values)
    open_ = Opening(tuple(knots), opening(), opening())
    factors = rng.uniform(0.8, 1.2, 4)
    branches = tuple(tuple(c * f for c in b) for b, f in zip(paper.valve.branches, factors))
    valve = PerondiGuenther(open_, paper.valve.supply_pressure, paper.valve.atmospheric_pressure,
                            paper.valve.supply_temperature, (-4.6, 4.9), branches=branches)
    friction = LuGre(sigma0=2.0e4, sigma1=60.0, sigma2=70.0, Fc=25.0, Fs=33.0, vs=0.015)
    return paper.replace(valve=valve, friction=friction)


def varied_iso(seed: int) -> Bundle:
    """An ISO 6358 bundle unlike the iso-valve rig's: per path C x 0.7-1.3, b in 0.2-0.5, m in 0.4-0.7."""
    rng = np.random.default_rng(seed)
    base = iso_valve_rig().truth
    v = base.valve
    paths = {p: {"C": v.paths[p]["C"].value * rng.uniform(0.7, 1.3), "b": rng.uniform(0.2, 0.5),
                 "m": rng.uniform(0.4, 0.7)} for p in PATHS}
    valve = ISO6358Valve(Opening.linear(dead_zone=0.15, u_max=4.5), v.supply_pressure, v.atmospheric_pressure,
                         v.supply_temperature, (-5.0, 5.0), paths=paths)
    friction = LuGre(sigma0=9.0e3, sigma1=40.0, sigma2=110.0, Fc=40.0, Fs=52.0, vs=0.03)
    return base.replace(valve=valve, friction=friction)


def export_with(tmp_path, bundle, controller: dict, signals: dict | None = None, period: float = 1e-3):
    """Export ``bundle`` with a rig file of this ``[controller]`` (and ``[signals]``) into tmp_path/export."""
    table = {"controller": controller}
    if signals is not None:
        table["signals"] = signals
    return export_controller(bundle, parse_rig_dict(table), tmp_path / "export", period=period)
