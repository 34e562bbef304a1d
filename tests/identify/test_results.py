"""Every pipeline's result follows one protocol (identify.results.PipelineResult): summary() -> str,
to_pandas(), to_dict() (JSON values), write(path); the pipelines and their results are importable from
servopneu.identify."""

from __future__ import annotations

import json
import typing

import pandas as pd
import pytest

from servopneu import identify
from servopneu.identify.batch.run import BatchResult, RigResult
from servopneu.identify.results import PipelineResult

RESULTS = ("ValveFit", "FrictionFit", "Validation", "BatchResult", "DemoResult")
PIPELINES = ("identify_valve", "identify_friction", "validate_bundle", "run_batch", "run_demo", "make_plan")


@pytest.mark.parametrize("name", RESULTS)
def test_every_result_type_has_the_protocol(name):
    cls = getattr(identify, name)
    assert issubclass(cls, PipelineResult), name
    assert typing.get_type_hints(cls.summary)["return"] is str, name
    assert typing.get_type_hints(cls.to_dict)["return"] == dict[str, typing.Any], name


@pytest.mark.parametrize("name", PIPELINES)
def test_the_pipelines_are_importable_from_identify(name):
    assert callable(getattr(identify, name))


def test_a_batch_result_prints_tables_and_dumps_strict_json(tmp_path):
    values = {k: None for k in ("Fc", "Fs", "sigma0", "sigma2", "vs", "valve_fit_percent", "tracking_rms_sim",
                                "tracking_rms_log", "fit_y")}
    values.update(Fc=21.5, valve_fit_percent=float("nan"))
    rigs = (RigResult("axis-1", "ok", ("valve", "friction"), None, ("a warning",), values, "b.json", "r"),
            RigResult("axis-2", "failed", (), "valve: no logs", (), dict(values, Fc=None), "c.json", "s"))
    result = BatchResult(str(tmp_path / "RIGS.toml"), rigs)
    text = result.summary()
    assert isinstance(text, str) and text.splitlines() == result.summary_lines()
    assert "axis-2: failed: valve: no logs" in text.splitlines()
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert doc["rigs"][0]["values"]["valve_fit_percent"] is None        # NaN -> null: the one JSON rule
    frame = result.to_pandas()
    assert isinstance(frame, pd.DataFrame) and list(frame.index) == ["axis-1", "axis-2"]
    assert frame.loc["axis-1", "Fc"] == 21.5
    written = result.write(tmp_path)
    assert json.loads(written["json"].read_text()) == doc
