"""The format reference pages (``docs/reference/*.md``) describe what the code writes and reads today.

Each page has a ``## Schema`` section (a table whose first column is a field path in backticks) and an
``## Example`` section (a fenced JSON or TOML block); a page with two formats names them
(``## Schema: batch.json``). Field paths: ``a.b`` is key ``b`` of object ``a``, ``a[]`` an item of list
``a``, ``*`` a key of the user's or the data's choosing. This module makes each file the way users get
it (a command, or the library function behind it, on small synthetic input) and checks that the
page's schema table and its example name exactly the fields the file has — so the reference cannot
drift from the code.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

REFERENCE = Path(__file__).resolve().parents[1] / "docs" / "reference"
FENCE = re.compile(r"^```(\w+)[^\n]*\n(.*?)^```[ \t]*$", flags=re.S | re.M)


def field_paths(obj: Any, maps: tuple[str, ...] = (), prefix: str = "", opaque: tuple[str, ...] = ()) -> Iterator[str]:
    """Every field path of a parsed document; keys of the objects at ``maps`` paths become ``*``, and
    what is inside an ``opaque`` path (a free-form object the reference does not itemise) is skipped."""
    if prefix in opaque:
        return
    if isinstance(obj, Mapping):
        for key, value in obj.items():
            name = "*" if prefix in maps else key
            path = f"{prefix}.{name}" if prefix else name
            yield path
            yield from field_paths(value, maps, path, opaque)
    elif isinstance(obj, list):
        for item in obj:
            yield from field_paths(item, maps, f"{prefix}[]", opaque)


def sections(page: str) -> dict[str, str]:
    """``## `` headings -> their text."""
    text = (REFERENCE / page).read_text(encoding="utf-8")
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return {parts[k].strip(): parts[k + 1] for k in range(1, len(parts), 2)}


def schema_rows(page: str, name: str = "") -> dict[str, str]:
    """A page's schema table: field path -> its "required" cell."""
    text = sections(page)[f"Schema: {name}" if name else "Schema"]
    rows = [[cell.strip() for cell in line.strip().strip("|").split(" | ")] for line in text.splitlines()
            if line.startswith("| `")]
    return {row[0].strip("`"): row[3] for row in rows}


def schema(page: str, name: str = "") -> set[str]:
    """The field paths of a page's schema table."""
    return set(schema_rows(page, name))


def example(page: str, name: str = "") -> Any:
    """A page's example, parsed."""
    lang, body = FENCE.search(sections(page)[f"Example: {name}" if name else "Example"]).groups()
    return json.loads(body) if lang == "json" else tomllib.loads(body)


def assert_documented(page: str, written: Any, maps: tuple[str, ...] = (), name: str = "", *,
                      opaque: tuple[str, ...] = (), table: set[str] | None = None, shown: Any = None) -> None:
    """The page's schema (or ``table``) and example (or ``shown``) name exactly the fields of ``written``."""
    have = set(field_paths(written, maps, opaque=opaque))
    table = schema(page, name) if table is None else table
    shown = set(field_paths(example(page, name) if shown is None else shown, maps, opaque=opaque))
    assert table == have, (f"docs/reference/{page} schema {name}: not written {sorted(table - have)}, "
                           f"not documented {sorted(have - table)}")
    assert shown == have, (f"docs/reference/{page} example {name}: not written {sorted(shown - have)}, "
                           f"not shown {sorted(have - shown)}")


def test_field_paths():
    doc = {"a": 1, "b": [{"c": 2}, {"d": 3}], "m": {"x": {"v": 1}, "y": {"v": 2}}}
    assert sorted(set(field_paths(doc, maps=("m",)))) == ["a", "b", "b[].c", "b[].d", "m", "m.*", "m.*.v"]


# --- the rig file (read) ---------------------------------------------------------------------------

def _rig_file_fields() -> dict[str, Any]:
    """Every key a rig file may have, from the classes that read it."""
    from servopneu.controller import ControllerSettings
    from servopneu.identify.logs.rigfile import SignalSpec
    from servopneu.plant import RigGeometry

    signal = {f.name: None for f in dataclasses.fields(SignalSpec) if f.init}
    return {"rig": {f.name: None for f in dataclasses.fields(RigGeometry)}, "signals": {"y": signal},
            "controller": dict.fromkeys(ControllerSettings.keys())}


def test_rig_file_reference_lists_every_key_the_reader_accepts():
    have = set(field_paths(_rig_file_fields(), maps=("signals",)))
    table = schema("rig-file.md")
    assert table == have, f"rig-file.md: not accepted {sorted(table - have)}, not documented {sorted(have - table)}"


