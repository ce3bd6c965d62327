"""The least peak voltage with which the arm can join its reference: a physical lower bound.

Whatever the controller, the arm must get from x(0) onto the reference. The smallest
max |u| that brings the plant of eq. (2) from ``initial.x`` to the flat state x*(T) of the
paper's y_r (flatness.py, transition off) at time T is the optimal control problem

    min U  s.t.  x' = f(x, u),  x(0) = x0,  x(T) = x*(T),  |u(t)| <= U,

solved here by direct multiple shooting (piecewise-constant u, one RK4 step of the plant
per interval, IPOPT). After T, following y_r exactly needs max |u*| of the sine itself.
So no loop that tracks y_r from T on can start with a smaller voltage than
max(U(T), max |u*|): the figure a motor driver must at least deliver.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .errors import DesignError
from .flatness import reference_input
from .parameters import parameter_names, parameter_vector
from .plant import plant
from .reference import JOIN_FREE
from .rk4 import rk4
from .summary import reference_voltage


def _rk4_plant() -> ca.Function:
    """``rk4_plant(x, u, p, h) -> x_next``: one classical RK4 step of eq. (2), u held."""
    f = plant()
    x, u, h = ca.SX.sym("x", 5), ca.SX.sym("u"), ca.SX.sym("h")
    p = ca.SX.sym("p", f.size1_in(2))
    return ca.Function("rk4_plant", [x, u, p, h], [rk4(lambda _, xx: f(xx, u, p), 0, x, h)])


def paper_reference(settings):
    """``settings`` with both reference transitions off: y_r is the paper's sine itself."""
    return settings.replace({"reference.transition_rate": 0.0, "reference.join_time": 0.0})


def sine_voltage(settings, samples: int = 2001) -> float:
    """max |u*| over one period of the paper's sine [V]: what following it needs after a join."""
    period = 2 * np.pi / settings.reference.frequency
    return float(np.max(np.abs(reference_voltage(paper_reference(settings), np.linspace(0.0, period, samples)))))


def _solve(opti: ca.Opti, what: str, max_iter: int):
    """Solve with IPOPT, silently; a failure is one DesignError line naming ``what``."""
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": max_iter})
    try:
        return opti.solve()
    except RuntimeError as exc:
        raise DesignError(f"{what}: IPOPT found no solution ({exc})") from None


def minimum_peak_voltage(settings, t_join: float, intervals: int = 200) -> dict:
    """U(T) of the module docstring for T = ``t_join`` [s]; returns the bound, u(t), x(t).

    The reference is the paper's (transition off), x0 is ``initial.x``, the arm and its
    input sign come from ``settings``. Raises DesignError if IPOPT finds no solution.
    """
    s = paper_reference(settings)
    p = parameter_vector(s)
    x_target = np.asarray(reference_input()(t_join, p)[0]).ravel()
    step = _rk4_plant()
    h = t_join / intervals
    opti = ca.Opti()
    X = opti.variable(5, intervals + 1)
    U = opti.variable(1, intervals)
    peak = opti.variable()
    opti.minimize(peak)
    opti.subject_to(X[:, 0] == np.asarray(s.initial.x))
    opti.subject_to(X[:, -1] == x_target)
    for k in range(intervals):
        opti.subject_to(X[:, k + 1] == step(X[:, k], U[k], p, h))
    opti.subject_to(opti.bounded(-peak, U, peak))
    # a straight-line guess between the end states keeps IPOPT away from the trivial u = 0
    for i in range(5):
        opti.set_initial(X[i, :], np.linspace(s.initial.x[i], x_target[i], intervals + 1))
    opti.set_initial(peak, 1e3)
    sol = _solve(opti, f"minimum_peak_voltage(t_join = {t_join})", max_iter=500)
    t = np.linspace(0.0, t_join, intervals + 1)
    return {"t_join": t_join, "peak_voltage": float(sol.value(peak)), "t": t,
            "u": np.atleast_1d(sol.value(U)), "x": np.asarray(sol.value(X)), "x_target": x_target,
            "intervals": intervals}


def plan_join(settings, join_time: float, points: int = 400) -> dict:
    """The join polynomial's free coefficients that minimise max |u*(t)| over [0, T].

    u* is the flat input of the reference (flatness.py), so the result is the smoothest
    (C^5) reference the arm can follow exactly with the least peak voltage that this
    polynomial family allows; :func:`minimum_peak_voltage` bounds it from below.
    Returns ``{"join_coefficients", "peak_voltage", "grid_peak_voltage"}`` (the peak on a
    grid 10x finer than the one optimised on).
    """
    s = settings.replace({"reference.transition_rate": 0.0, "reference.join_time": join_time})
    first = parameter_names().index("reference.join_coefficients[0]")
    p0 = parameter_vector(s)
    opti = ca.Opti()
    c = opti.variable(JOIN_FREE)
    peak = opti.variable()
    p = ca.vertcat(ca.DM(p0[:first]), c, ca.DM(p0[first + JOIN_FREE:]))
    grid = np.linspace(0.0, join_time, points)
    u = reference_input().map(points)(ca.DM(grid).T, ca.repmat(p, 1, points))[1]
    opti.minimize(peak)
    opti.subject_to(opti.bounded(-peak, u, peak))
    opti.set_initial(c, np.asarray(s.reference.join_coefficients))
    opti.set_initial(peak, 1e4)
    sol = _solve(opti, f"plan_join(join_time = {join_time})", max_iter=1000)
    coeffs = [float(v) for v in np.atleast_1d(sol.value(c))]
    planned = s.replace({"reference.join_coefficients": coeffs})
    fine = np.linspace(0.0, join_time, 10 * points)
    return {"join_time": join_time, "join_coefficients": coeffs, "peak_voltage": float(sol.value(peak)),
            "grid_peak_voltage": float(np.max(np.abs(reference_voltage(planned, fine))))}
