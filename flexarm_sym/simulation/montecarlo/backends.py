"""Where the samples run: in this process, on local processes, or on a Dask cluster.

A backend is three callables (:class:`Backend`): ``submit(fn, *args)`` gives a future,
``as_completed(futures)`` yields them as they finish and ``shutdown(kill=False)`` ends the
workers (``kill=True``: now, the study was interrupted). :func:`study_backend` is the one
place a study's backend is chosen: a new backend is a function returning a Backend and one
line there.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from typing import Any, NamedTuple

from ...errors import SettingsError


class Backend(NamedTuple):
    """What runs a study's samples: ``submit(fn, *args)``, ``as_completed(futures)``, ``shutdown(kill=False)``.

    ``kind`` names it in summary.json: ``"processes"`` (this process or local ones), ``"dask"``
    or ``"threads"`` (the C fast path in this process); ``engine`` is what runs each sample:
    ``"python"`` or ``"c"`` (the C fast path: in this process, or on the Dask workers).
    """

    submit: Callable[..., Any]
    as_completed: Callable[[list[Any]], Iterable[Any]]
    shutdown: Callable[..., None]
    kind: str = "processes"
    engine: str = "python"


class _Deferred:
    """An in-process future: the call runs when its result is asked for, in submission order."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self._fn, self._args = fn, args

    def result(self) -> Any:
        return self._fn(*self._args)


def _in_order(futures: list[Any]) -> Iterator[Any]:
    return iter(futures)


def in_process() -> Backend:
    """This process, one sample after the other (each run when the study collects it).

    Returns
    -------
    Backend
        The in-process backend (its shutdown does nothing).
    """
    return Backend(lambda fn, *a: _Deferred(fn, a), _in_order, lambda kill=False: None)


def processes(workers: int) -> Backend:
    """``workers`` local processes (spawned; each ignores Ctrl-C and leaves it to this process).

    Parameters
    ----------
    workers : int
        The number of processes.

    Returns
    -------
    Backend
        A ProcessPoolExecutor's; ``shutdown(kill=True)`` terminates the running workers.
    """
    import concurrent.futures as cf
    import multiprocessing
    import os

    from ...interrupt import worker_start

    pool = cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=worker_start,
        initargs=(os.getpid(),),
    )

    def stop(kill: bool = False) -> None:
        if kill:  # interrupted: a running sample is lost anyway (its row is not written)
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                with contextlib.suppress(OSError, AttributeError):
                    proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)

    return Backend(pool.submit, cf.as_completed, stop)


def dask(workers: int, scheduler: str) -> Backend:
    """A Dask cluster: ``"local"`` starts a LocalCluster of ``workers``, ``"tcp://host:port"`` joins one.

    Parameters
    ----------
    workers : int
        The LocalCluster's workers (for ``"local"``).
    scheduler : str
        ``"local"`` or the scheduler's address.

    Returns
    -------
    Backend
        The Dask client's.

    Raises
    ------
    SettingsError
        If dask.distributed is not installed or the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SettingsError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client, cluster = Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SettingsError(f"--scheduler {scheduler}: cannot connect ({exc})") from None

    def shutdown(kill: bool = False) -> None:
        client.close()
        if cluster is not None:
            cluster.close()

    return Backend(lambda fn, *a: client.submit(fn, *a, pure=False), as_completed, shutdown, "dask")


def _executor(workers: int, scheduler: str | None) -> Backend:
    """Local processes, or Dask with a ``scheduler`` (what ``flexarm tune`` runs its trials on)."""
    return processes(workers) if scheduler is None else dask(workers, scheduler)


class _NextRow:
    """A future of the C fast path: its result is the next row the batch gives."""

    def __init__(self, rows: Iterator[Any]) -> None:
        self._rows = rows

    def result(self) -> Any:
        return next(self._rows)


def c_fast_path(rows: Iterator[Any]) -> Backend:
    """The C fast path's rows (:func:`flexarm_sym.simulation.c_backend.sample_rows`) as a backend.

    The batch runs the samples on threads in C in its own order; each collected future takes
    the next (row, wall, cpu) it yields, so the study files them as they come.

    Parameters
    ----------
    rows : iterator of (row, wall_s, cpu_s)
        The batch's rows, one per sample of the study's ``todo``.

    Returns
    -------
    Backend
        Its submit ignores the sample function (the batch runs the samples).
    """
    return Backend(
        lambda fn, *a: None, lambda futures: (_NextRow(rows) for _ in futures), lambda kill=False: None, "threads", "c"
    )


class _Row:
    """A row the C fast path's Dask task has given (the task is done)."""

    def __init__(self, row: Any) -> None:
        self._row = row

    def result(self) -> Any:
        return self._row


