"""Which controller the replay runs: the rig file's ``[controller]`` wins over the log's record,
and ``model_bundle`` (path relative to the rig file) names the parameter set the recorded run's
controller used (docs/reference/rig-file.md).

The sticky rig's lab controller ran on the paper's valve and friction with the true geometry
(datasets/rigs.py), so the truth replays its compensated run only with that model.
"""

from __future__ import annotations

import pytest

from servopneu.identify.validate import validate_bundle
from servopneu.plant import Bundle


@pytest.fixture(scope="module")
def setup(sticky, tmp_path_factory):
    base = tmp_path_factory.mktemp("model")
    truth = Bundle.load(sticky.truth_path)
    Bundle.paper().replace(rig=truth.rig).save(base / "nominal.json")
    log = sticky.directory / "tracking-paper-polynomial-comp.mcap"
    return base, truth, log


def _rig(base, name, model):
    path = base / name
    path.write_text(f'[controller]\nfriction_compensation = true\nmodel_bundle = "{model}"\n')
    return path


def test_model_bundle_of_the_recorded_run_reproduces_it(setup):
    base, truth, log = setup
    result = validate_bundle([log], truth, _rig(base, "nominal.toml", "nominal.json")).logs[0]
    assert result.metrics["controller"]["model"] == str(base / "nominal.json")
    assert result.metrics["controller"]["source"] == f"rig file {base / 'nominal.toml'}"
    assert abs(result.metrics["tracking"]["rms_ratio"] - 1) <= 0.15


def test_a_wrong_model_bundle_is_visible_in_the_tracking(setup):
    """Claiming the run used the true model: the replay then tracks far better than the log (x5+)."""
    base, truth, log = setup
    truth.save(base / "truth.json")
    result = validate_bundle([log], truth, _rig(base, "truth.toml", "truth.json")).logs[0]
    assert result.metrics["tracking"]["rms_ratio"] < 0.2


def test_missing_model_bundle_file_is_bad_input(setup):
    base, truth, log = setup
    with pytest.raises(ValueError, match="nosuch.json"):
        validate_bundle([log], truth, _rig(base, "missing.toml", "nosuch.json"))
