"""``run_study``: a study run, or resumed, into its folder."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...errors import SettingsError
from ...outputs import claim_folder, write_json
from ...settings import Settings, settings_hash, settings_to_toml
from .backends import Backend, study_backend
from .drawing import study_base
from .figures import save_figures
from .files import _DERIVED, STUDY_FILES, STUDY_RECORD, _SampleFiles, read_study, study_columns
from .samples import COLUMNS, _timed_sample
from .statistics import summarise_study


class StudyStopped(RuntimeError):
    """A worker died before the study was complete; the completed rows are written."""


@dataclass
class Study:
    """What :func:`run_study` did."""

    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    out: Path
    complete: bool
    wall_s: float
    samples_per_s: float
    files: list[Path] = field(default_factory=list)


def _config(base: Settings, columns: tuple[str, ...] = COLUMNS) -> dict[str, Any]:
    return {"settings_toml": settings_to_toml(base), "columns": list(columns)}


def run_study(
    settings: Settings,
    out: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    overwrite: bool = False,
    backend: str = "python",
) -> Study:
    """Run (or complete, with ``resume``) the study of ``settings.montecarlo`` into ``out``.

    Writes ``samples.csv``, ``timings.csv`` (wall and CPU time of each sample), ``study.json``
    (the settings it ran, to check a resume against), ``summary.json`` (with the package's
    version and the study's settings hash) and the figures. The folder is held for the whole
    study (:func:`~flexarm_sym.outputs.claim_folder`): a second study into it is refused, and
    so is a new study into a folder that holds another one, unless ``overwrite``. summary.json
    and the figures describe samples.csv: they are removed when the study starts and written
    when it ends, so an interrupted folder holds a resumable study and no stale summary. A
    KeyboardInterrupt (Ctrl-C, SIGTERM) or a dead worker stops the study with the completed
    rows written; call again with ``resume=True``.

    Parameters
    ----------
    settings : Settings
        The configured settings; ``montecarlo.*`` sets the study.
    out : str or Path
        The study's folder.
    workers : int
        Parallel workers (1: in this process).
    scheduler : str, optional
        ``"local"`` (a Dask LocalCluster of ``workers``) or ``"tcp://host:port"``; default
        local processes.
    resume : bool
        Complete the study in ``out`` without redoing its rows.
    progress : callable, optional
        ``progress(done, n)`` after each sample.
    overwrite : bool
        Remove the files of a study already in ``out`` and start afresh.
    backend : {"python", "c"}
        ``"c"``: the C fast path (:mod:`flexarm_sym.simulation.c_backend`) on ``workers``
        threads in this process, or with a ``scheduler`` on the Dask workers (each task
        :data:`~flexarm_sym.simulation.c_backend.DASK_CHUNK` samples), where the settings
        allow it (else the Python path, said in one line).

    Returns
    -------
    Study
        The rows, the summary and what was written.

    Raises
    ------
    SettingsError
        If ``resume`` finds no study or one of other settings, ``out`` holds another study
        (without ``overwrite``) or is being written by another process, or the scheduler is
        unavailable.
    StudyStopped
        If a worker process died (the completed rows are written).
    """
    wall = time.perf_counter()
    if scheduler is not None and scheduler != "local" and ":" not in str(scheduler):
        raise SettingsError(f"--scheduler {scheduler!r}: give 'local' (a Dask LocalCluster) or tcp://host:port")
    if backend not in ("python", "c"):
        raise SettingsError(f"--backend {backend!r}: 'python', or 'c' (threads in this process)")
    with claim_folder(out, STUDY_RECORD, STUDY_FILES, resume=resume, overwrite=overwrite, what="study") as folder:
        return _run_study(settings, folder, workers, scheduler, resume, progress, wall, backend)


def _run_study(
    settings: Settings,
    out: Path,
    workers: int,
    scheduler: str | None,
    resume: bool,
    progress: Callable[[int, int], None] | None,
    wall: float,
    engine: str = "python",
) -> Study:
    base = study_base(settings)
    # a study begun before the effort columns is completed in its own columns (its rows kept as they are)
    columns = study_columns(out) if resume else COLUMNS
    config = _config(base, columns) | ({"backend": engine} if engine != "python" else {})
    rows, timings = read_study(out, config) if resume else ({}, {})
    todo = [i for i in range(base.montecarlo.n) if i not in rows]
    # the backend first: a scheduler that cannot be reached leaves nothing written
    backend = study_backend(workers, scheduler, engine, base, todo) if todo else None
    for pattern in _DERIVED:  # they describe the samples.csv about to change
        for path in out.glob(pattern):
            path.unlink()
    write_json(out / STUDY_RECORD, config)
    files = _SampleFiles(out, rows, timings, columns)
    done_now = 0
    complete = False
    try:
        if backend is not None:
            done_now = _collect(backend, base, todo, files, progress)
        complete = len(rows) == base.montecarlo.n
    finally:
        files.flush(force=True)
    if backend is not None:
        kind, ran = backend.kind, backend.engine
    else:  # nothing left to run (a complete study resumed): the engine its rows ran on
        ran = "c" if engine == "c" and _c_serves(base) else "python"
        kind = "threads" if ran == "c" and scheduler is None else "processes"
    return _finish(base, out, rows, complete, done_now, time.perf_counter() - wall, workers, scheduler, kind, ran)


def _c_serves(base: Settings) -> bool:
    """Whether the C fast path serves ``base`` (then a C study's rows ran on it)."""
    from ..c_backend import unsupported

    return unsupported(base) is None


def _collect(
    backend: Backend,
    base: Settings,
    todo: list[int],
    files: _SampleFiles,
    progress: Callable[[int, int], None] | None,
) -> int:
    """Run the samples ``todo`` on ``backend``, each row into ``files`` as it completes; how many ran."""
    from concurrent.futures.process import BrokenProcessPool

    rows, n = files.rows, base.montecarlo.n
    done_now = 0
    stopped = True
    try:
        futures = [backend.submit(_timed_sample, base, i) for i in todo]
        for fut in backend.as_completed(futures):
            try:
                row, w, c = fut.result()
            except BrokenProcessPool:
                raise StudyStopped(
                    f"a worker process died after {len(rows)} of {n} samples; "
                    "the completed rows are in samples.csv: rerun with --resume"
                ) from None
            # what the file holds: a legacy study's new rows keep no effort columns
            row |= {k: None for k in COLUMNS if k not in files.columns}
            rows[row["index"]], files.timings[row["index"]] = row, (w, c)
            done_now += 1
            files.flush()
            if progress:
                progress(len(rows), n)
        stopped = False
    finally:
        backend.shutdown(kill=stopped)  # interrupted: end the workers now, leave no orphan
    return done_now


def _finish(
    base: Settings,
    out: Path,
    rows: dict[int, dict[str, Any]],
    complete: bool,
    done_now: int,
    elapsed: float,
    workers: int,
    scheduler: str | None,
    kind: str = "processes",
    engine: str = "python",
) -> Study:
    """The summary and the figures of the rows, written; summary.json last."""
    summary = {"flexarm_sym_version": __version__, "settings_sha256": settings_hash(base)} | summarise_study(
        list(rows.values()), base
    )
    summary["complete"] = complete
    summary["samples_per_s_this_run"] = done_now / elapsed if elapsed > 0 else None
    summary["workers"] = workers
    summary["scheduler"] = scheduler or ("threads" if kind == "threads" else "processes")
    summary["backend"] = engine
    if engine == "c":
        from ..c_backend import method_ran

        summary["c_method"] = method_ran(base)
    files = [out / "samples.csv", out / "timings.csv", out / STUDY_RECORD]
    files += save_figures(list(rows.values()), summary, out)
    files.append(write_json(out / "summary.json", summary))  # last: its presence says the figures are this study's
    return Study(
        rows=[rows[i] for i in sorted(rows)],
        summary=summary,
        out=out,
        complete=complete,
        wall_s=elapsed,
        samples_per_s=summary["samples_per_s_this_run"] or 0.0,
        files=files,
    )
