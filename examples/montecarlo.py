"""A small Monte Carlo study: how many arms around Table 1 does the controller still track?

Every drawn arm has its 15 physical parameters (inertias, friction, spring, motor, dead
zone) scaled by independent uniform factors in [1 - S, 1 + S]; the controller keeps its
design for the nominal arm (`flexarm montecarlo` pins nominal.*). What decides success is
mostly the input gain b = Kt K / (J1 J2 N L) the arm actually has against the nominal b
the controller was designed for. Writes montecarlo/ (samples.csv, summary.json and the
study's own figures), montecarlo.png and montecarlo.md (a table), and prints the table.

    python examples/montecarlo.py            # about 25 s on 2 cores (100 arms of 20 s)
"""

import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))  # write a PNG, no window needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import flexarm_sym as fa  # noqa: E402
from flexarm_sym.simulation.montecarlo import run_study  # noqa: E402

PRESET = "designed"  # the controller design under study
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run
SPREAD = 0.2  # S: each parameter within +-20 % of Table 1


def main() -> None:
    """Run the study, then tabulate and plot it."""
    settings = fa.preset(PRESET).replace(
        {
            "montecarlo.n": 4 if QUICK else 100,  # the committed study (scripts/montecarlo_study.py) has 1000 a row
            "montecarlo.spread": SPREAD,
            "montecarlo.seed": 1,
            "simulation.t_final": 6.0 if QUICK else 20.0,  # targets are measured over [5 s, t_final]
        }
    )
    study = run_study(settings, "montecarlo", workers=1 if QUICK else 2)
    s = study.summary
    lo, hi = s["success_rate_wilson_95"]

    rows = np.array(
        [
            (
                r["arm.Kt"] * r["arm.K"] / (r["arm.J1"] * r["arm.J2"] * settings.arm.N * r["arm.L"]),
                r["rms_error"] or np.nan,
            )
            for r in study.rows
        ]
    )
    b_nominal = settings.arm.Kt * settings.arm.K / (settings.arm.J1 * settings.arm.J2 * settings.arm.N * settings.arm.L)
    tracks = np.array([r["tracks"] for r in study.rows])

    table = (
        f"| arms (within ±{SPREAD:.0%}) | track | share | 95 % Wilson interval | most correlated with failure |\n"
        "|---|---|---|---|---|\n"
        f"| {s['n']} | {s['tracks']} | {s['success_rate']:.0%} | {lo:.0%} – {hi:.0%} "
        f"| {s['most_correlated_with_failure']} |\n"
    )
    with open("montecarlo.md", "w") as f:
        f.write(table)
    print(table)

    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    ratio = rows[:, 0] / b_nominal
    ax.scatter(ratio[tracks], rows[tracks, 1], marker="o", label="tracks")
    ax.scatter(ratio[~tracks], np.nan_to_num(rows[~tracks, 1], nan=1.0), marker="x", color="C3", label="fails")
    ax.axhline(settings.montecarlo.rms_target, color="k", lw=0.8, ls="--", label="RMS target")
    ax.axvline(1.0, color="0.5", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("input gain b of the drawn arm / the controller's nominal b")
    ax.set_ylabel("RMS e over [5 s, end] [rad]")
    ax.set_title(f"{s['n']} arms within ±{SPREAD:.0%} of Table 1: {s['tracks']} track ({PRESET})")
    ax.legend()
    fig.savefig("montecarlo.png", dpi=110)


# the study's worker processes import this file: run only when started as a script
if __name__ == "__main__":
    main()
