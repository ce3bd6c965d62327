"""``flexarm tune``: a design search against a robust objective.

The search varies the design parameters of :data:`SPACE` (gains, poles, filters, the
structural choices ``controller.law`` and ``fuzzy.prior``) within stated bounds, and scores
each candidate on a fixed set of scenarios (:func:`scenarios`): the configured arm with
its sensor, the arm moving at a speed the controller does not know of, arms drawn within
+-S with the nominal model pinned (as ``flexarm montecarlo`` draws them), and, when the
sign identifier is on, the reversed actuator. The objective (:func:`scenario_score`) combines
tracking against the Monte Carlo targets, a penalty for each scenario that misses them, and
the steady effort against the flat inverse u* of the reference.

The optimiser is optuna's: CMA-ES (``CmaEsSampler``) for the continuous parameters, which
are few, bounded and correlated (a pole and a gain trade against each other), with TPE as
its independent sampler for the categorical ones, and SQLite storage (``study.db``), so that
a study resumes where it stopped. Candidates are asked and told in batches of
``--batch`` (fixed, not the worker count), so that the sequence of trials depends on the
seed alone, whatever runs them: local processes or Dask.

Files in ``--out``: ``best.toml`` (loadable by every command), ``trials.csv`` (one row per
finished trial: parameters, objective, each scenario's verdict), ``summary.json``
(``best_objective``, ``baseline_objective``, ``n_trials``, the scenarios, the command) and
``convergence.png``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import SettingsError
from ..outputs import claim_folder, to_json, write_json, write_text
from ..settings import Settings, settings_hash, settings_to_toml

# Scenario verdicts in trials.csv
TRACK, MISS, LOST = "track", "miss", "lost"
EFFORT_CAP = 2.0  # the effort term's largest value
DIVERGED_SCORE = 6.0  # a lost scenario costs this + MISS_PENALTY: more than any run that reaches its end
MISS_PENALTY = 2.0  # added for each scenario that misses a target: tracking more scenarios beats erring less
EFFORT_WEIGHT = 0.25  # per unit of steady max |v| beyond 2 max |u*|
RATIO_CAP = 1000.0  # the error ratio is capped here (a lost arm costs about log10(1 + 9 cap) = 4)
MOVING_SPEED = 0.05  # rad/s: the unknown initial link speed of the 'moving' scenario


@dataclass(frozen=True)
class Dimension:
    """One searched design parameter: a setting (or several set alike) and its bounds."""

    name: str  # the trial's parameter name (also the trials.csv column)
    keys: tuple[str, ...]  # the settings it sets
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[str, ...] = ()
    negate: bool = False  # a pole: the searched value is its magnitude
    repeat: int = 0  # set a vector of this many equal entries

    def value(self, x: Any) -> Any:
        """The settings value for the searched x.

        Parameters
        ----------
        x : float or str
            The searched value (a magnitude for a pole; a choice for a categorical).

        Returns
        -------
        float or str or list of float
            What the settings take: -x for a pole, ``repeat`` equal entries for a vector.
        """
        if self.choices:
            return x
        v = -float(x) if self.negate else float(x)
        return [v] * self.repeat if self.repeat else v


SPACE: tuple[Dimension, ...] = (
    Dimension("law", ("controller.law",), choices=("backstepping", "flatness")),
    Dimension("prior", ("fuzzy.prior",), choices=("none", "nominal")),
    Dimension("observer_pole", ("observer.poles",), 1.0, 40.0, log=True, negate=True, repeat=5),
    Dimension("c", ("controller.c",), 0.5, 10.0, log=True, repeat=5),
    Dimension("sigma", ("controller.sigma",), 0.1, 200.0, log=True, repeat=3),
    Dimension("omega_n", ("controller.omega_n",), 5.0, 300.0, log=True),
    Dimension("varsigma", ("controller.varsigma",), 0.5, 1.0),
    Dimension("tau", ("filter.tau",), 1e-3, 0.1, log=True),
    Dimension("fuzzy_width", ("fuzzy.width",), 0.3, 3.0, log=True),
    Dimension("identification_scale", ("controller.identification_scale",), 1e-5, 1e-2, log=True),
    Dimension("identification_evidence", ("controller.identification_evidence",), 1e-4, 1e-1, log=True),
)
SPACE_NAMES = tuple(d.name for d in SPACE)


@dataclass(frozen=True)
class Scenario:
    """One case a candidate is scored on: a name and the settings changes that make it."""

    name: str
    changes: dict[str, Any] = field(default_factory=dict)
    draw_index: int | None = None  # an arm drawn as montecarlo sample i, nominal model pinned


def space(base: Settings, keep: Sequence[str] = ()) -> tuple[Dimension, ...]:
    """The dimensions searched for ``base``: all of :data:`SPACE` but those kept, and the
    identifier's only when it is on.

    Parameters
    ----------
    base : Settings
        The starting settings.
    keep : sequence of str
        Dimension names held at the base's values (``--keep``).

    Returns
    -------
    tuple of Dimension
        The searched dimensions.

    Raises
    ------
    SettingsError
        For a name in ``keep`` that is not a dimension.
    """
    for name in keep:
        if name not in SPACE_NAMES:
            raise SettingsError(f"--keep {name!r}: not a searched parameter; one of {', '.join(SPACE_NAMES)}")
    identified = base.controller.direction == "identified"
    return tuple(d for d in SPACE if d.name not in keep and (identified or not d.name.startswith("identification_")))


def scenarios(base: Settings, quick: bool, spread: float, n_arms: int) -> list[Scenario]:
    """The scenario set of the objective.

    ``nominal`` (the settings as given, with their sensor), ``moving`` (the link moving at
    :data:`MOVING_SPEED` rad/s more than the controller believes), ``arm<i>`` (arm i of a
    ``montecarlo`` study at +-``spread`` with the nominal model pinned) and, with the sign
    identifier on, ``reversed``. ``quick``: nominal and two arms over 10 s.

    Parameters
    ----------
    base : Settings
        The starting settings.
    quick : bool
        The small set for tests.
    spread : float
        Relative half-width of the drawn arms.
    n_arms : int
        How many drawn arms.

    Returns
    -------
    list of Scenario
        In a fixed order.
    """
    x = list(base.initial.x)
    moving = [x[0], x[1] + MOVING_SPEED, *x[2:]]
    out = [Scenario("nominal")]
    if not quick:
        out.append(Scenario("moving", {"initial.x": moving}))
    out += [Scenario(f"arm{i}", draw_index=i) for i in range(2 if quick else n_arms)]
    if base.controller.direction == "identified" and not quick:
        out.append(Scenario("reversed", {"arm.input_gain_sign": -base.arm.input_gain_sign}))
    return out


def base_params(base: Settings, dims: Sequence[Dimension]) -> dict[str, Any]:
    """The searched parameters' values in ``base`` (a vector's mean magnitude), clipped into
    their bounds: the search starts there (CMA-ES's mean, and trial 0 is ``base`` itself).

    Parameters
    ----------
    base : Settings
        The starting settings.
    dims : sequence of Dimension
        The searched dimensions.

    Returns
    -------
    dict
        Dimension name -> value.
    """
    out: dict[str, Any] = {}
    for d in dims:
        section, _, key = d.keys[0].partition(".")
        value = getattr(getattr(base, section), key)
        if d.choices:
            out[d.name] = value
            continue
        if value is None:  # observer.k given instead of poles: start from the middle of the range
            value = math.sqrt(d.low * d.high) if d.log else (d.low + d.high) / 2
        elif isinstance(value, (tuple, list)):
            mags = [abs(complex(v)) for v in value]
            value = mags[0] if len(set(mags)) == 1 else float(np.mean(mags))  # equal entries: exactly
        out[d.name] = float(min(max(abs(float(value)), d.low), d.high))
    return out


def candidate(base: Settings, params: dict[str, Any]) -> Settings:
    """The settings of a trial: ``base`` with the searched parameters set.

    Parameters
    ----------
    base : Settings
        The starting settings.
    params : dict
        Dimension name -> searched value.

    Returns
    -------
    Settings
        The candidate (validated).
    """
    changes: dict[str, Any] = {}
    for d in SPACE:
        if d.name in params:
            for key in d.keys:
                changes[key] = d.value(params[d.name])
    return base.replace(changes)


def scenario_settings(s: Settings, scenario: Scenario, spread: float, t_final: float) -> Settings:
    """The settings of one scenario of candidate ``s``.

    Parameters
    ----------
    s : Settings
        The candidate.
    scenario : Scenario
        The scenario.
    spread : float
        Relative half-width of the drawn arms.
    t_final : float
        The horizon [s].

    Returns
    -------
    Settings
        Ready to simulate.
    """
    from ..simulation.montecarlo import draw, study_base

    s = s.replace({"simulation.t_final": t_final} | scenario.changes)
    if scenario.draw_index is not None:
        base = study_base(s.replace({"montecarlo.spread": spread, "montecarlo.n": max(s.montecarlo.n, 1000)}))
        s = draw(base, scenario.draw_index).settings
    return s


def scenario_score(s: Settings, backend: str = "python") -> dict[str, Any]:
    """Simulate one scenario and score it (lower is better).

    score = log10(1 + 9 q), q = min(max(RMS e / rms_target, max |e| / max_target), cap) (1 at
    the targets, 4 for an arm lost), plus :data:`MISS_PENALTY` if it misses either target,
    plus :data:`EFFORT_WEIGHT` times how far the steady max |v| passes 2 max |u*| (in units
    of max |u*|, at most :data:`EFFORT_CAP`); a run that does not end ``ok`` scores
    :data:`DIVERGED_SCORE` + the miss penalty, more than any run that reaches its end.
    e = x1 - y_r over [5 s, t_final] (``montecarlo.*`` targets). The logarithm keeps one lost
    arm from outweighing the tracking of the others.

    Parameters
    ----------
    s : Settings
        The scenario's settings.
    backend : {"python", "c"}
        ``"c"``: the run on the C fast path
        (:func:`flexarm_sym.simulation.c_backend.scenario_metrics`) where it serves ``s``,
        else ``simulate``.

    Returns
    -------
    dict
        ``score``, ``verdict`` (track / miss / lost), ``rms_error``, ``max_abs_error``,
        ``steady_v_ratio``.
    """
    from ..simulation.summary import reference_voltage

    run = _scenario_run(s, backend)
    mc = s.montecarlo
    t_late = run["t_late"]
    if run["status"] != "ok" or not len(t_late):
        return {
            "score": DIVERGED_SCORE + MISS_PENALTY,
            "verdict": LOST,
            "rms_error": None,
            "max_abs_error": None,
            "steady_v_ratio": None,
        }
    rms, mx = run["rms_error"], run["max_abs_error"]
    u_star = float(np.max(np.abs(reference_voltage(s, t_late))))
    ratio = run["max_abs_v_late"] / max(u_star, 1e-9)
    tracks = rms <= mc.rms_target and mx <= mc.max_target
    q = min(max(rms / mc.rms_target, mx / mc.max_target), RATIO_CAP)
    effort = min(EFFORT_WEIGHT * max(0.0, ratio - 2.0), EFFORT_CAP)
    score = math.log10(1 + 9 * q) + (0 if tracks else MISS_PENALTY) + effort
    if not math.isfinite(score):
        score = DIVERGED_SCORE + MISS_PENALTY
    return {
        "score": float(score),
        "verdict": TRACK if tracks else MISS,
        "rms_error": rms,
        "max_abs_error": mx,
        "steady_v_ratio": ratio,
    }


def _scenario_run(s: Settings, backend: str) -> dict[str, Any]:
    """The run of a scenario as :func:`scenario_score` reads it: status, the late grid times, RMS
    and max |e| and max |v| over them; on the C fast path when ``backend`` is ``"c"`` and it
    serves ``s``."""
    if backend == "c":
        from ..simulation.c_backend import scenario_metrics

        run = scenario_metrics(s)
        if run is not None:
            return run
    from ..simulation.simulation import simulate
    from ..simulation.summary import SETTLE_S

    r = simulate(s)
    n = r.n_grid
    t = r.t[:n]
    late = t >= SETTLE_S
    out: dict[str, Any] = {"status": r.status, "t_late": t[late]}
    if late.any():
        e = r.signals["y"][:n][late] - r.signals["y_r"][:n][late]
        out |= {
            "rms_error": float(np.sqrt(np.mean(e**2))),
            "max_abs_error": float(np.max(np.abs(e))),
            "max_abs_v_late": float(np.max(np.abs(r.signals["v"][:n][late]))),
        }
    return out


def _evaluate(job: tuple) -> dict[str, Any]:
    """One (candidate, scenario) in a worker: never raises for a bad candidate (a lost scenario)."""
    base, params, scenario, spread, t_final, *rest = job
    backend = rest[0] if rest else "python"
    try:
        return scenario_score(scenario_settings(candidate(base, params), scenario, spread, t_final), backend)
    except SettingsError as exc:  # a candidate the settings refuse (e.g. a start that does not settle)
        return {"score": DIVERGED_SCORE + MISS_PENALTY, "verdict": LOST, "error": str(exc)}


@dataclass
class TuneResult:
    """What :func:`run_tune` did."""

    out: Path
    best_params: dict[str, Any]
    best_objective: float
    baseline_objective: float
    n_trials: int
    wall_s: float
    files: list[Path]


def _objective(results: list[dict[str, Any]]) -> float:
    return float(np.mean([r["score"] for r in results]))


class _Runner:
    """Evaluates (params, scenario) jobs on processes or Dask, results in job order."""

    def __init__(self, workers: int, scheduler: str | None, backend: str = "python"):
        from ..simulation.montecarlo import _executor

        self.workers, self.backend = workers, backend
        self.local = scheduler is None and workers == 1
        if not self.local:
            self.submit, self.as_completed, self.shutdown = _executor(workers, scheduler)[:3]

    def map(self, jobs: list[tuple]) -> list[dict[str, Any]]:
        jobs = [(*j, self.backend) for j in jobs]  # each job names the path its scenario runs on
        if self.local:
            return [_evaluate(j) for j in jobs]
        futures = [self.submit(_evaluate, j) for j in jobs]
        return [f.result() for f in futures]

    def close(self) -> None:
        if not self.local:
            self.shutdown()


TRIAL_COLUMNS_FIXED = ("trial", "objective")
#: What a tune study writes in its folder (tune.json, its record, besides).
STUDY_FILES = ("study.db", "trials.csv", "best.toml", "summary.json", "convergence.png")


def _csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v)
        return str(v)

    lines = [",".join(columns)] + [",".join(cell(r.get(c)) for c in columns) for r in rows]
    return "\n".join(lines) + "\n"


def run_tune(
    base: Settings,
    out: str | Path,
    trials: int,
    seed: int,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quick: bool = False,
    batch: int = 8,
    keep: Sequence[str] = (),
    spread: float = 0.2,
    n_arms: int = 6,
    command: str = "",
    progress: Callable[[int, int], None] | None = None,
    overwrite: bool = False,
    backend: str = "python",
) -> TuneResult:
    """Search the design of ``base`` for ``trials`` trials; write the study into ``out``.

    Parameters
    ----------
    base : Settings
        The starting settings (their sensor and sampling are the scenarios').
    out : str or Path
        The study folder.
    trials : int
        Trials in all (a resumed study runs up to this many).
    seed : int
        The sampler's seed: the same seed gives the same trials.
    workers : int
        Parallel processes (or Dask workers with ``scheduler``).
    scheduler : str, optional
        ``"local"`` or ``"tcp://host:port"`` (Dask).
    resume : bool
        Continue the study in ``out`` (same settings, seed and options).
    quick : bool
        The small scenario set (:func:`scenarios`) over 10 s.
    batch : int
        Trials asked of the sampler before their results are told.
    keep : sequence of str
        Dimensions held at the base's values.
    spread : float
        Relative half-width of the drawn arms.
    n_arms : int
        Drawn arms in the scenario set.
    command : str
        The command line, recorded in summary.json.
    progress : callable, optional
        ``progress(done, total)`` after each batch.
    overwrite : bool
        Replace the study ``out`` holds (its files are removed first).
    backend : {"python", "c"}
        ``"c"``: each scenario on the C fast path where it serves it
        (:func:`scenario_score`); recorded in tune.json, so a resume keeps it.

    Returns
    -------
    TuneResult
        The best trial and what was written.

    Raises
    ------
    SettingsError
        For bad options, a folder that holds another study, or ``resume`` without one.
    """
    import optuna

    wall = time.perf_counter()
    for name, v, lo, hi in (("--trials", trials, 1, 100000), ("--batch", batch, 1, 1024), ("--arms", n_arms, 1, 1000)):
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise SettingsError(f"{name} {v!r}: must be a whole number in [{lo}, {hi}]")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise SettingsError(f"--seed {seed!r}: must be a whole number in [0, 2^32)")
    if isinstance(spread, bool) or not (isinstance(spread, (int, float)) and 0 <= spread < 1):
        raise SettingsError(f"--spread {spread!r}: must be in [0, 1)")
    if scheduler is not None and scheduler != "local" and ":" not in str(scheduler):
        raise SettingsError(f"--scheduler {scheduler!r}: 'local' or an address tcp://host:port")
    dims = space(base, keep)
    t_final = 10.0 if quick else base.simulation.t_final
    base = base.replace({"simulation.t_final": t_final})
    config = {
        "settings_sha256": settings_hash(base),
        "seed": seed,
        "quick": quick,
        "batch": batch,
        "keep": sorted(keep),
        "spread": spread,
        "arms": n_arms,
        "space": [d.name for d in dims],
    } | ({"backend": backend} if backend != "python" else {})
    if backend not in ("python", "c"):
        raise SettingsError(f"--backend {backend!r}: 'python' or 'c'")
    with claim_folder(out, "tune.json", STUDY_FILES, resume=resume, overwrite=overwrite, what="tune study") as folder:
        db, cfg_path = folder / "study.db", folder / "tune.json"
        if resume:
            if not db.exists() or not cfg_path.exists():
                raise SettingsError(f"--resume: {folder} holds no tune study (no study.db); drop --resume")
            try:
                old = json.loads(cfg_path.read_text())
            except (OSError, ValueError):
                raise SettingsError(f"--resume: {cfg_path} is not the JSON a tune writes; start anew") from None
            if not isinstance(old, dict):
                raise SettingsError(f"--resume: {cfg_path} is not the JSON a tune writes; start anew")
            was = old.get("backend", "python")
            if was != backend:
                raise SettingsError(
                    f"--resume: the study in {folder} was started with --backend {was}, not {backend}; "
                    f"resume with --backend {was}, or use another --out"
                )
            if old != config:
                diff = sorted(k for k in set(config) | set(old) if old.get(k) != config.get(k))
                raise SettingsError(
                    f"--resume: the study in {folder} ran other options ({', '.join(diff)}); "
                    "give the same settings and options, or another --out"
                )
        else:
            write_text(cfg_path, to_json(config))
        scen = scenarios(base, quick, spread, n_arms)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # optuna's ExperimentalWarning for the samplers' options
            start = base_params(base, dims)
            sampler = optuna.samplers.CmaEsSampler(
                x0={d.name: start[d.name] for d in dims if not d.choices},
                sigma0=0.15,
                seed=seed,
                warn_independent_sampling=False,
                independent_sampler=optuna.samplers.TPESampler(seed=seed),
            )
            study = optuna.create_study(
                study_name="flexarm_tune",
                storage=f"sqlite:///{db}",
                sampler=sampler,
                direction="minimize",
                load_if_exists=resume,
            )
            if not resume:
                study.enqueue_trial(start)
        runner = _Runner(workers, scheduler, backend)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                baseline = _baseline(study, runner, base, scen, spread, t_final)
                _run_batches(study, runner, dims, base, scen, spread, t_final, trials, batch, progress)
        finally:
            runner.close()
        files = _write(folder, study, base, scen, dims, baseline, command, seed, quick)
    best = study.best_trial
    return TuneResult(
        out=folder,
        best_params=dict(best.params),
        best_objective=float(best.value or 0.0),
        baseline_objective=baseline,
        n_trials=len(_finished(study)),
        wall_s=time.perf_counter() - wall,
        files=files,
    )


def _finished(study) -> list:
    import optuna

    return [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]


def _baseline(study, runner: _Runner, base: Settings, scen: list[Scenario], spread: float, t_final: float) -> float:
    """The objective of the starting settings on the same scenarios (kept in the study)."""
    attrs = study.user_attrs
    if "baseline" in attrs:
        return float(attrs["baseline"]["objective"])
    results = runner.map([(base, {}, sc, spread, t_final) for sc in scen])
    value = _objective(results)
    study.set_user_attr("baseline", {"objective": value, "results": results})
    return value


def _distributions(dims: Sequence[Dimension]) -> dict[str, Any]:
    import optuna

    out: dict[str, Any] = {}
    for d in dims:
        if d.choices:
            out[d.name] = optuna.distributions.CategoricalDistribution(list(d.choices))
        else:
            out[d.name] = optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
    return out


def _run_batches(study, runner, dims, base, scen, spread, t_final, trials, batch, progress) -> None:
    """Ask, evaluate and tell in batches until ``trials`` trials are finished. Trials that were
    asked but not told (an interrupted batch) are evaluated first, with their own parameters."""
    import optuna

    from .. import interrupt

    dist = _distributions(dims)
    while True:
        interrupt.check()
        open_trials = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.RUNNING]
        done = len(_finished(study))
        if not open_trials and done >= trials:
            break
        asked = [optuna.trial.Trial(study, t._trial_id) for t in open_trials]
        while len(asked) < batch and done + len(asked) < trials:
            asked.append(study.ask(dist))
        jobs = [(base, dict(trial.params), sc, spread, t_final) for trial in asked for sc in scen]
        results = runner.map(jobs)
        for j, trial in enumerate(asked):
            mine = results[j * len(scen) : (j + 1) * len(scen)]
            for sc, res in zip(scen, mine):
                trial.set_user_attr(sc.name, res)
            study.tell(trial, _objective(mine))
        if progress is not None:
            progress(len(_finished(study)), trials)


def _write(folder: Path, study, base: Settings, scen, dims, baseline: float, command: str, seed: int, quick: bool):
    """trials.csv, best.toml, summary.json and convergence.png from the study's storage."""
    rows = []
    for t in sorted(_finished(study), key=lambda t: t.number):
        row: dict[str, Any] = {"trial": t.number, "objective": float(t.value)}
        row |= {d.name: t.params.get(d.name) for d in dims}
        for sc in scen:
            res = t.user_attrs.get(sc.name, {})
            row[sc.name] = res.get("verdict")
        rows.append(row)
    columns = [*TRIAL_COLUMNS_FIXED, *[d.name for d in dims], *[sc.name for sc in scen]]
    files = [write_text(folder / "trials.csv", _csv(rows, columns))]
    best = study.best_trial
    best_settings = candidate(base, dict(best.params))
    files.append(write_text(folder / "best.toml", settings_to_toml(best_settings)))
    tracks = {sc.name: best.user_attrs.get(sc.name, {}).get("verdict") for sc in scen}
    summary = {
        "flexarm_sym_version": __version__,
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d"),
        "command": command,
        "seed": seed,
        "quick": quick,
        "sampler": "optuna CmaEsSampler (TPE for categorical parameters)",
        "n_trials": len(rows),
        "best_trial": best.number,
        "best_objective": float(best.value),
        "baseline_objective": baseline,
        "best_params": dict(best.params),
        "best_scenarios": {sc.name: best.user_attrs.get(sc.name) for sc in scen},
        "best_tracks_in": sum(v == TRACK for v in tracks.values()),
        "baseline_scenarios": dict(zip([sc.name for sc in scen], study.user_attrs["baseline"]["results"])),
        "scenarios": [{"name": sc.name, "changes": sc.changes, "arm": sc.draw_index} for sc in scen],
        "objective": {
            "per_scenario": "log10(1 + 9 min(max(RMS/target, max/target), 1000)) + 2 if missed "
            "+ min(0.25 max(0, steady max|v| / max|u*| - 2), 2)",
            "lost_scenario": DIVERGED_SCORE + MISS_PENALTY,
            "aggregate": "mean over scenarios",
        },
        "base_settings_sha256": settings_hash(base),
        "best_settings_sha256": settings_hash(best_settings),
    }
    files.append(write_json(folder / "summary.json", summary))
    files.append(_figure(folder / "convergence.png", rows, baseline))
    return files


def _figure(path: Path, rows: list[dict[str, Any]], baseline: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = np.array([r["objective"] for r in rows])
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.semilogy(np.arange(len(values)), values, ".", color="0.6", label="trial")
    ax.semilogy(np.arange(len(values)), np.minimum.accumulate(values), "-", color="C0", label="best so far")
    ax.axhline(baseline, color="C3", ls="--", label=f"starting settings ({baseline:.3g})")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title("flexarm tune: convergence")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
