"""The workbench's one JSON rule (plant/json_values.py): non-finite numbers become null, numpy
scalars the Python values they hold, containers lists and string-keyed objects; anything else is
an error naming where it was found."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from servopneu.plant import json_ready


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan"), np.float32("inf"),
                                   np.float16("-inf")])
def test_a_number_that_is_not_finite_becomes_null(value):
    assert json_ready(value) is None


@pytest.mark.parametrize(("value", "expected", "kind"), [
    (np.float64(0.1), 0.1, float), (np.float32(0.5), 0.5, float), (np.int64(-7), -7, int),
    (np.uint8(255), 255, int), (np.bool_(True), True, bool), (np.bool_(False), False, bool),
    (True, True, bool), (3, 3, int), (2.5e-300, 2.5e-300, float), (-0.0, -0.0, float),
])
def test_numbers_become_the_python_value_they_hold(value, expected, kind):
    out = json_ready(value)
    assert type(out) is kind and out == expected


def test_containers_are_converted_all_the_way_down():
    value = {"a": (1, np.float64(np.nan), [np.arange(3), {"b": np.array([[0.5, np.inf]])}]),
             7: Path("logs") / "run.mcap", "c": None, "d": "text"}
    out = json_ready(value)
    assert out == {"a": [1, None, [[0, 1, 2], {"b": [[0.5, None]]}]], "7": str(Path("logs") / "run.mcap"),
                   "c": None, "d": "text"}
    # what the workbench writes: strict JSON, read back unchanged
    assert json.loads(json.dumps(out, allow_nan=False)) == out
    assert type(out["a"][2][0][0]) is int


def test_the_input_is_not_modified():
    value = {"x": [np.float64(np.nan)]}
    json_ready(value)
    assert math.isnan(value["x"][0])


def test_an_object_without_json_form_is_named_by_its_key_path():
    with pytest.raises(TypeError, match=r"metrics\.logs\[1\]\.when: expected a JSON value .* found complex"):
        json_ready({"logs": [{}, {"when": 1j}]}, "metrics")
    with pytest.raises(TypeError, match="found set"):
        json_ready({1, 2})
