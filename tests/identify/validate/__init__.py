"""Tests of servopneu.identify.validate. A package, so that its conftest is ``validate.conftest``
and does not shadow the ``conftest`` module that tests/identify/logs import by name."""