def test_rig_file_example_is_what_the_writer_writes_and_loads(tmp_path):
    from servopneu.datasets.logformat import ros2_rig_toml
    from servopneu.identify import load_rig_file
    from servopneu.plant import Bundle

    shown = example("rig-file.md")
    written = tomllib.loads(ros2_rig_toml(tuple(shown["signals"]), rig=Bundle.paper().rig,
                                          units={"u": (1.0, shown["signals"]["u"]["offset"])},
                                          controller=shown["controller"]))
    assert set(field_paths(shown, ("signals",))) == set(field_paths(written, ("signals",)))
    assert shown == written
    path = tmp_path / "rig.toml"
    path.write_text(FENCE.search(sections("rig-file.md")["Example"]).group(2), encoding="utf-8")
    assert load_rig_file(path).signals["u"].offset == -5.0   # the reader takes it as it stands


# --- inspect --json ---------------------------------------------------------------------------------

def test_inspect_json_reference(tmp_path):
    from servopneu.datasets.logformat import ros2_rig_toml, write_ros2_log
    from servopneu.identify.logs.inspection import inspect_logs

    t = np.arange(200) * 1e-3
    frame = pd.DataFrame({"t": t, "y": 0.5 + 0.0 * t, "p1": 3e5 + 0.0 * t, "p2": 3e5 + 0.0 * t, "ps": 7e5 + 0.0 * t,
                          "u": np.sin(t)})
    log = write_ros2_log(tmp_path / "log.mcap", frame, seed=1)
    rig = tmp_path / "rig.toml"
    rig.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u")))
    document = inspect_logs([str(log)], str(rig), keep_going=True).document()
    assert_documented("inspect-json.md", document, maps=("logs[].signals",))


# --- the batch manifest and batch.json --------------------------------------------------------------

def test_batch_manifest_reference_lists_every_rig_key():
    from servopneu.identify.batch import RIG_KEYS

    have = {"rig", *(f"rig[].{k}" for k in RIG_KEYS)}
    assert schema("batch-manifest.md", "RIGS.toml") == have
    assert set(field_paths(example("batch-manifest.md", "RIGS.toml"))) == have


@pytest.mark.slow
def test_batch_json_reference(tmp_path, monkeypatch):
    from servopneu.datasets import generate
    from servopneu.identify.batch import run_batch

    monkeypatch.chdir(tmp_path)
    generate("paper", "axis-1/valve", experiments="valve", seed=3, quick=True)
    Path("RIGS.toml").write_text('[[rig]]\nname = "axis-1"\nvalve = "axis-1/valve/valve-*.mcap"\n'
                                 'bundle = "axis-1/bundle.json"\n')
    written = json.loads(run_batch("RIGS.toml").write()["json"].read_text())
    assert_documented("batch-manifest.md", written, name="batch.json")


# --- the bundle -------------------------------------------------------------------------------------

BUNDLE_MAPS = ("valve.fit.parameters", "valve.fit.families", "valve.paths", "friction.parameters",
               "friction.fit.parameters", "provenance.sections")
#: free-form objects the reference describes but does not itemise
BUNDLE_OPAQUE = ("valve.fit.settings", "friction.fit.settings", "valve.fit.data[].segments", "friction.fit.data[].segments")


def _bundle_schema(model: str, friction: bool) -> set[str]:
    """The bundle page's rows for one valve model, with or without the friction section."""
    other = {"perondi-guenther": "iso6358", "iso6358": "perondi-guenther"}[model]
    return {path for path, required in schema_rows("bundle.md").items()
            if required != other and (friction or not path.startswith("friction"))}


def _valve_bundle(rig: str, tmp_path: Path) -> dict[str, Any]:
    from servopneu.datasets import default_dataset, generate
    from servopneu.identify.valve import identify_valve, write_valve_bundle

    # the paper rig's default data set is shared with the rest of the suite
    data = default_dataset() if rig == "paper" else generate(rig, tmp_path / "data", experiments="valve", seed=3,
                                                              quick=True)
    out = tmp_path / "bundle.json"
    write_valve_bundle(identify_valve(data.paths("valve-step")), out)
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.mark.parametrize("rig, model", [("paper", "perondi-guenther"), ("iso-valve", "iso6358")])
def test_bundle_reference_valve_section(rig, model, tmp_path):
    written = _valve_bundle(rig, tmp_path)
    assert written["valve"]["model"] == model
    have = set(field_paths(written, BUNDLE_MAPS, opaque=BUNDLE_OPAQUE))
    table = _bundle_schema(model, friction=False)
    assert table == have, f"bundle.md ({model}): not written {sorted(table - have)}, not documented {sorted(have - table)}"


