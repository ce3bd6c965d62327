"""How much sensor noise does the designed preset tolerate? Writes scripts/noise_threshold.md.

The nominal arm, white noise of each standard deviation on the measured y (held over each
1-ms sample), ten seeds each; RK4 at 5e-4 s (within 4e-7 rad of cvodes on the noiseless run;
cvodes restarts at every sample of a held noise). A run tracks when it reaches 20 s with
RMS e <= 0.02 rad and max |e| <= 0.05 rad over [5, 20] s.

    python scripts/noise_threshold.py
"""

from pathlib import Path

import numpy as np

import flexarm_sym as fa

LEVELS = (1e-7, 1e-6, 2e-6, 5e-6, 1e-5, 1e-4)
SEEDS = range(10)


def main() -> None:
    base = fa.designed_settings().replace({"simulation.integrator": "rk", "simulation.fixed_step": 5e-4})
    model = fa.build_model(base)
    rows = [
        "| sensor noise std [rad] | runs that track (of 10) | median RMS e [rad] | median max abs e [rad] |",
        "|---|---|---|---|",
    ]
    for std in LEVELS:
        tracks, rms, mx = 0, [], []
        for seed in SEEDS:
            r = fa.simulate(base.replace({"sensor.noise_std": std, "sensor.noise_seed": seed}), model=model)
            n = r.n_grid
            e = (r.signals["y"] - r.signals["y_r"])[:n][r.t[:n] >= 5]
            rms.append(float(np.sqrt(np.mean(e**2))))
            mx.append(float(np.abs(e).max()))
            tracks += r.success and rms[-1] <= 0.02 and mx[-1] <= 0.05
        rows.append(f"| {std:g} | {tracks} | {np.median(rms):.3g} | {np.median(mx):.3g} |")
        print(rows[-1], flush=True)
    Path(__file__).with_suffix(".md").write_text(
        "# Sensor noise the designed preset tolerates\n\nWritten by `python scripts/noise_threshold.py` "
        "(nominal arm, 10 seeds per level, RK4 at 5e-4 s, 20 s).\n\n" + "\n".join(rows) + "\n"
    )


if __name__ == "__main__":
    main()
