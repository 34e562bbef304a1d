"""The tutorials' examples (docs/tutorials/*.md) run as written and print what they show, by the rules of
tests/test_docs_examples.py; a module of their own so that pytest-xdist, which gives each module one
worker, runs the tutorials' full calibration beside the other pages' examples."""

from __future__ import annotations

import pytest
import test_docs_examples as docs


@pytest.fixture(scope="module")
def sessions():
    """Per tutorial page: its scratch directory and its Python namespace."""
    return {}


def test_there_are_tutorials():
    assert {e.page.name for e in docs.EXAMPLES if docs.is_tutorial(e)} >= {"demo.md", "calibrate.md"}


@pytest.mark.parametrize("example", [docs._param(e) for e in docs.EXAMPLES if docs.is_tutorial(e)])
def test_tutorial_prints_what_the_page_shows(example, sessions, tmp_path_factory, monkeypatch, shared_data):
    docs.check_example(example, sessions, tmp_path_factory, monkeypatch, shared_data)