def test_bundle_example_is_a_bundle_the_loader_reads(tmp_path):
    from servopneu.plant import Bundle

    shown = example("bundle.md")
    path = tmp_path / "bundle.json"
    path.write_text(json.dumps(shown), encoding="utf-8")
    bundle = Bundle.load(path)
    assert bundle.valve is not None and bundle.friction is not None
    assert set(field_paths(shown, BUNDLE_MAPS, opaque=BUNDLE_OPAQUE)) == _bundle_schema("perondi-guenther", friction=True)


@pytest.fixture(scope="module")
def identified_bundle(tmp_path_factory) -> Path:
    """The default data set's bundle as identify valve and identify friction write it (slow to make)."""
    from servopneu.datasets import default_dataset
    from servopneu.identify.friction import identify_friction, write_friction
    from servopneu.identify.valve import identify_valve, write_valve

    data = default_dataset()
    out = tmp_path_factory.mktemp("identified") / "bundle.json"
    write_valve(identify_valve(data.paths("valve-step")), out)
    write_friction(identify_friction(data.paths("motion") + data.paths("presliding")), out)
    return out


@pytest.mark.slow
def test_bundle_reference_with_friction(identified_bundle):
    """The whole bundle, both sections (the example's shape)."""
    assert_documented("bundle.md", json.loads(identified_bundle.read_text(encoding="utf-8")), BUNDLE_MAPS,
                      opaque=BUNDLE_OPAQUE, table=_bundle_schema("perondi-guenther", friction=True))


# --- metrics.json -----------------------------------------------------------------------------------

METRICS_OPAQUE = ("bundle.provenance", "logs[].controller.settings")


def _metrics(logs: list[Path], bundle: Any, out: Path, **kwargs: Any) -> dict[str, Any]:
    from servopneu.identify.validate import validate_bundle, write_outputs

    write_outputs(validate_bundle(logs, bundle, **kwargs), out)
    return json.loads((out / "metrics.json").read_text(encoding="utf-8"))


def test_metrics_json_reference(tmp_path):
    from servopneu.datasets import default_dataset

    data = default_dataset()
    # a valve log beside the polynomial tracking log (which holds twice): it cannot be validated, so
    # ``skipped`` has an entry
    written = _metrics(data.paths("tracking")[:1] + data.paths("valve-step")[:1], data.truth_path, tmp_path)
    assert len(written["logs"]) == 1 and len(written["skipped"]) == 1 and written["logs"][0]["holds"]
    table = {p for p, required in schema_rows("metrics-json.md").items() if required != "with `--monte-carlo`"}
    shown = example("metrics-json.md")            # made with --monte-carlo: without its two objects
    del shown["settings"]["monte_carlo"]
    for log in shown["logs"]:
        del log["monte_carlo"]
    # the example's sine run never rests (no holds) and every log of it was validated (none skipped):
    # those two lists' items come from the run here
    assert shown["skipped"] == [] and all(log["holds"] == [] for log in shown["logs"])
    shown["skipped"] = written["skipped"]
    for log in shown["logs"]:
        log["holds"] = written["logs"][0]["holds"]
    assert_documented("metrics-json.md", written, opaque=METRICS_OPAQUE, table=table, shown=shown)


@pytest.mark.slow
def test_metrics_json_reference_monte_carlo(identified_bundle, tmp_path):
    from servopneu.datasets import default_dataset

    data = default_dataset()
    written = _metrics(data.paths("tracking")[-1:] + data.paths("valve-step")[:1], identified_bundle, tmp_path,
                       monte_carlo=2)
    shown = example("metrics-json.md")
    shown["skipped"] = written["skipped"]         # as above
    assert written["logs"][0]["holds"] == []      # the same sine run as the example's: it never rests
    # a hold's fields are checked on the polynomial run (test_metrics_json_reference)
    table = {p for p in schema_rows("metrics-json.md") if not p.startswith("logs[].holds[].")}
    assert_documented("metrics-json.md", written, opaque=METRICS_OPAQUE, table=table, shown=shown)


# --- plan.json --------------------------------------------------------------------------------------

def test_plan_json_reference(tmp_path):
    from servopneu.datasets.logformat import ros2_rig_toml
    from servopneu.identify.plan import PlanSettings, make_plan
    from servopneu.identify.plan.write import plan_record
    from servopneu.plant import Bundle

    rig = tmp_path / "rig.toml"
    rig.write_text(ros2_rig_toml(("y", "p1", "p2", "ps", "u", "y_ref"), rig=Bundle.paper().rig))
    record = json.loads(json.dumps(plan_record(make_plan(rig))))   # as plan.json holds it
    assert_documented("plan-json.md", record, opaque=("settings",))
    assert set(record["settings"]) == {f.name for f in dataclasses.fields(PlanSettings)}
    assert set(example("plan-json.md")["settings"]) == set(record["settings"])
