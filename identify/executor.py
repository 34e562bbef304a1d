"""Where batch work runs: in this process, in local processes, or on a Dask cluster.

Every batch of the workbench (Monte Carlo replays, many logs, many rigs, multi-start fits) is a
list of independent tasks, each a picklable module-level function of one argument that carries its
own seed. :func:`open_executor` hands out a :class:`concurrent.futures.Executor` for the place the
user chose and :func:`map_tasks` runs the list on it, results in task order — so the numbers do
not depend on where, or in which order, the tasks ran.

``--jobs N`` uses local processes (a ``forkserver`` pool whose server has the package's compiled
kernels loaded once, so a worker starts in milliseconds, not the seconds of a fresh import);
``--executor dask://HOST:PORT`` submits to a running ``dask.distributed`` scheduler (the optional
extra ``pip install -e '.[dask]'``).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

from .errors import UsageError

T = TypeVar("T")
R = TypeVar("R")

#: scheme of an executor address given on the command line
DASK_SCHEME = "dask://"
#: modules a local worker process imports before its first task (compiled kernels load from cache;
#: the Monte Carlo replay's module, so a worker does not import the validation stack itself)
WORKER_PRELOAD = ("servopneu.plant.simulator", "servopneu.controller.loop", "servopneu.identify.validate.montecarlo",
                  "servopneu.identify.friction.windowfit")
#: seconds to wait for a Dask scheduler before giving up
DASK_CONNECT_TIMEOUT = 10.0


class SerialExecutor(Executor):
    """An executor that runs each task at submission, in this process (``--jobs 1``).

    Exceptions are stored on the returned future, as a pool would, so callers handle every
    executor the same way.
    """

    def submit(self, fn: Callable[..., R], /, *args: Any, **kwargs: Any) -> Future[R]:
        future: Future[R] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            future.set_exception(exc)
        return future


def check_jobs(jobs: int | None) -> int:
    """Check a worker count.

    Parameters
    ----------
    jobs : int or None
        Number of local processes; None means 1.

    Returns
    -------
    int
        The count.

    Raises
    ------
    UsageError
        ``jobs`` is not a whole number of at least 1.
    """
    if jobs is None:
        return 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise UsageError(f"--jobs: expected a whole number of processes >= 1, found {jobs!r}")
    return jobs


def dask_address(executor: str) -> str:
    """The scheduler address of a ``dask://HOST:PORT`` executor string.

    Parameters
    ----------
    executor : str
        ``dask://HOST:PORT`` (TCP) or ``dask://SCHEME://HOST:PORT`` (e.g. ``tls://``).

    Returns
    -------
    str
        The address ``distributed.Client`` takes (``tcp://HOST:PORT``).

    Raises
    ------
    UsageError
        Not a ``dask://`` address, or no host and port in it.
    """
    if not isinstance(executor, str) or not executor.startswith(DASK_SCHEME):
        raise UsageError(f"--executor: expected 'dask://HOST:PORT', found {executor!r}")
    rest = executor[len(DASK_SCHEME):]
    address = rest if "://" in rest else f"tcp://{rest}"
    host_port = address.split("://", 1)[1]
    host, _, port = host_port.rpartition(":")
    if not host or not port.isdigit():
        raise UsageError(f"--executor: expected 'dask://HOST:PORT' with a numeric port, found {executor!r}")
    return address


def jobs_argument(value: str) -> int:
    """``type=`` of ``--jobs N``: refused when parsing, before any work.

    Parameters
    ----------
    value : the text given

    Returns
    -------
    int : the count (>= 1)

    Raises
    ------
    argparse.ArgumentTypeError : not a whole number of at least 1.
    """
    import argparse

    try:
        return check_jobs(int(value))
    except (ValueError, UsageError):
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1, found {value}") from None


def executor_argument(value: str) -> str:
    """``type=`` of ``--executor dask://HOST:PORT``: the address's form and dask.distributed installed,
    checked when parsing (whether the scheduler answers is :func:`check_scheduler`'s, after parsing,
    so that a conflict with ``--jobs`` is named first).

    Parameters
    ----------
    value : the text given

    Returns
    -------
    str : ``value``

    Raises
    ------
    argparse.ArgumentTypeError : a malformed address, or no dask.distributed.
    """
    import argparse
    import importlib.util

    try:
        dask_address(value)
    except UsageError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--executor: ")) from None
    if importlib.util.find_spec("distributed") is None:
        raise argparse.ArgumentTypeError(f"{value}: needs dask.distributed, which is not installed "
                                         "(pip install -e '.[dask]')")
    return value


def check_scheduler(executor: str | None) -> None:
    """Refuse, before any work, an ``--executor`` whose scheduler does not answer (a TCP connection
    within :data:`DASK_CONNECT_TIMEOUT`).

    Parameters
    ----------
    executor : ``dask://HOST:PORT``, or None (local processes: nothing to check)

    Raises
    ------
    UsageError : nothing listens at the address.
    """
    import socket

    if executor is None:
        return
    address = dask_address(executor)
    host, _, port = address.split("://", 1)[1].rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=DASK_CONNECT_TIMEOUT).close()
    except OSError as exc:
        raise UsageError(f"--executor {executor}: no Dask scheduler answers at {address} "
                         f"({exc.strerror or exc})") from None


def _ignore_interrupts() -> None:
    """A local worker leaves Ctrl-C to the command (which stops the pool): no traceback per worker."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_pool(jobs: int) -> ProcessPoolExecutor:
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(WORKER_PRELOAD))
    else:  # pragma: no cover - Windows and macOS without forkserver
        context = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_ignore_interrupts)


