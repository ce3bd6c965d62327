"""python-control interop: the arm as a control.StateSpace, the closed loop as a control.nlsys.

`fa.linearize` gives the plant (link angle y from voltage v, behind its dead zone) linearised
at an operating point, by CasADi's automatic differentiation, for python-control's linear
tools (poles, zeros, Bode plots, margins). `fa.to_nlsys` gives the whole closed loop (54
states; inputs the reference y_r and its derivative, outputs y and v) for
`control.input_output_response`, whose trajectory is that of `fa.simulate`. Writes
python_control.png and prints the poles and zeros and the largest difference between the two
simulations of the loop.

    python examples/python_control.py            # about 10 s (python-control integrates 2 s)
"""

import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))  # write a PNG, no window needed
import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import flexarm_sym as fa  # noqa: E402
from flexarm_sym.analysis.interop import reference_inputs  # noqa: E402

PRESET = "designed"  # any preset name
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run

settings = fa.preset(PRESET)

# 1. The plant linearised where the arm hangs at q1 = -1 rad (the reference's mean) with the
#    spring relaxed, the motor at rest and v = 5 V (right of the dead band: slope m_r).
x_op = [-1.0, 0.0, -1.0 * settings.arm.N, 0.0, 0.0]
plant = fa.linearize(settings, x_op=x_op, v_op=5.0)
print("poles:", np.round(control.poles(plant), 4))
print("zeros:", np.round(control.zeros(plant), 4))
w = np.logspace(-2, 2, 400)  # rad/s
mag, phase, _ = control.frequency_response(plant, w)

# 2. The closed loop as a python-control system, against flexarm_sym's own simulation.
model = fa.build_model(settings)
loop = fa.to_nlsys(model)
T = np.arange(501 if QUICK else 2001) * 1e-3  # 0.5 s (quick) or 2 s on a 1-ms grid
resp = control.input_output_response(
    loop,
    T,
    reference_inputs(model, T),
    X0=model.initial_state,
    solve_ivp_method="LSODA",
    solve_ivp_kwargs={"rtol": 1e-6},
)
ours = fa.simulate(settings, model=model, t_final=T[-1])
dy = np.abs(resp.outputs[0] - ours.signals["y"][: T.size]).max()
print(f"max |y(python-control) - y(fa.simulate)| over {T[-1]:g} s = {dy:.2g} rad")

fig, ax = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
ax[0].loglog(w, np.squeeze(mag))
ax[0].set_xlabel("omega [rad/s]")
ax[0].set_ylabel("|y / v| [rad/V]")
ax[0].set_title("plant linearised at q1 = -1 rad (fa.linearize)")
ax[0].grid(True, which="both", lw=0.3)
ax[1].plot(T, resp.outputs[0], lw=2, label="control.input_output_response")
ax[1].plot(T, ours.signals["y"][: T.size], "--", lw=1.2, label="fa.simulate")
ax[1].plot(T, reference_inputs(model, T)[0], "k:", lw=1, label="y_r")
ax[1].set_xlabel("t [s]")
ax[1].set_ylabel("y [rad]")
ax[1].set_title("closed loop (fa.to_nlsys)")
ax[1].legend()
fig.savefig("python_control.png", dpi=110)
