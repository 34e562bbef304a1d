"""A fast start (issue 7 item 9): ``import servopneu.identify`` and ``identify --help`` import
none of the heavy parts (numba, the controller, the data-set generator). A test of the import
graph, not of time (scripts/bench.py measures the time)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("numba", "servopneu.controller", "servopneu.datasets")


def _heavy_after(code: str) -> list[str]:
    probe = f"{code}\nimport sys\nprint(sorted(m for m in sys.modules if m.startswith({HEAVY!r})))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return eval(out.strip().splitlines()[-1])  # a printed list of module names


def test_import_identify_is_light():
    assert _heavy_after("import servopneu.identify") == []


def test_help_is_light():
    assert _heavy_after("from servopneu.identify import cli\nassert cli.main(['--help']) == 0") == []


def test_help_imports_neither_pandas_nor_the_plant():
    code = "from servopneu.identify import cli\ncli.main(['--help'])\nimport sys\n" \
           "print(sorted(m for m in sys.modules if m.startswith(('pandas', 'servopneu.plant'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_public_names_still_load_on_use():
    import servopneu.identify as identify

    for name in identify.__all__:
        assert getattr(identify, name) is not None
    with pytest.raises(AttributeError, match="has no attribute 'read_log_sets'"):
        identify.read_log_sets  # noqa: B018


def test_signal_names_match_the_workbench_layout():
    """SIGNAL_NAMES is defined once (plant.signals); the log writer's units and the reader's names
    are that one definition."""
    from servopneu.datasets.logformat import SIGNAL_UNITS
    from servopneu.identify import SIGNAL_NAMES
    from servopneu.plant import signals

    assert SIGNAL_NAMES is signals.SIGNAL_NAMES and SIGNAL_UNITS is signals.SIGNAL_UNITS
