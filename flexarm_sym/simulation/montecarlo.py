"""``flexarm montecarlo``: how the loop does on the arms it will meet, not only the nominal one.

Each sample i draws the true plant's physical parameters (:data:`PERTURBED`) independently
and uniformly within +-``montecarlo.spread`` of their configured values, and the optional
disturbances (a reversed actuator in a share of samples, a different true x(0), white
sensor noise on y of ``sensor.noise_std``), all from ``numpy.random.default_rng([seed, i])``, in a fixed order, so
that any sample can be re-run alone and the rows do not depend on how many workers ran
them or in which order. The controller keeps its nominal model: the configured values
are pinned first (:meth:`~flexarm_sym.settings.Settings.with_nominal_pinned`), so only the
plant varies and the adaptive laws, the observer and the Nussbaum gain are what is tested.

Execution: local processes (``workers``), or a Dask cluster (``scheduler = "local"`` starts
a ``LocalCluster``, ``"tcp://host:port"`` uses a running one). ``samples.csv`` holds one
row per sample, sorted by index and written with ``repr`` floats, so it is identical byte
for byte whatever ran it; the wall time of each sample, which is not, goes to
``timings.csv``. Files are rewritten atomically as rows complete, so an interrupted run
leaves a valid ``samples.csv``; ``resume`` completes it without redoing its rows.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..design import unit_chain_input_gain
from ..errors import SettingsError
from ..model.closed_loop import SLICES
from ..outputs import claim_folder, write_json, write_text
from ..settings import Settings, settings_hash, settings_to_toml
from .summary import SETTLE_S  # the error statistics exclude the start-up transient, as summary.json's do

PERTURBED = (
    "arm.J1",
    "arm.J2",
    "arm.F1",
    "arm.F2",
    "arm.K",
    "arm.m",
    "arm.d",
    "arm.Kt",
    "arm.Kb",
    "arm.R",
    "arm.L",
    "dead_zone.m_r",
    "dead_zone.m_l",
    "dead_zone.b_r",
    "dead_zone.b_l",
)
SIGN = "arm.input_gain_sign"
X0 = tuple(f"initial.x[{i}]" for i in range(5))
METRICS = ("t_end", "rms_error", "max_abs_error", "max_abs_v", "max_abs_x5", "zeta_final")
COLUMNS = ("index", *PERTURBED, SIGN, *X0, "status", "tracks", *METRICS, "message")
STATUSES = ("ok", "diverged", "integrator_failed", "error")
_WRITE_EVERY_S = 0.5  # samples.csv is rewritten at most this often while a study runs


@dataclass(frozen=True)
class Sample:
    """One drawn plant: its settings and what was drawn."""

    index: int
    settings: Settings
    drawn: dict[str, float]


def _get(s: Settings, dotted: str) -> float:
    section, _, key = dotted.partition(".")
    return float(getattr(getattr(s, section), key))


def study_base(settings: Settings) -> Settings:
    """The settings every sample starts from.

    The controller's nominal model is pinned to the configured plant, so that perturbing
    ``arm.*`` and ``dead_zone.*`` leaves it alone.

    Parameters
    ----------
    settings : Settings
        The configured settings (with ``montecarlo.*``).

    Returns
    -------
    Settings
        :meth:`Settings.with_nominal_pinned` of them.
    """
    return settings.with_nominal_pinned()


def draw(base: Settings, index: int) -> Sample:
    """Sample ``index`` of the study on ``base`` (which :func:`study_base` returned).

    The draws come from ``default_rng([seed, index])`` in a fixed order (the parameter
    factors, the sign flip, the x(0) offsets, then the seed of the sample's sensor noise),
    so switching a disturbance on does not change the plants drawn.

    Parameters
    ----------
    base : Settings
        The study's base settings.
    index : int
        The sample, in [0, montecarlo.n).

    Returns
    -------
    Sample
        Its settings and what was drawn.

    Raises
    ------
    SettingsError
        If ``index`` is not a sample index.
    """
    mc = base.montecarlo
    if not (isinstance(index, int) and 0 <= index < mc.n):
        raise SettingsError(f"--sample {index!r}: must be a sample index in [0, montecarlo.n = {mc.n})")
    rng = np.random.default_rng([mc.seed, index])
    factors = rng.uniform(1 - mc.spread, 1 + mc.spread, size=len(PERTURBED))
    flip = rng.uniform() < mc.sign_flip_share
    offsets = rng.uniform(-1.0, 1.0, size=5) * np.asarray(mc.x0_spread)
    noise_seed = int(rng.integers(2**63))
    changes: dict[str, Any] = {name: _get(base, name) * f for name, f in zip(PERTURBED, factors)}
    changes[SIGN] = -base.arm.input_gain_sign if flip else base.arm.input_gain_sign
    changes["initial.x"] = [float(v) for v in np.asarray(base.initial.x) + offsets]
    changes["sensor.noise_seed"] = noise_seed  # used when sensor.noise_std > 0
    s = base.replace(changes)
    drawn = {name: float(changes[name]) for name in PERTURBED} | {SIGN: float(changes[SIGN])}
    drawn |= {name: float(v) for name, v in zip(X0, changes["initial.x"])}
    return Sample(index=index, settings=s, drawn=drawn)


def _metrics(r, mc) -> dict[str, Any]:
    n = r.n_grid
    t = r.t[:n]
    e = r.signals["y"][:n] - r.signals["y_r"][:n]
    late = t >= SETTLE_S
    out: dict[str, Any] = {
        "t_end": float(r.t[-1]) if len(r.t) else 0.0,
        "rms_error": float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else None,
        "max_abs_error": float(np.max(np.abs(e[late]))) if late.any() else None,
        "max_abs_v": float(np.max(np.abs(r.signals["v"][:n]))) if n else None,
        "max_abs_x5": float(np.max(np.abs(r.X[:n, SLICES["x"].start + 4]))) if n else None,
        "zeta_final": float(r.X[n - 1, SLICES["zeta"].start]) if n else None,
    }
    out["tracks"] = bool(
        r.success
        and out["rms_error"] is not None
        and out["rms_error"] <= mc.rms_target
        and out["max_abs_error"] <= mc.max_target
    )
    return out


def run_sample(base: Settings, index: int) -> tuple[dict[str, Any], float]:
    """Draw and simulate sample ``index``.

    Never raises for a sample that fails: an exception or a timeout
    (``montecarlo.timeout_per_sample``) is a row with status ``error`` and its message.

    Parameters
    ----------
    base : Settings
        The study's base settings.
    index : int
        The sample.

    Returns
    -------
    row : dict
        Its row of samples.csv (:data:`COLUMNS`).
    wall_s : float
        Its wall time [s].
    """
    from .. import interrupt
    from .simulation import simulate

    wall = time.perf_counter()
    sample = draw(base, index)
    row: dict[str, Any] = {"index": index} | sample.drawn
    try:
        with interrupt.deadline(base.montecarlo.timeout_per_sample):
            r = simulate(sample.settings)
        row |= {"status": r.status, "message": r.message} | _metrics(r, base.montecarlo)
    except (Exception, TimeoutError) as exc:  # a sample's failure is data, never a lost sample
        text = str(exc).strip().splitlines()
        row |= {"status": "error", "tracks": False, "message": f"{type(exc).__name__}: {text[-1] if text else ''}"}
        row |= {k: None for k in METRICS}
    return row, time.perf_counter() - wall


# --------------------------------------------------------------------------- files


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def rows_to_csv(rows: Iterable[dict[str, Any]]) -> str:
    """The rows as CSV text, sorted by index, floats as ``repr`` (identical whatever ran them).

    Parameters
    ----------
    rows : iterable of dict
        Rows with the keys of :data:`COLUMNS`.

    Returns
    -------
    str
        The CSV text, header first.
    """
    return _csv_line(COLUMNS) + "".join(row_line(row) for row in sorted(rows, key=lambda r: r["index"]))


def _csv_line(cells: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def row_line(row: dict[str, Any]) -> str:
    """One row of samples.csv as its line of CSV text (what :func:`rows_to_csv` joins).

    A running study renders each row once and joins the lines at every rewrite of
    samples.csv, instead of formatting every row again (30 ms per rewrite at 1000 rows).

    Parameters
    ----------
    row : dict
        A row with the keys of :data:`COLUMNS`.

    Returns
    -------
    str
        Its CSV line, newline included.
    """
    return _csv_line(_cell(row.get(c)) for c in COLUMNS)


def _parse(column: str, text: str) -> Any:
    if column in ("index",):
        return int(text)
    if column in ("status", "message"):
        return text
    if column == "tracks":
        return text == "true"
    return None if text == "" else float(text)


def read_samples(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a samples.csv written by :func:`rows_to_csv`.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    list of dict
        The rows, values parsed back (index int, tracks bool, numbers float or None).

    Raises
    ------
    SettingsError
        If the file's columns are not :data:`COLUMNS`.
    """
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise SettingsError(f"{path}: not a samples.csv of this version (columns differ)")
        return [{c: _parse(c, row[c]) for c in COLUMNS} for row in reader]


# --------------------------------------------------------------------------- statistics


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n (z of the normal 97.5 % quantile).

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials.
    z : float
        The normal quantile.

    Returns
    -------
    tuple of float
        (low, high); (0, 1) for n = 0.
    """
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


B_RATIO = "b/b_nominal"
BM_RATIO = "b m/(b m)_nominal"


def input_gains(row: dict[str, Any], base: Settings) -> tuple[float, float]:
    """The drawn arm's chain input gain b and its gain from the voltage b m, against the nominal ones.

    b = Kt K / (J1 J2 N L) (:func:`~flexarm_sym.design.unit_chain_input_gain`) multiplies
    the dead zone's output u; the controller's voltage acts through b m, m the dead zone's
    mean slope (:func:`~flexarm_sym.design.input_gain_from_voltage`). Both are computed here
    and nowhere else in the study, from the row's drawn values; the nominal ones are those of
    ``base`` (the configured plant, which the controller was designed on).

    Parameters
    ----------
    row : dict
        A row of samples.csv (its drawn ``arm.*`` and ``dead_zone.*``).
    base : Settings
        The study's base settings.

    Returns
    -------
    tuple of float
        (b / b_nominal, b m / (b m)_nominal).
    """
    import dataclasses

    from ..design import input_gain_from_voltage

    def drawn(section: str, obj: Any) -> Any:
        return dataclasses.replace(
            obj, **{k.split(".", 1)[1]: row[k] for k in PERTURBED if k.startswith(section + ".")}
        )

    arm, dz = drawn("arm", base.arm), drawn("dead_zone", base.dead_zone)
    b = unit_chain_input_gain(arm) / unit_chain_input_gain(base.arm)
    bm = input_gain_from_voltage(arm, dz) / input_gain_from_voltage(base.arm, base.dead_zone)
    return b, bm


def _by_input_gain(ratio: np.ndarray | None, fail: np.ndarray, b: str = "b") -> dict[str, Any] | None:
    """Failure rate of the samples whose input gain ratio is below / at or above 1."""
    if ratio is None or not len(ratio):
        return None
    out = {}
    for label, mask in (
        (f"{b} < 0.8 {b}_nominal", ratio < 0.8),
        (f"{b} < {b}_nominal", ratio < 1),
        (f"{b} >= {b}_nominal", ratio >= 1),
    ):
        out[label] = {
            "n": int(mask.sum()),
            "failures": int(fail[mask].sum()),
            "failure_rate": float(fail[mask].mean()) if mask.any() else None,
        }
    return out


def summarise_study(rows: list[dict[str, Any]], base: Settings) -> dict[str, Any]:
    """The study's summary.

    A row with status ``error`` (the sample raised or ran out of time) says nothing about the
    arm: it is counted in ``errors`` and left out of everything else. Over the rows with a
    verdict (``n_with_verdict``): the success rate (tracking targets met; None when no row has
    a verdict) with its Wilson interval, the percentiles of each metric, the drawn parameters
    and the two input gains against the nominal ones (:func:`input_gains`) ranked by their
    Pearson correlation with failure, and the failure rate on either side of b = b_nominal
    (and of b m = (b m)_nominal).

    Parameters
    ----------
    rows : list of dict
        The samples' rows.
    base : Settings
        The study's base settings (targets, spread, seed, disturbances).

    Returns
    -------
    dict
        The keys of summary.json but for what :func:`run_study` adds.
    """
    n = len(rows)
    judged = [r for r in rows if r["status"] != "error"]
    nv = len(judged)
    ok = [r for r in judged if r["tracks"]]
    statuses = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    lo, hi = wilson_interval(len(ok), nv)
    percentiles = {}
    for m in METRICS:
        vals = np.array([r[m] for r in judged if r[m] is not None and np.isfinite(r[m])], float)
        percentiles[m] = (
            {f"p{q}": float(np.percentile(vals, q)) for q in (5, 25, 50, 75, 95)} | {"n": int(vals.size)}
            if vals.size
            else {"n": 0}
        )
    fail = np.array([0.0 if r["tracks"] else 1.0 for r in judged])
    columns = {name: np.array([r[name] for r in judged], float) for name in (*PERTURBED, SIGN, *X0)}
    # the one combination the controller's design rests on: the chain's input gain of the
    # drawn arm against the nominal one it was designed with (and the same through the dead zone)
    if nv:
        gains = np.array([input_gains(r, base) for r in judged], float)
        columns[B_RATIO], columns[BM_RATIO] = gains[:, 0], gains[:, 1]
    correlations = {}
    for name, x in columns.items():
        # ptp, not std: the std of a constant column is a rounding error, not a spread
        if nv > 2 and np.ptp(x) > 0 and np.ptp(fail) > 0:
            correlations[name] = float(np.corrcoef(x, fail)[0, 1])
    ranked = sorted(correlations, key=lambda k: -abs(correlations[k]))
    mc = base.montecarlo
    return {
        "n": n,
        "n_with_verdict": nv,
        "errors": statuses["error"],
        "tracks": len(ok),
        "success_rate": len(ok) / nv if nv else None,
        "success_rate_wilson_95": [lo, hi] if nv else None,
        "status_counts": statuses,
        "targets": {"rms_error_max_rad": mc.rms_target, "max_abs_error_max_rad": mc.max_target, "after_s": SETTLE_S},
        "spread": mc.spread,
        "seed": mc.seed,
        "noise_std": base.sensor.noise_std,
        "sign_flip_share": mc.sign_flip_share,
        "x0_spread": list(mc.x0_spread),
        "percentiles": percentiles,
        "correlation_with_failure": {k: correlations[k] for k in ranked},
        "most_correlated_with_failure": next((k for k in ranked if k not in (B_RATIO, BM_RATIO)), None),
        "failure_rate_by_input_gain": _by_input_gain(columns.get(B_RATIO), fail),
        "failure_rate_by_input_gain_from_voltage": _by_input_gain(columns.get(BM_RATIO), fail, "b m"),
    }


def save_figures(rows: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[Path]:
    """Histograms of RMS e and max |v|, and the two parameters most correlated with failure.

    Parameters
    ----------
    rows : list of dict
        The samples' rows.
    summary : dict
        :func:`summarise_study` of them.
    out : Path
        The study's folder.

    Returns
    -------
    list of Path
        The PNG files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    good = [r for r in rows if r["tracks"]]
    bad = [r for r in rows if not r["tracks"] and r["status"] != "error"]  # an error row is no verdict
    for key, label, name in (
        ("rms_error", "RMS e over [5 s, t_final] [rad]", "hist_rms_error.png"),
        ("max_abs_v", "max |v| [V]", "hist_max_abs_v.png"),
    ):
        fig, ax = plt.subplots(figsize=(6, 3.4))
        vals = {
            lab: np.array([r[key] for r in grp if r[key] is not None and r[key] > 0], float)
            for lab, grp in (("tracks", good), ("does not", bad))
        }
        allv = np.concatenate(list(vals.values()))
        if allv.size:
            bins = np.geomspace(allv.min(), allv.max() * 1.0001, 30) if allv.max() > allv.min() else 10
            for lab, v in vals.items():
                if v.size:
                    # matplotlib's stubs refuse an array of bin edges, which hist takes
                    ax.hist(v, bins=bins, alpha=0.7, label=f"{lab} ({v.size})")  # type: ignore[arg-type]
            if allv.max() > allv.min():
                ax.set_xscale("log")
        if key == "rms_error":
            ax.axvline(summary["targets"]["rms_error_max_rad"], color="k", ls="--", lw=1, label="target")
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        rate = summary["success_rate"]
        errors = f", {summary['errors']} error rows" if summary["errors"] else ""
        ax.set_title(
            f"{summary['n']} samples, spread +-{summary['spread']:g}: "
            + (f"{100 * rate:.1f} % of {summary['n_with_verdict']} track" if rate is not None else "no verdict")
            + errors,
            fontsize=10,
        )
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    ranked = [k for k in summary["correlation_with_failure"] if k not in (B_RATIO, BM_RATIO)]  # drawn columns only
    if len(ranked) >= 2:
        a, b = ranked[:2]
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        for lab, grp, mk in (("tracks", good, "o"), ("does not track", bad, "x")):
            if grp:
                ax.scatter([r[a] for r in grp], [r[b] for r in grp], s=12, marker=mk, label=f"{lab} ({len(grp)})")
        corr = summary["correlation_with_failure"]
        ax.set_xlabel(f"{a} (corr. with failure {corr[a]:+.2f})")
        ax.set_ylabel(f"{b} (corr. {corr[b]:+.2f})")
        ax.set_title("the two drawn parameters most correlated with failure", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "scatter_failure.png", dpi=110)
        plt.close(fig)
        paths.append(out / "scatter_failure.png")
    return paths


# --------------------------------------------------------------------------- execution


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


def _config(base: Settings) -> dict[str, Any]:
    return {"settings_toml": settings_to_toml(base), "columns": list(COLUMNS)}


def _executor(workers: int, scheduler: str | None):
    """(submit, as_completed, shutdown) of the chosen backend; ``shutdown(kill=True)`` ends the workers now."""
    if scheduler is None:
        import concurrent.futures as cf
        import multiprocessing
        import os

        from ..interrupt import worker_start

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

        return pool.submit, cf.as_completed, stop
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

    return (lambda fn, *a: client.submit(fn, *a, pure=False)), as_completed, shutdown


STUDY_RECORD = "study.json"
STUDY_FILES = ("samples.csv", "timings.csv", "summary.json", "hist_*.png", "scatter_failure.png")
_DERIVED = ("summary.json", "hist_*.png", "scatter_failure.png")  # rewritten, or removed, with samples.csv


def _timed_sample(base: Settings, index: int) -> tuple[dict[str, Any], float, float]:
    """:func:`run_sample` and the CPU time it took in its process [s] (beside the wall time)."""
    cpu = time.process_time()
    row, wall = run_sample(base, index)
    return row, wall, time.process_time() - cpu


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
        threads in this process, where the settings allow it (else the Python path, said in
        one line).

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
    if backend not in ("python", "c") or (backend == "c" and scheduler is not None):
        raise SettingsError(f"--backend {backend!r}: 'python', or 'c' (threads in this process, no --scheduler)")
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
    config = _config(base) | ({"backend": engine} if engine != "python" else {})
    rows: dict[int, dict[str, Any]] = {}
    timings: dict[int, tuple[float, float | None]] = {}
    if resume:
        if not (out / STUDY_RECORD).exists():
            raise SettingsError(f"--resume: {out} holds no study.json (nothing to resume)")
        try:
            previous = json.loads((out / STUDY_RECORD).read_text())
        except (ValueError, OSError) as exc:
            raise SettingsError(
                f"--resume: {out / STUDY_RECORD} is not a study's record ({exc}); use a new --out"
            ) from None
        if previous != config:
            raise SettingsError(
                f"--resume: the settings differ from those of the study in {out}; "
                "resume with the same --config/--set, or use a new --out"
            )
        try:
            if (out / "samples.csv").exists():
                rows = {r["index"]: r for r in read_samples(out / "samples.csv")}
            if (out / "timings.csv").exists():
                for line in (out / "timings.csv").read_text().splitlines()[1:]:
                    index, wall_text, *cpu = line.split(",")  # a study of an older version has no cpu_s
                    if len(cpu) > 1:
                        raise ValueError(f"{line!r} has {2 + len(cpu)} columns")
                    timings[int(index)] = (float(wall_text), float(cpu[0]) if cpu and cpu[0] else None)
        except (ValueError, KeyError, TypeError, OSError) as exc:
            raise SettingsError(
                f"--resume: {out} holds a samples.csv or timings.csv that is not a study's ({exc}); use a new --out"
            ) from None
    todo = [i for i in range(base.montecarlo.n) if i not in rows]
    c_rows = None  # the C fast path's rows, batch by batch; None: the Python path
    if engine == "c" and todo:
        from .c_backend import sample_rows

        c_rows = sample_rows(base, todo, workers)
    in_process = c_rows is not None or (workers == 1 and scheduler is None)
    # the backend first: a scheduler that cannot be reached leaves nothing written
    backend = _executor(workers, scheduler) if todo and not in_process else None
    for pattern in _DERIVED:  # they describe the samples.csv about to change
        for path in out.glob(pattern):
            path.unlink()
    write_json(out / STUDY_RECORD, config)
    last_write = [0.0]
    lines = {i: row_line(r) for i, r in rows.items()}  # each row rendered once (rows_to_csv's lines)

    def flush(force: bool = False):
        if force or time.perf_counter() - last_write[0] > _WRITE_EVERY_S:
            for i in rows.keys() - lines.keys():
                lines[i] = row_line(rows[i])
            write_text(out / "samples.csv", _csv_line(COLUMNS) + "".join(lines[i] for i in sorted(lines)))
            write_text(
                out / "timings.csv",
                "index,wall_s,cpu_s\n"
                + "".join(f"{i},{w!r},{'' if c is None else repr(c)}\n" for i, (w, c) in sorted(timings.items())),
            )
            last_write[0] = time.perf_counter()

    done_now = 0
    complete = False
    try:
        if todo and in_process:
            for row, w, c in c_rows if c_rows is not None else (_timed_sample(base, i) for i in todo):
                rows[row["index"]], timings[row["index"]] = row, (w, c)
                done_now += 1
                flush()
                if progress:
                    progress(len(rows), base.montecarlo.n)
        elif backend is not None:
            from concurrent.futures.process import BrokenProcessPool

            submit, as_completed, shutdown = backend
            stopped = True
            try:
                futures = [submit(_timed_sample, base, i) for i in todo]
                for fut in as_completed(futures):
                    try:
                        row, w, c = fut.result()
                    except BrokenProcessPool:
                        raise StudyStopped(
                            f"a worker process died after {len(rows)} of {base.montecarlo.n} samples; "
                            "the completed rows are in samples.csv: rerun with --resume"
                        ) from None
                    rows[row["index"]], timings[row["index"]] = row, (w, c)
                    done_now += 1
                    flush()
                    if progress:
                        progress(len(rows), base.montecarlo.n)
                stopped = False
            finally:
                shutdown(kill=stopped)  # interrupted: end the workers now, leave no orphan
        complete = len(rows) == base.montecarlo.n
    finally:
        flush(force=True)
    summary = {"flexarm_sym_version": __version__, "settings_sha256": settings_hash(base)} | summarise_study(
        list(rows.values()), base
    )
    elapsed = time.perf_counter() - wall
    summary["complete"] = complete
    summary["samples_per_s_this_run"] = done_now / elapsed if elapsed > 0 else None
    summary["workers"] = workers
    summary["scheduler"] = scheduler or ("threads" if c_rows is not None else "processes")
    summary["backend"] = "c" if c_rows is not None else "python"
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
