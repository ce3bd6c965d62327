"""The classical fourth-order Runge-Kutta step, as a CasADi expression."""

from __future__ import annotations


def rk4(f, t, x, dt):
    """x(t + dt) by one classical RK4 step of x' = f(t, x); f, t, x, dt may be symbolic."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
