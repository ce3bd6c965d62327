"""The sampled controller and the real sensor: one definition for the simulation and the C.

A deployed controller does not run the paper's continuous law. At t_k = k Ts it reads the
sensor, computes the voltage v_k of eq. (49) (clipped to ``controller.v_max``), holds it
over [t_k, t_k + Ts) (zero-order hold), and advances its own state (observer (21), fuzzy
weights (38)-(48), command filters (26), compensation (27)-(31), Nussbaum state (50), the
identifier's predictors) by one RK4 step of Ts with the measurement, the reference and v_k
held. The plant meanwhile moves under v_k. The Functions here say this once:

* :func:`sensor` -- what the controller measures of x1 (offset, noise, encoder counts);
* :func:`controller_step` -- one sample of the controller, exactly what ``flexarm_ctrl_step``
  runs in C (the same Function is generated);
* :func:`plant_step` -- the true arm over one substep with v held (the simulation's plant
  and the C software-in-the-loop run's);
* :func:`sampled_period` -- one sample period of the whole loop, sensor to plant, which
  :mod:`flexarm_sym.simulation.sampled` marches with ``mapaccum``.

Between samples the plant with v held is smooth (the dead zone acts on a constant), so the
plant is integrated by RK4 substeps of at most ``simulation.fixed_step``; ``--verify``
halves them.
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from .closed_loop import N_STATES, SLICES, controller_functions
from .dead_zone import dead_zone
from .parameters import SymbolicParameters
from .plant import _sym, n_parameters, plant
from .reference import reference
from .rk4 import rk4, rk4_increment

N_PLANT = SLICES["x"].stop
N_CONTROLLER = N_STATES - N_PLANT


@cache
def sensor() -> ca.Function:
    """What the controller measures: ``sensor(x1, noise, p) -> y``.

    y = x1 + y_bias + noise, then, with an encoder (``sensor.resolution`` = r > 0), the
    count it falls in: y = r floor(y / r + 1/2) (round half up, as C's ``floor(x + 0.5)``).
    With r = 0 the measurement is not quantised (the ``if_else`` keeps the division by r out
    of the result).

    Returns
    -------
    casadi.Function
        ``(x1, noise, p) -> y`` [rad].
    """
    x1, noise, p = _sym("x1"), _sym("noise"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    raw = x1 + P["sensor.y_bias"] + noise
    r = P["sensor.resolution"]
    safe = ca.if_else(r > 0, r, 1)
    y = ca.if_else(r > 0, safe * ca.floor(raw / safe + 0.5), raw)
    return ca.Function("sensor", [x1, noise, p], [y], ["x1", "noise", "p"], ["y"])


@cache
def controller_step(law: str | None = None) -> ca.Function:
    """One sample of the controller: ``(t, y, y_r, y_r_dot, xc, p, dt) -> (v, xc_next)``.

    v = v_k, the clipped voltage of eq. (49) at t_k from the measurement y_k and the state
    xc_k; xc_next = xc_{k+1}, one RK4 step of length dt of the controller's ODE with y, the
    reference and v_k (and the limit's cut, which the compensation (27)-(31) absorbs) held over
    all four stages: the voltage the plant receives is the one the observer's u of eq. (21),
    the filtered u_f and the identifier's predictors are driven by.

    Parameters
    ----------
    law : {None, "backstepping", "flatness"}
        Both laws (the generic Function of the C code) or one.

    Returns
    -------
    casadi.Function
        ``(t, y, y_r, y_r_dot, xc[49], p, dt) -> (v, xc_next[49])``.
    """
    t, y, yr, yrd, dt = _sym("t"), _sym("y"), _sym("y_r"), _sym("y_r_dot"), _sym("dt")
    xc, p = _sym("xc", N_CONTROLLER), _sym("p", n_parameters())
    v, dxc = controller_increment(law)(t, y, yr, yrd, xc, p, dt)
    return ca.Function(
        "controller_step",
        [t, y, yr, yrd, xc, p, dt],
        [v, xc + dxc],
        ["t", "y", "y_r", "y_r_dot", "xc", "p", "dt"],
        ["v", "xc_next"],
    )


@cache
def controller_increment(law: str | None = None) -> ca.Function:
    """:func:`controller_step` with the state's increment instead of the next state:
    ``(t, y, y_r, y_r_dot, xc, p, dt) -> (v, dxc)``, xc_next = xc + dxc.

    The float C build runs this one and adds dxc to its state compensated (Kahan), since in
    float xc + dxc keeps only the top ~12 bits of an increment ~2.5e-4 of the state.

    Parameters
    ----------
    law : {None, "backstepping", "flatness"}
        As for :func:`controller_step`.

    Returns
    -------
    casadi.Function
        ``(t, y, y_r, y_r_dot, xc[49], p, dt) -> (v, dxc[49])``.
    """
    f = controller_functions(law)
    t, y, yr, yrd, dt = _sym("t"), _sym("y"), _sym("y_r"), _sym("y_r_dot"), _sym("dt")
    xc, p = _sym("xc", N_CONTROLLER), _sym("p", n_parameters())
    v, cut = f["controller_output"](t, y, yr, yrd, xc, p)
    dxc = rk4_increment(lambda tt, zz: f["controller_rhs"](tt, y, yr, yrd, zz, v, cut, p), t, xc, dt)
    return ca.Function(
        "controller_increment",
        [t, y, yr, yrd, xc, p, dt],
        [v, dxc],
        ["t", "y", "y_r", "y_r_dot", "xc", "p", "dt"],
        ["v", "dxc"],
    )


@cache
def plant_step() -> ca.Function:
    """The true arm over one RK4 step with the voltage held: ``(t, x, v, p, dt) -> x_next``.

    u = DZ(v) by the true dead zone (eq. (4)); the plant is eq. (2) with ``arm.*``.

    Returns
    -------
    casadi.Function
        ``(t, x[5], v, p, dt) -> x_next[5]``.
    """
    t, x, v, p, dt = _sym("t"), _sym("x", N_PLANT), _sym("v"), _sym("p", n_parameters()), _sym("dt")
    u = dead_zone()(v, p)
    x_next = rk4(lambda tt, xx: plant()(xx, u, p), t, x, dt)
    return ca.Function("plant_step", [t, x, v, p, dt], [x_next], ["t", "x", "v", "p", "dt"], ["x_next"])


@cache
def sampled_period(substeps: int, law: str | None = None) -> ca.Function:
    """One sample period of the loop: ``(X, t, noise, p, Ts) -> (X_next, y, v)``.

    X = [x_k; xc_k] at t = t_k: the sensor gives y_k of x1(t_k) and the sample's noise, the
    controller its v_k and xc_{k+1} (:func:`controller_step`, with the planned reference
    y_r(t_k), y_r'(t_k) of ``reference.*``), and the plant moves under v_k by ``substeps``
    RK4 steps of Ts / substeps (:func:`plant_step`). t_k is an input (k Ts from integers,
    not a sum of periods).

    Parameters
    ----------
    substeps : int
        Plant substeps per period (>= 1).
    law : {None, "backstepping", "flatness"}
        Both laws or one (:func:`controller_step`).

    Returns
    -------
    casadi.Function
        ``(X[54], t, noise, p, Ts) -> (X_next[54], y, v)``.
    """
    X, t, noise = _sym("X", N_STATES), _sym("t"), _sym("noise")
    p, ts = _sym("p", n_parameters()), _sym("Ts")
    x, xc = X[:N_PLANT], X[N_PLANT:]
    y = sensor()(x[0], noise, p)
    y_r, y_r_dot = reference()(t, p)
    v, xc_next = controller_step(law)(t, y, y_r, y_r_dot, xc, p, ts)
    h = ts / substeps
    step = plant_step()
    for j in range(substeps):
        x = step(t + j * h, x, v, p, h)
    return ca.Function(
        f"sampled_period_{substeps}" + ("" if law is None else f"_{law}"),
        [X, t, noise, p, ts],
        [ca.vertcat(x, xc_next), y, v],
        ["X", "t", "noise", "p", "Ts"],
        ["X_next", "y", "v"],
    )
