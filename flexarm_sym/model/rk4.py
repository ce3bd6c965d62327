"""The classical fourth-order Runge-Kutta step, as a CasADi expression."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def rk4(f: Callable[[Any, Any], Any], t: Any, x: Any, dt: Any) -> Any:
    """x(t + dt) by one classical RK4 step of x' = f(t, x); f, t, x, dt may be symbolic.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> x'``, numeric or symbolic (a casadi.Function, or Python code on SX/MX).
    t : float or casadi.SX or casadi.MX
        Time at the start of the step.
    x : array or casadi.SX or casadi.MX
        State at t.
    dt : float or casadi.SX or casadi.MX
        The step.

    Returns
    -------
    array or casadi.SX or casadi.MX
        x + dt/6 (k1 + 2 k2 + 2 k3 + k4).
    """
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
