"""read_log(..., align="interpolate"): linear interpolation to the base times instead of the hold."""

from __future__ import annotations

import numpy as np
import pytest
from log_fixtures import SIGNALS, json_rig_text, rig_toml, write_json_streams

from servopneu.datasets.logformat import DEFAULT_START_NS
from servopneu.identify import read_logs
from servopneu.plant.errors import InputError

N = 2000
PERIOD_NS = 1_000_000
LAG_NS = {"y": 0, "p1": 400_000, "p2": 700_000, "ps": 100_000, "u": 550_000, "y_ref": 999_000}


def ramp(t_s: np.ndarray, name: str) -> np.ndarray:
    """A different straight line per signal, in plausible units: linear interpolation is exact."""
    base = {"y": 0.2, "p1": 3e5, "p2": 5e5, "ps": 7e5, "u": -1.0, "y_ref": 0.2}[name]
    slope = {"y": 0.1, "p1": 2e4, "p2": -2e4, "ps": 10.0, "u": 0.5, "y_ref": 0.1}[name]
    return base + slope * t_s


@pytest.fixture()
def lagged(tmp_path):
    """Every signal sampled 1 kHz, each topic with its own fixed lag after y's times [ns];
    p2 misses 50 ms from t = 1 s."""
    streams = {}
    for name in SIGNALS:
        ns = DEFAULT_START_NS + LAG_NS[name] + PERIOD_NS * np.arange(N, dtype=np.int64)
        if name == "p2":
            ns = ns[(ns < DEFAULT_START_NS + 1_000_000_000) | (ns > DEFAULT_START_NS + 1_050_000_000)]
        t_s = (ns - DEFAULT_START_NS) / 1e9
        streams[f"/x/{name}"] = (ns.tolist(), [{"v": v} for v in ramp(t_s, name).tolist()])
    return write_json_streams(tmp_path / "lag.mcap", streams, chunk_size=16 * 1024), rig_toml(tmp_path, json_rig_text())


@pytest.mark.filterwarnings("ignore:.*gap")
def test_interpolation_removes_the_hold_delay(lagged):
    log, rig = lagged
    held = read_logs(log, rig, align="hold")
    interpolated = read_logs(log, rig, align="interpolate")
    assert interpolated.attrs["align"] == "interpolate" and held.attrs["align"] == "hold"
    t_s = (interpolated.attrs["t0_ns"] - DEFAULT_START_NS) / 1e9 + interpolated["t"].to_numpy()
    for name in SIGNALS:
        truth = ramp(t_s, name)
        # exact up to rounding: the signals are straight lines
        np.testing.assert_allclose(interpolated[name].to_numpy(), truth, rtol=1e-12, atol=1e-9)
    # the hold lags by (1 ms - lag) on every other topic: p1 is held 0.6 ms old, 12 Pa at 2e4 Pa/s
    rows = held["t"].to_numpy() > 0.01
    t_held = (held.attrs["t0_ns"] - DEFAULT_START_NS) / 1e9 + held["t"].to_numpy()[rows]
    np.testing.assert_allclose(ramp(t_held, "p1") - held["p1"].to_numpy()[rows], 2e4 * 0.6e-3, rtol=1e-6)


def test_interpolation_drops_the_rows_in_a_gap(lagged):
    """Rows in p2's gap are dropped, nothing is interpolated across it: the base times between
    p2's last sample before the gap and its first after it (51 rows; the hold keeps the first 3
    periods of the gap, 48 dropped)."""
    log, rig = lagged
    with pytest.warns(UserWarning, match="48 rows dropped"):
        held = read_logs(log, rig, align="hold")
    with pytest.warns(UserWarning, match="p2 on /x/p2: 1 gap.*51 rows dropped"):
        interpolated = read_logs(log, rig, align="interpolate")
    t = interpolated["t"].to_numpy() + (interpolated.attrs["t0_ns"] - DEFAULT_START_NS) / 1e9
    assert not np.any((t > 0.9995) & (t < 1.0505))
    assert len(held) - len(interpolated) == 51 - 48


def test_unknown_method_is_an_input_error(lagged):
    log, rig = lagged
    with pytest.raises(InputError, match=r"align: expected one of 'tick', 'hold', 'interpolate', found 'linear'"):
        read_logs(log, rig, align="linear")
