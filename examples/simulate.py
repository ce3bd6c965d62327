"""Simulate a preset and plot what a control engineer looks at first: y against y_r, the
tracking error and the voltage. Writes simulate.png and prints the tracking metrics.

    python examples/simulate.py            # about 2 s
"""

import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))  # write a PNG, no window needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import flexarm_sym as fa  # noqa: E402

PRESET = "designed"  # any preset name
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run

settings = fa.preset(PRESET)  # .replace({"controller.omega_n": 70.0}) to try a change
r = fa.simulate(settings, t_final=6.0 if QUICK else None)  # never raises for a failing loop
print(f"{PRESET}: {r.status} ({r.message}), {r.wall_s:.2f} s of wall time")

n = r.n_grid  # the output grid (a diverged run may append refined samples after it)
t, y, y_r, v = r.t[:n], r.signals["y"][:n], r.signals["y_r"][:n], r.signals["v"][:n]
e = y - y_r
late = t >= 5.0  # the tracking targets are measured after the start-up
if late.any():
    rms, worst = np.sqrt(np.mean(e[late] ** 2)), np.abs(e[late]).max()
    print(f"RMS e over [5, {t[-1]:.0f}] s = {rms:.3g} rad, max |e| = {worst:.3g} rad")
print(f"max |v| = {abs(v).max():.4g} V")

fig, ax = plt.subplots(3, 1, sharex=True, figsize=(7, 6), layout="constrained")
ax[0].plot(t, y_r, "k--", lw=1, label="y_r (reference)")
ax[0].plot(t, y, lw=1.2, label="y = q1 (link angle)")
ax[0].set_ylabel("rad")
ax[0].legend(loc="lower left", fontsize="small")
ax[1].plot(t, e, lw=1)
ax[1].set_ylabel("e = y - y_r [rad]")
ax[1].set_ylim(-0.1, 0.1)  # the start-up transient leaves this range; the targets are 0.02 / 0.05 rad
ax[2].plot(t, v, lw=1)
ax[2].set_ylabel("v [V]")
# 3 kV (the limit) at start-up, a few hundred volts once the arm follows the sine
ax[2].set_xlabel("t [s]")
fig.suptitle(f"flexarm_sym: the {PRESET} preset, {r.status}")
fig.savefig("simulate.png", dpi=110)
