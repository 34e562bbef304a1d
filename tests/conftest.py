"""Suite-wide settings. The suite runs on pytest-xdist's workers (pyproject: ``-n auto --dist loadfile``:
a module's fixtures stay in one process); each worker keeps its own data-set cache (``XDG_CACHE_HOME``
under its temporary directory), so two workers never write one cached data set at once and the
user's ``~/.cache/servopneu`` is never touched."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _own_data_set_cache(tmp_path_factory: pytest.TempPathFactory):
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.getbasetemp() / "cache")
    yield
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old
