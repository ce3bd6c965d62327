"""python-control interop: the arm's linearisation as a StateSpace, the closed loop as an nlsys.

* :func:`linearize` gives the plant (the arm with its true dead zone) linearised at an
  operating point, A, B, C, D by CasADi's automatic differentiation;
* :func:`plant_nlsys` is the same plant as a ``control.nlsys`` (what
  ``control.linearize`` works on, by finite differences);
* :func:`to_nlsys` is the whole closed loop (54 named states) as a ``control.nlsys``
  from the reference to (y, v), its update in the CasADi VM or compiled, and
  :func:`nlsys_jacobian` its Jacobian for ``input_output_response``'s solver.

The closed loop's inputs are the reference **and its derivative**, ``y_r`` [rad] and
``y_r_dot`` [rad/s]: the backstepping law uses y_r' in its first virtual control
(alpha1 = -c1 z1 + y_r' - r1/2), so, like the deployable ``flexarm_controller_step`` of the
C code, the loop takes both rather than differentiating a sampled y_r.
:func:`reference_inputs` gives the settings' own reference on a time grid, with which
``control.input_output_response`` follows what :func:`flexarm_sym.simulate` computes
(python-control interpolates the inputs linearly between the grid points: a grid of
1e-3 s costs ~1e-7 rad).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import casadi as ca
import control
import numpy as np
from numpy.typing import ArrayLike

from ..model.closed_loop import N_STATES, _loop
from ..model.dead_zone import dead_zone
from ..model.fastcall import Bound, SampleMap
from ..model.model import Model
from ..model.parameters import parameter_vector
from ..model.plant import plant
from ..model.reference import reference
from ..settings import Settings

PLANT_STATES = ["x1", "x2", "x3", "x4", "x5"]  # q1 [rad], q1' [rad/s], q2 [rad], q2' [rad/s], i [A]


def _plant_functions() -> tuple[ca.Function, ca.Function]:
    """``f(x, v, p) -> dx`` (the arm behind its true dead zone) and ``jac(x, v, p) -> (A, B)``."""
    x, v = ca.SX.sym("x", 5), ca.SX.sym("v")
    p = ca.SX.sym("p", len(parameter_vector(Settings())))
    dx = plant()(x, dead_zone()(v, p), p)
    f = ca.Function("plant_v", [x, v, p], [dx], ["x", "v", "p"], ["dx"])
    jac = ca.Function(
        "plant_v_jacobian", [x, v, p], [ca.jacobian(dx, x), ca.jacobian(dx, v)], ["x", "v", "p"], ["A", "B"]
    )
    return f, jac


def linearize(settings: Settings, x_op: ArrayLike, v_op: float) -> control.StateSpace:
    """The plant linearised at (x_op, v_op): x' = A dx + B dv, y = C dx + D dv.

    Parameters
    ----------
    settings : Settings
        The arm (``arm.*``) and its dead zone (``dead_zone.*``).
    x_op : array of 5
        Operating state (q1 [rad], q1' [rad/s], q2 [rad], q2' [rad/s], i [A]); it need
        not be an equilibrium (the linearisation is then of the deviation dynamics).
    v_op : float
        Operating voltage before the dead zone [V]. B carries the dead zone's slope there:
        m_r right of b_r, m_l left of b_l, 0 inside the dead band (where the linearised
        plant is not controllable); at a break point CasADi takes the branch of its
        ``if_else``.

    Returns
    -------
    control.StateSpace
        Named states x1..x5, input ``v``, output ``y`` (= q1).
    """
    x_op = np.asarray(x_op, dtype=float).reshape(5)
    _, jac = _plant_functions()
    A, B = (np.asarray(m) for m in jac(x_op, float(v_op), parameter_vector(settings)))
    C = np.eye(1, 5)
    return control.ss(
        A, B, C, np.zeros((1, 1)), states=PLANT_STATES, inputs=["v"], outputs=["y"], name="flexarm_plant_linearized"
    )


def plant_nlsys(settings: Settings) -> control.NonlinearIOSystem:
    """The plant as a ``control.nlsys``: states x1..x5, input ``v`` [V] (before the dead zone), output ``y``.

    Parameters
    ----------
    settings : Settings
        The arm and its dead zone.

    Returns
    -------
    control.NonlinearIOSystem
        The plant behind its dead zone.
    """
    f, _ = _plant_functions()
    p = parameter_vector(settings)

    def updfcn(t, x, u, params):
        return np.asarray(f(x, u[0], p)).ravel()

    def outfcn(t, x, u, params):
        return np.array([x[0]])

    return control.nlsys(updfcn, outfcn, states=PLANT_STATES, inputs=["v"], outputs=["y"], name="flexarm_plant")


def _reference_loop() -> ca.Function:
    """``loop(t, X, u = (y_r, y_r_dot), p) -> (dX, (y, v))``: the closed loop with the reference as input."""
    t, X, u = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("u", 2)
    p = ca.SX.sym("p", len(parameter_vector(Settings())))
    # X holds the true arm: the controller measures x1 + sensor.y_bias, as in simulate
    dX, sig = _loop(t, X, p, False, reference_values=(u[0], u[1]), sensor_bias=True)
    out = ca.cse(ca.vertcat(dX, sig["y"], sig["v"]))
    return ca.Function(
        "closed_loop_reference_input",
        [t, X, u, p],
        [out[:N_STATES], out[N_STATES:]],
        ["t", "X", "u", "p"],
        ["dX", "yv"],
    )


@lru_cache(maxsize=2)
def _reference_loop_functions(rhs: str) -> tuple[ca.Function, ca.Function, str]:
    """The loop and its Jacobian d(dX)/dX, ``(t, X, u, p)``; compiled for ``rhs = 'compiled'``
    (when a C compiler is found, else the VM), and which of the two they are."""
    loop = _reference_loop()
    t, X, u, p = (ca.SX.sym(loop.name_in(i), loop.sparsity_in(i)) for i in range(4))
    jac = ca.Function(
        "closed_loop_reference_input_jacobian",
        [t, X, u, p],
        [ca.jacobian(loop(t, X, u, p)[0], X)],
        loop.name_in(),
        ["J"],
    )
    if rhs == "compiled":
        from ..simulation.compiled import compile_functions

        lib = compile_functions("flexarm_nlsys", [loop, jac])
        if lib is not None:
            return lib[0], lib[1], "compiled"
    return loop, jac, "vm"


def to_nlsys(model: Model, rhs: str = "vm") -> control.NonlinearIOSystem:
    """The closed loop of ``model`` as a ``control.nlsys``.

    States: ``model.state_names`` (54, in the model's order; start from
    ``model.initial_state``). Inputs: ``y_r`` [rad] and ``y_r_dot`` [rad/s], the
    reference the controller tracks and its derivative (see the module docstring; the
    settings' own reference is :func:`reference_inputs`). Outputs: ``y`` = q1 [rad] and
    ``v`` [V], the voltage after the actuator limit. With the model's own reference as
    input the trajectory is that of :func:`flexarm_sym.simulate` (the controller measures
    x1 + ``sensor.y_bias``, as there; sensor noise, which ``simulate`` draws per output
    interval, is not in the nlsys). An nlsys carries no Jacobian: give
    :func:`nlsys_jacobian` to ``input_output_response`` through ``solve_ivp_kwargs``.

    Parameters
    ----------
    model : Model
        A model of :func:`flexarm_sym.build_model`.
    rhs : {"vm", "compiled"}
        Evaluate the loop in CasADi's VM, or as C compiled by the system's compiler
        (:mod:`flexarm_sym.simulation.compiled`; the VM when there is none). The same
        numbers either way, to rounding.

    Returns
    -------
    control.NonlinearIOSystem
        The closed loop.
    """
    f = Bound(_reference_loop_functions(rhs)[0], {3: model.p})

    def updfcn(t, x, u, params):
        return f(t, x, u)[0]

    def outfcn(t, x, u, params):
        return f(t, x, u)[1]

    return control.nlsys(
        updfcn,
        outfcn,
        states=list(model.state_names),
        inputs=["y_r", "y_r_dot"],
        outputs=["y", "v"],
        name="flexarm_closed_loop",
    )


def nlsys_jacobian(
    model: Model, T: np.ndarray, U: np.ndarray, rhs: str = "vm"
) -> Callable[[float, np.ndarray], np.ndarray]:
    """The Jacobian d(dX)/dX of :func:`to_nlsys`'s update along the inputs ``U`` given on ``T``.

    ``control.input_output_response(sys, T, U, ...)`` integrates dX = f(t, X, u(t)) with u
    interpolated linearly between the columns of U (python-control's ``ufun``); this is
    jac(t, X) = df/dX (t, X, u(t)) with the same interpolation, for
    ``solve_ivp_kwargs={"jac": nlsys_jacobian(model, T, U), "method": "LSODA", ...}`` (the
    nlsys itself cannot carry one).

    Parameters
    ----------
    model : Model
        The model given to :func:`to_nlsys`.
    T : numpy.ndarray
        The time grid [s], shape (n,).
    U : numpy.ndarray
        The inputs on it, shape (2, n) (:func:`reference_inputs`).
    rhs : {"vm", "compiled"}
        As for :func:`to_nlsys`.

    Returns
    -------
    callable
        ``jac(t, x) -> numpy.ndarray`` of shape (54, 54).
    """
    J = Bound(_reference_loop_functions(rhs)[1], {3: model.p})
    T, U = np.asarray(T, dtype=float), np.asarray(U, dtype=float)

    def jac(t, x):
        # python-control's ufun, to the letter: linear between the two grid points around t, extrapolated
        idx = int(np.clip(np.searchsorted(T, t, side="left"), 1, len(T) - 1))
        w = (t - T[idx - 1]) / (T[idx] - T[idx - 1])
        u = U[:, idx - 1] * (1.0 - w) + U[:, idx] * w
        return J(t, x, u)[0].T  # a buffer's (cols, rows) is the matrix transposed

    return jac


def reference_inputs(model: Model, t: np.ndarray) -> np.ndarray:
    """The model's own reference on the grid t (the ``U`` of ``control.input_output_response``).

    Parameters
    ----------
    model : Model
        The model (its p holds the reference).
    t : numpy.ndarray
        Times [s], shape (n,).

    Returns
    -------
    numpy.ndarray
        Shape (2, n): rows y_r [rad] and y_r_dot [rad/s].
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return np.vstack(SampleMap(reference(), shared=(1,))(t, model.p))