@contextmanager
def _dask_executor(executor: str) -> Iterator[Executor]:
    address = dask_address(executor)
    try:
        from distributed import Client
    except ImportError:
        raise UsageError(f"--executor {executor}: needs dask.distributed, which is not installed "
                         "(pip install -e '.[dask]')") from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--executor {executor}: no Dask scheduler answered at {address} ({exc})") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


@contextmanager
def open_executor(jobs: int | None = 1, executor: str | Executor | None = None) -> Iterator[Executor]:
    """An executor for a batch: this process, ``jobs`` local processes, or a Dask cluster.

    Parameters
    ----------
    jobs : int or None
        Local processes (1: run in this process, no pool). Must be 1 or None when ``executor``
        is given.
    executor : str, Executor or None
        ``"dask://HOST:PORT"`` for a running Dask scheduler, or an executor the caller owns
        (used as it is and not shut down).

    Yields
    ------
    concurrent.futures.Executor
        Shut down (or disconnected) when the block ends.

    Raises
    ------
    UsageError
        Both ``jobs`` > 1 and ``executor``; a bad address; Dask not installed or not answering.
    """
    jobs = check_jobs(jobs)
    if executor is not None:
        if jobs != 1:
            raise UsageError(f"--jobs {jobs} and --executor: give one of them, not both")
        if isinstance(executor, Executor):
            yield executor
            return
        with _dask_executor(executor) as remote:
            yield remote
        return
    if jobs == 1:
        yield SerialExecutor()
        return
    pool = _local_pool(jobs)
    try:
        yield pool
    except KeyboardInterrupt:
        # Ctrl-C: do not wait for the running tasks (minutes of fitting); the workers ignore SIGINT, so
        # they are ended here (the pool has no public way to end running tasks before Python 3.14)
        processes = getattr(pool, "_processes", None) or {}
        for process in list(processes.values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True, cancel_futures=True)


def map_tasks(fn: Callable[[T], R], tasks: Iterable[T], executor: Executor,
              progress: Callable[[int, int], None] | None = None) -> list[R]:
    """Run ``fn`` on every task on ``executor``; the results in task order.

    Parameters
    ----------
    fn : callable
        A module-level function of one argument (pickled for processes and clusters).
    tasks : iterable
        The arguments, each carrying what makes its result reproducible (its seed).
    executor : concurrent.futures.Executor
        From :func:`open_executor`.
    progress : callable, optional
        Called as ``progress(done, total)`` as results arrive, in task order.

    Returns
    -------
    list
        ``[fn(task) for task in tasks]``, whichever executor ran them.

    Raises
    ------
    Exception
        The first failing task's exception (in task order), after cancelling the rest.
    """
    if isinstance(executor, SerialExecutor):
        # it would run every task at submission: run them in turn so progress is reported as each ends
        tasks = list(tasks)
        results = []
        for done, task in enumerate(tasks, start=1):
            results.append(fn(task))
            if progress is not None:
                progress(done, len(tasks))
        return results
    futures = [executor.submit(fn, task) for task in tasks]
    results = []
    try:
        for done, future in enumerate(futures, start=1):
            results.append(future.result())
            if progress is not None:
                progress(done, len(futures))
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return results
