"""The study's figures: histograms of RMS e and max |v|, and the parameters most correlated with failure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .statistics import B_RATIO, BM_RATIO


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