def c_on_dask(cluster: Backend, base: Any, todo: list[int], chunk: int) -> Backend:
    """The C fast path on a Dask cluster: each task runs ``chunk`` samples in C on its worker.

    Each worker builds, or loads from its disk cache, the study's library on its first task
    (:func:`flexarm_sym.simulation.c_backend.chunk_rows`) and runs its samples on one thread
    (the task releases the GIL: a worker of several threads runs as many tasks at once). The
    rows are filed as their task completes.

    Parameters
    ----------
    cluster : Backend
        :func:`dask`'s.
    base : Settings
        The study's base settings.
    todo : list of int
        The samples to run.
    chunk : int
        Samples per task.

    Returns
    -------
    Backend
        Its submit ignores the sample function (the tasks run the samples); shutdown is the
        cluster's. Its rows raise SettingsError (one line: the worker's host and the fix) when a
        worker cannot build the library; the rows filed before stay.
    """
    from ..c_backend import WorkerCannotBuild, chunk_rows

    def rows(futures: list[Any]) -> Iterator[Any]:
        parts = [todo[k : k + chunk] for k in range(0, len(todo), chunk)]
        tasks = [cluster.submit(chunk_rows, base, part) for part in parts]
        for task in cluster.as_completed(tasks):
            try:
                done = task.result()
            except WorkerCannotBuild as exc:
                raise SettingsError(str(exc)) from None
            for row in done:
                yield _Row(row)

    return Backend(lambda fn, *a: None, rows, cluster.shutdown, "dask", "c")


def study_backend(
    workers: int, scheduler: str | None, engine: str = "python", base: Any = None, todo: list[int] | None = None
) -> Backend:
    """The backend a study runs on: the one place it is chosen.

    Parameters
    ----------
    workers : int
        Parallel workers (1 without a scheduler: this process); threads on the C fast path.
    scheduler : str, optional
        ``"local"`` or ``"tcp://host:port"`` for Dask; None for local processes.
    engine : {"python", "c"}
        ``"c"``: the C fast path where the settings allow it (else, said in one line, Python):
        on ``workers`` threads in this process, or with a ``scheduler`` on the Dask workers.
    base : Settings, optional
        The study's base settings (for ``engine = "c"``).
    todo : list of int, optional
        The samples to run (for ``engine = "c"``).

    Returns
    -------
    Backend
        In this process, local processes, Dask, or the C fast path (in this process or on Dask).

    Raises
    ------
    SettingsError
        If the Dask scheduler cannot be reached, or dask.distributed is not installed.
    """
    if engine == "c":
        from ..c_backend import DASK_CHUNK, sample_rows

        # in this process first: it says why the C cannot run (and the study runs on Python), or
        # compiles the library into the disk cache a local cluster's workers then load
        rows = sample_rows(base, todo or [], workers)
        if rows is not None and scheduler is None:
            return c_fast_path(rows)
        if rows is not None:
            return c_on_dask(dask(workers, str(scheduler)), base, todo or [], DASK_CHUNK)
    if workers == 1 and scheduler is None:
        return in_process()
    return _executor(workers, scheduler)
