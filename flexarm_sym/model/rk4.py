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
    return x + rk4_increment(f, t, x, dt)


def rk4_increment(f: Callable[[Any, Any], Any], t: Any, x: Any, dt: Any) -> Any:
    """The increment of one classical RK4 step, x(t + dt) - x(t) = dt/6 (k1 + 2 k2 + 2 k3 + k4).

    :func:`rk4` adds it to x; the float C build takes it alone, so that the state update can
    be summed compensated (a float x + a small increment keeps only the increment's top bits).

    Parameters
    ----------
    f, t, x, dt
        As for :func:`rk4`.

    Returns
    -------
    array or casadi.SX or casadi.MX
        dt/6 (k1 + 2 k2 + 2 k3 + k4).
    """
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
