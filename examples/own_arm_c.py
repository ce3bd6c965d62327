"""Generate the C controller for your own arm and run it in the loop with the C plant (SIL).

"Your own arm" is a settings TOML that is not a preset: here the designed controller on an
arm whose link is 50 % heavier (arm.m = 0.15 kg). The generated C is the same for every
setting (every number lives in the parameter vector p), so the arm enters C only as its p
file; the C controller (`flexarm_ctrl_init` / `flexarm_ctrl_step`, flexarm_controller.h)
is then closed around the C plant at a 1-ms sample period. Needs gcc. Writes own_arm.toml,
own_arm_c/ (the C and the SIL program) and own_arm_sil.png, and prints the SIL's summary.

`flexarm codegen --config own_arm.toml --name own_arm --out own_arm_c` (here
codegen.generate) writes a self-contained folder: the generated code, the hand-written
controller API and SIL program (shipped in the package) and the arm's p file, so this runs
from an installed package in any folder.

    python examples/own_arm_c.py            # about 15 s (most of it gcc)
"""

import os
from pathlib import Path

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))  # write a PNG, no window needed
import matplotlib.pyplot as plt  # noqa: E402

import flexarm_sym as fa  # noqa: E402
from flexarm_sym.codegen import c_build, codegen  # noqa: E402

PRESET = "designed"  # the controller design to start from
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run
SAMPLE_PERIOD = 1e-3  # s, the controller's sample period in the SIL run

# 1. Your arm, as a settings file: a preset plus what differs (any setting of
#    docs/settings.md). The controller's nominal model follows the arm (nominal.* unset).
Path("own_arm.toml").write_text(f'preset = "{PRESET}"\n\n[arm]\nm = 0.15  # kg, the link mass (Table 1: 0.1)\n')
settings = fa.load_settings("own_arm.toml")

# 2. The C: CasADi's code for the model (double build), the shared constants header, the
#    hand-written API and SIL, and the arm's parameter vector (params_own_arm.txt).
out = Path("own_arm_c")
codegen.generate(out, reals=["double"], settings=settings, name="own_arm")
params = out / "params_own_arm.txt"

# 3. Compile (flexarm.c once, then the SIL program linked with it) and run the SIL:
#    the C controller at SAMPLE_PERIOD around the C plant (substeps of simulation.fixed_step),
#    y as the settings' sensor gives it (exact here).
objects = c_build.libraries(out, out / "build", reals=["double"])
sil = c_build.sil_executable(out, out / "build", objects)
t_final = 8.0 if QUICK else 20.0
summary = c_build.run_sil(
    sil, params, t_final, SAMPLE_PERIOD, plant_dt=settings.simulation.fixed_step, trace=out / "trace.csv"
)
for key in ("rms_error_after_5s", "max_abs_error_after_5s", "max_abs_v", "targets_met"):
    print(f"{key:24s} {summary.get(key)}")

trace = c_build.read_trace(out / "trace.csv")
fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5), layout="constrained")
ax[0].plot(trace["t"], trace["y_r"], "k--", lw=1, label="y_r")
ax[0].plot(trace["t"], trace["y"], lw=1.2, label="y (C plant)")
ax[0].set_ylabel("rad")
ax[0].legend(loc="lower left", fontsize="small")
ax[1].plot(trace["t"], trace["y"] - trace["y_r"], lw=1)
ax[1].set_ylim(-0.1, 0.1)
ax[1].set_ylabel("e [rad]")
ax[1].set_xlabel("t [s]")
fig.suptitle(f"C controller (sample period {SAMPLE_PERIOD * 1e3:g} ms) on your arm: {PRESET}, m = 0.15 kg")
fig.savefig("own_arm_sil.png", dpi=110)
