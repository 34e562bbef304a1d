"""Batch executors: the same results in this process and in local processes (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from servopneu.datasets.experiments import stream_seed
from servopneu.identify.errors import UsageError
from servopneu.identify.executor import SerialExecutor, dask_address, map_tasks, open_executor


def seeded_mean(task: tuple[int, str]) -> float:
    """A task that carries its own seed: the mean of 1000 normal draws."""
    seed, name = task
    return float(np.random.default_rng(stream_seed(seed, name)).normal(size=1000).mean())


def failing(task: int) -> int:
    if task == 2:
        raise ValueError("task 2 is bad")
    return task


TASKS = [(7, f"run-{k}") for k in range(6)]


def test_two_processes_give_the_serial_numbers_in_task_order():
    with open_executor(1) as serial:
        assert isinstance(serial, SerialExecutor)
        expected = map_tasks(seeded_mean, TASKS, serial)
    with open_executor(2) as pool:
        got = map_tasks(seeded_mean, TASKS, pool)
    assert got == expected  # bit-identical: each task's seed is its own
    assert len(set(expected)) == len(TASKS)


def test_progress_counts_every_task():
    seen = []
    with open_executor(1) as serial:
        map_tasks(seeded_mean, TASKS[:3], serial, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_a_failing_task_raises_its_own_error():
    with open_executor(1) as serial, pytest.raises(ValueError, match="task 2 is bad"):
        map_tasks(failing, range(4), serial)


def test_an_executor_the_caller_owns_is_used_and_left_open():
    mine = SerialExecutor()
    with open_executor(executor=mine) as ex:
        assert ex is mine


@pytest.mark.parametrize("jobs", [0, -1, 1.5, "2", True])
def test_bad_job_counts_are_usage_errors(jobs):
    with pytest.raises(UsageError, match="--jobs: expected a whole number"):
        with open_executor(jobs):
            pass


def test_jobs_and_executor_together_are_a_usage_error():
    with pytest.raises(UsageError, match="not both"):
        with open_executor(2, "dask://localhost:8786"):
            pass


@pytest.mark.parametrize("given, address", [
    ("dask://10.0.0.5:8786", "tcp://10.0.0.5:8786"),
    ("dask://tls://sched.lab:8786", "tls://sched.lab:8786"),
])
def test_dask_addresses(given, address):
    assert dask_address(given) == address


@pytest.mark.parametrize("given", ["tcp://10.0.0.5:8786", "dask://host", "dask://:8786", "dask://host:port"])
def test_bad_dask_addresses_name_the_expected_form(given):
    with pytest.raises(UsageError, match="expected 'dask://HOST:PORT'"):
        dask_address(given)
