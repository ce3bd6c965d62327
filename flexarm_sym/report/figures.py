"""The paper's Figures 4-12 and the ``flexarm reproduce`` report.

Plot functions take ``(result, ax=None)`` and return the axes; a run that stopped early
(diverged or integrator failed) is drawn up to where it stopped, with the reason in the title.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..simulation.simulation import SimulationResult  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.axes import Axes

STATE_LABELS = [("x1 = q1", "rad"), ("x2 = q1'", "rad/s"), ("x3 = q2", "rad"), ("x4 = q2'", "rad/s"), ("x5 = i", "A")]
SWEEP = {"e1": (60.0, 15.0, 60.0, 10.0, 10.0), "e2": (5.0,) * 5, "e3": (15.0,) * 5, "e4": (40.0,) * 5}


def _markers(r: SimulationResult) -> dict[str, Any]:
    """Markers for a run with a few samples only (one that left its limits at once), so that
    its points show; a line alone would draw nothing."""
    return {"marker": "o"} if len(r.t) < 10 else {}


def _axes(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.6))
    return ax


def _finish(ax, r: SimulationResult, title: str, ylabel: str):
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    note = "" if r.success else "\n" + "\n".join(textwrap.wrap(r.message, 95))
    ax.set_title(title + note, fontsize=9 if note else 11)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def _symlog_if_wide(ax, values: list[np.ndarray]) -> None:
    """A symmetric-log y axis when the values reach past 1e3 and spread over more than 1e3.

    A run of one sample far out (the paper preset stops at t = 0 with v = -7.6e6 V) keeps a
    linear axis: on a log axis its narrow range holds no tick and the values go unlabelled.
    """
    v = np.concatenate([np.ravel(a) for a in values]) if values else np.zeros(0)
    if v.size and np.max(np.abs(v)) > 1e3 and np.ptp(v) > 1e3:
        ax.set_yscale("symlog", linthresh=1.0)


def plot_tracking(r: SimulationResult, ax: Axes | None = None) -> Axes:
    """Figure 4: y and y_r.

    Parameters
    ----------
    r : SimulationResult
        A run.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure's axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with the reason in the title for a run that stopped early.
    """
    ax = _axes(ax)
    ax.plot(r.t, r.signals["y"], label="y", **_markers(r))
    ax.plot(r.t, r.signals["y_r"], "--", label="y_r", **_markers(r))
    return _finish(ax, r, "Figure 4. The trajectories of y and y_r", "angle [rad]")


def plot_state(r: SimulationResult, i: int, ax: Axes | None = None) -> Axes:
    """Figures 5-9: x_i and its estimate (physical units).

    Parameters
    ----------
    r : SimulationResult
        A run.
    i : int
        The plant state, 0..4 (Figure 5 + i).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure's axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with the reason in the title for a run that stopped early.
    """
    ax = _axes(ax)
    name, unit = STATE_LABELS[i]
    ax.plot(r.t, r.X[:, i], label=f"x{i + 1}", **_markers(r))
    ax.plot(r.t, r.signals["xh_physical"][:, i], "--", label=f"xh{i + 1}", **_markers(r))
    return _finish(ax, r, f"Figure {5 + i}. The trajectories of x{i + 1} and xh{i + 1}", f"{name} [{unit}]")


def plot_voltage(r: SimulationResult, ax: Axes | None = None) -> Axes:
    """Figure 10: the control v (after the voltage limit) and the applied u.

    Parameters
    ----------
    r : SimulationResult
        A run.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure's axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with the reason in the title for a run that stopped early.
    """
    ax = _axes(ax)
    ax.plot(r.t, r.signals["v"], label="v", **_markers(r))
    ax.plot(r.t, r.signals["u"], ":", label="u = DZ(v)", **_markers(r))
    _symlog_if_wide(ax, [r.signals["v"]])
    return _finish(ax, r, "Figure 10. The trajectories of v", "voltage [V]")


def plot_sweep(results: dict[str, SimulationResult], quantity: str, ax: Axes | None = None) -> Axes:
    """Figure 11 (quantity 'e') or 12 ('v'): one curve per gain set of SWEEP.

    Parameters
    ----------
    results : dict of str to SimulationResult
        The runs by gain set (e1..e4).
    quantity : {"e", "v"}
        The tracking error or the control voltage.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure's axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with the reason in the title for a run that stopped early.
    """
    ax = _axes(ax)
    curves = []
    notes = []
    for label, r in results.items():
        if not len(r.t):
            continue
        y = r.signals["y"] - r.signals["y_r"] if quantity == "e" else r.signals["v"]
        tag = f"{label}: c = {tuple(int(c) for c in r.settings.controller.c)}"
        stop = "" if r.success else f" ({r.status.replace('_', ' ')} at {r.t_stop:.3g} s)"
        ax.plot(r.t, y, label=tag + stop, **_markers(r))
        curves.append(y)
        if not r.success:
            notes.append(label)
    _symlog_if_wide(ax, curves)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("e = y - y_r [rad]" if quantity == "e" else "v [V]")
    title = "Figure 11. The trajectories of e" if quantity == "e" else "Figure 12. The trajectories of v"
    if notes:
        title += f"\n{', '.join(notes)} stopped early (drawn up to where they stopped)"
    ax.set_title(title, fontsize=9 if notes else 11)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return ax


FIGURES = [f"fig{i:02d}.png" for i in range(4, 13)]
# what a figure reads of a result: the plant's states and these signals
PLOTTED_SIGNALS = ("y", "y_r", "xh_physical", "v", "u")


def save_figures(
    r: SimulationResult, sweep: dict[str, SimulationResult], out: Path, only: list[str] | None = None
) -> list[Path]:
    """Write fig04.png ... fig12.png (or the ``only`` ones) into ``out``.

    Parameters
    ----------
    r : SimulationResult
        The preset's own run.
    sweep : dict of str to SimulationResult
        The runs of the gain sweep (e1..e4).
    out : Path
        The folder (created if missing).
    only : list of str, optional
        File names to write (default all).

    Returns
    -------
    list of Path
        The files written.
    """
    out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[str, Callable[[Any], Any]]] = [("fig04.png", lambda ax: plot_tracking(r, ax))]
    jobs += [(f"fig{5 + i:02d}.png", partial(plot_state, r, i)) for i in range(5)]
    jobs += [
        ("fig10.png", lambda ax: plot_voltage(r, ax)),
        ("fig11.png", lambda ax: plot_sweep(sweep, "e", ax)),
        ("fig12.png", lambda ax: plot_sweep({k: v for k, v in sweep.items() if k != "e1"}, "v", ax)),
    ]
    paths = []
    for name, draw in jobs:
        if only is not None and name not in only:
            continue
        fig, ax = plt.subplots(figsize=(7, 3.6))
        draw(ax)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    return paths


def plot_probe_fit(record: Any, fitted: np.ndarray, path: Path) -> Path:
    """The probe's record against the fitted model (``flexarm identify``'s probe.png).

    Top: the measured y and the fit's y; middle: their difference (the residual, which
    should look like the sensor's noise); bottom: the probe voltage.

    Parameters
    ----------
    record : ProbeRecord
        The record (:mod:`flexarm_sym.simulation.identification`).
    fitted : numpy.ndarray
        The fit's y at the record's times [rad].
    path : Path
        The PNG to write (its folder is created).

    Returns
    -------
    Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.4), sharex=True)
    axes[0].plot(record.t, record.y, label="measured y")
    axes[0].plot(record.t, fitted, "--", label="fitted model")
    axes[0].set_ylabel("angle [rad]")
    axes[0].legend(loc="best")
    axes[0].set_title("The probe and the fitted nominal model")
    axes[1].plot(record.t, record.y - fitted, lw=0.6)
    axes[1].set_ylabel("residual [rad]")
    axes[2].plot(record.t, record.v, lw=0.8)
    axes[2].set_ylabel("v [V]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
