"""``flexarm reproduce``: the paper's scenario and gain sweep for every preset, as figures and a report.

The runs are independent (each preset's own run and the gain sets of Figures 11-12), so
they go to a pool of worker processes (``concurrent.futures``, spawned, one per core by
default), and so do the figures of each preset once its runs are in; the files written
are those of a serial run (``jobs=1``) but for the wall times in ``summary.json``.
Progress goes to stderr as one bar per preset when asked for.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from .._version import __version__
from ..outputs import prepare_folder, write_json, write_text
from ..settings import PRESETS, Settings, preset, save_settings
from ..simulation.simulation import SimulationResult, simulate
from ..simulation.summary import summarise
from .figures import FIGURES, PLOTTED_SIGNALS, SWEEP, save_figures

FIGURE_NOTES = {
    "fig04.png": "Figure 4: link angle y and reference y_r.",
    "fig05.png": "Figures 5-9: each plant state x_i and the observer's estimate xh_i (physical units).",
    "fig10.png": "Figure 10: control voltage v after the voltage limit and the dead-zone output u.",
    "fig11.png": "Figure 11: tracking error e = y - y_r for the four gain sets e1-e4 of Section 5.",
    "fig12.png": "Figure 12: control v for the gain sets e2-e4.",
}


def preset_runs(s: Settings) -> dict[str, Settings | None]:
    """The runs of one preset: ``"run"`` (its own settings) and e1..e4 of the sweep over c.

    Parameters
    ----------
    s : Settings
        The preset's settings.

    Returns
    -------
    dict of str to Settings or None
        None for a gain set equal to the preset's own (that run is reused).
    """
    runs: dict[str, Settings | None] = {"run": s}
    for label, c in SWEEP.items():
        runs[label] = None if tuple(s.controller.c) == c else s.replace({"controller.c": list(c)})
    return runs


# the figures of a preset in three tasks of similar cost (the sweep's two are the heaviest)
FIGURE_GROUPS = [FIGURES[:3], FIGURES[3:6], FIGURES[6:]]


def _for_figures(r: SimulationResult) -> SimulationResult:
    """What the figures read of a result (a tenth of its size, for sending between processes)."""
    return dataclasses.replace(r, X=r.X[:, :5].copy(), signals={k: r.signals[k] for k in PLOTTED_SIGNALS})


def _simulate_task(s: Settings) -> tuple[SimulationResult, dict]:
    r = simulate(s)
    return _for_figures(r), summarise(r)


def _figures_task(base: SimulationResult, sweep: dict[str, SimulationResult], folder: Path, only: list[str]) -> None:
    save_figures(base, sweep, folder, only)


def _cores() -> int:
    """The cores this process may run on (a container's CPU set, not the host's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _worker_init(parent_pid: int) -> None:
    # a worker stops on Ctrl-C like the CLI does (CasADi would otherwise swallow it inside CVODES),
    # and exits when the parent dies, however it died
    from .. import interrupt

    interrupt.install()
    interrupt.follow_parent(parent_pid)


class _Progress:
    """One tqdm bar per preset on stderr (runs, then the figures), or nothing."""

    def __init__(self, totals: dict[str, int], show: bool):
        self.bars = {}
        if show:
            from tqdm import tqdm

            from ..interrupt import terminal_stderr

            self.bars = {
                name: tqdm(
                    total=n,
                    desc=f"{name:<10}",
                    unit="step",
                    position=i,
                    file=terminal_stderr(),
                    leave=True,
                    dynamic_ncols=True,
                    bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}]{postfix}",
                )
                for i, (name, n) in enumerate(totals.items())
            }

    def step(self, name: str, note: str) -> None:
        if name in self.bars:
            self.bars[name].set_postfix_str(note, refresh=False)
            self.bars[name].update(1)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def _execute(chosen: dict[str, Settings], out: Path, jobs: int, progress: _Progress):
    """Run every simulation and draw every figure; return {preset: {label: (result, summary)}}."""
    tasks = {(name, label): r for name, s in chosen.items() for label, r in preset_runs(s).items() if r is not None}
    done: dict[str, dict[str, tuple[SimulationResult, dict]]] = {name: {} for name in chosen}

    def finished(name: str) -> bool:
        return len(done[name]) == sum(1 for (n, _) in tasks if n == name)

    def collect(name: str) -> tuple[SimulationResult, dict[str, SimulationResult]]:
        runs = preset_runs(chosen[name])
        base = done[name]["run"][0]
        sweep = {label: base if r is None else done[name][label][0] for label, r in runs.items() if label != "run"}
        return base, sweep

    if jobs <= 1:
        for (name, label), s in tasks.items():
            done[name][label] = _simulate_task(s)
            progress.step(name, f"{label}: {done[name][label][0].status}")
        for name in chosen:
            for group in FIGURE_GROUPS:
                _figures_task(*collect(name), prepare_folder(out / name), group)
                progress.step(name, f"{group[0]} ... {group[-1]}")
        return done
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_worker_init, initargs=(os.getpid(),)
    ) as pool:
        pending: dict[Future, tuple[str, str]] = {pool.submit(_simulate_task, s): key for key, s in tasks.items()}
        try:
            while pending:
                ready, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in ready:
                    name, label = pending.pop(future)
                    if label.startswith("fig"):
                        future.result()
                        progress.step(name, label)
                        continue
                    done[name][label] = future.result()
                    progress.step(name, f"{label}: {done[name][label][0].status}")
                    if finished(name):
                        folder = prepare_folder(out / name)
                        for group in FIGURE_GROUPS:
                            future = pool.submit(_figures_task, *collect(name), folder, group)
                            pending[future] = (name, f"{group[0]} ... {group[-1]}")
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return done


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def reproduce(
    out: Path,
    presets: list[str] | None = None,
    overrides: dict[str, Any] | None = None,
    jobs: int | None = None,
    progress: bool = False,
) -> Path:
    """Write ``out/<preset>/fig04.png ... fig12.png``, ``summary.json``, ``settings.toml`` (and
    ``settings_e2.toml`` ... for the sweep runs that differ from it) and ``out/report.md``.

    Parameters
    ----------
    out : Path
        Output folder.
    presets : list of str, optional
        Presets to run (default all).
    overrides : dict, optional
        ``{"section.key": value}`` applied on top of every preset.
    jobs : int, optional
        Worker processes (default: one per core, at most one per run); 1 runs everything
        in this process.
    progress : bool
        One progress bar per preset on stderr (tqdm).

    Returns
    -------
    Path
        ``out/report.md``, which records the package's version and each run's settings hash.
    """
    out = prepare_folder(out)
    chosen = {name: preset(name).replace(overrides or {}) for name in (presets or list(PRESETS))}
    n_tasks = sum(1 for s in chosen.values() for r in preset_runs(s).values() if r is not None)
    jobs = max(1, min(jobs or _cores(), n_tasks))
    totals = {
        name: sum(1 for r in preset_runs(s).values() if r is not None) + len(FIGURE_GROUPS)
        for name, s in chosen.items()
    }
    bars = _Progress(totals, progress)
    try:
        done = _execute(chosen, out, jobs, bars)
    finally:
        bars.close()
    lines = [
        "# flexarm_sym: the paper's figures for each preset",
        "",
        "Generated by `flexarm reproduce`. A run that stopped early (status `diverged`: the loop left "
        "its limits; `integrator_failed`: the numerics gave up with the state in range) is drawn up to "
        "where it stopped.",
        "",
        f"flexarm_sym {__version__}; the settings of each run (`settings.toml`, and `settings_<run>.toml` for a "
        "sweep run that differs from it, beside the figures) by SHA-256 in the table at the end.",
        "",
    ]
    hashes = ["| preset | run | settings SHA-256 |", "|---|---|---|"]
    table = [
        "| preset | run | status | t_end [s] | RMS e after 5 s [rad] | max abs e after 5 s [rad] | "
        "max abs v [V] | max abs v after 0.1 s [V] | max abs u* of y_r [V] | max abs zeta | message |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    sections = []
    for name, s in chosen.items():
        folder = prepare_folder(out / name)
        runs = preset_runs(s)
        summaries = {label: done[name]["run" if r is None else label][1] for label, r in runs.items()}
        write_json(folder / "summary.json", summaries)
        save_settings(s, folder / "settings.toml")
        for label, r in runs.items():
            if r is not None and label != "run":
                save_settings(r, folder / f"settings_{label}.toml")
        for run, sm in summaries.items():
            hashes.append(f"| {name} | {run} | `{sm['settings_sha256']}` |")
            table.append(
                "| "
                + " | ".join(
                    [
                        name,
                        run,
                        sm["status"],
                        _fmt(sm["t_end"]),
                        _fmt(sm["rms_error_after_5s"]),
                        _fmt(sm["max_abs_error_after_5s"]),
                        _fmt(sm["max_abs_v"]),
                        _fmt(sm["max_abs_v_after_0.1s"]),
                        _fmt(sm["max_abs_u_reference"]),
                        _fmt(sm["max_abs_zeta"]),
                        sm["message"],
                    ]
                )
                + " |"
            )
        sec = [f"## {name}", ""]
        for fig in ["fig04.png"] + [f"fig{i:02d}.png" for i in range(5, 13)]:
            if fig in FIGURE_NOTES:
                sec.append(FIGURE_NOTES[fig])
                sec.append("")
            sec.append(f"![{name} {fig}]({name}/{fig})")
            sec.append("")
        sections += sec
    report = out / "report.md"
    write_text(report, "\n".join(lines + table + [""] + sections + hashes + [""]))
    return report
