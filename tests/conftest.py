"""Suite-wide settings. The suite runs on pytest-xdist's workers (pyproject: ``-n auto --dist loadfile``:
a module's fixtures stay in one process); modules marked ``heavy`` are handed out first, the others
in collection order, so that no worker starts a long module when the other is nearly done. Synthetic data sets, identified bundles and the demo's run
are shared by every worker of a session (:mod:`datacache`, the ``shared_data`` fixture), built once
under a lock; ``XDG_CACHE_HOME`` points into that shared directory, so the default data set is
generated once a session and the user's ``~/.cache/servopneu`` is never touched."""

from __future__ import annotations

import os

import pytest
from datacache import SharedData, session_root


@pytest.fixture(scope="session")
def shared_data(tmp_path_factory: pytest.TempPathFactory) -> SharedData:
    """The session's shared data sets and bundles (:class:`datacache.SharedData`)."""
    return SharedData(session_root(tmp_path_factory.getbasetemp(), os.environ.get("PYTEST_XDIST_WORKER")))


@pytest.fixture(scope="session", autouse=True)
def _shared_data_set_cache(shared_data: SharedData):
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(shared_data.xdg_cache_home)
    yield
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests of modules marked ``heavy`` first, each group in collection order (xdist's loadfile
    hands out modules in this order: ``--no-loadscope-reorder``)."""
    heavy = [item for item in items if item.get_closest_marker("heavy") is not None]
    if heavy:
        chosen = set(map(id, heavy))
        items[:] = heavy + [item for item in items if id(item) not in chosen]
