"""The identification model: the controller's nominal arm as a function of the values a probe estimates.

A probe experiment (:mod:`flexarm_sym.simulation.identification`) drives the arm from rest
with a known voltage held over periods of h and records the encoder at the start of each
period. Its prediction here is the plant of eq. (2) with the dead zone of eq. (4), written
on the nominal model (``nominal.*``) with each estimated value scaled: value = prior x
exp(theta_k) for the keys of :data:`IDENTIFIED`, which keeps every value's sign (b_l < 0 <
b_r, the rest > 0), and theta_16 the sensor's offset. The arm starts at rest in the hanging
equilibrium x = (-pi/2, 0, -N pi/2, 0, 0), where the spring is relaxed and gravity's torque
m g d cos(q1) vanishes for every value of the parameters: the start is known before the
fit. Only link angle is measured, so what the probe determines are the input-output
combinations of these values (the flexible mode, the chain's gain b, ...); the prior holds
the directions the record cannot see, and those do not change what the controller computes.
"""

from __future__ import annotations

from functools import cache
from math import pi

import casadi as ca

from .dead_zone import dead_zone
from .parameters import parameter_names
from .plant import _sym, n_parameters, plant
from .rk4 import rk4

#: The nominal values a probe estimates (the arm's and dead zone's drawn values; N and g are
#: known, a gear ratio and the local gravity).
IDENTIFIED = ("J1", "J2", "F1", "F2", "K", "m", "d", "Kt", "Kb", "R", "L", "m_r", "m_l", "b_r", "b_l")
N_THETA = len(IDENTIFIED) + 1  # the scaled values and the sensor's offset


def rest_state(N: float | ca.SX | ca.MX) -> list:
    """The hanging equilibrium the probe starts from: q1 = -pi/2, q2 = N q1, at rest, no current.

    Parameters
    ----------
    N : float or casadi.SX or casadi.MX
        The gear ratio.

    Returns
    -------
    list
        x(0) = (-pi/2, 0, -N pi/2, 0, 0).
    """
    return [-pi / 2, 0.0, -N * pi / 2, 0.0, 0.0]


def scaled_parameters(theta: ca.SX, p: ca.SX, sign: float | ca.SX = 1.0) -> ca.SX:
    """p with each identified ``nominal.<key>`` replaced by its prior (p's value) x exp(theta_k).

    Parameters
    ----------
    theta : casadi.SX
        The log-factors (:data:`N_THETA` entries; the last, the offset, is not used here).
    p : casadi.SX
        The parameter vector, whose ``nominal.*`` entries are the prior.
    sign : float or casadi.SX
        The input direction of the model (+1 as designed, -1 for a reversed actuator). It
        scales ``nominal.Kt`` and ``nominal.Kb``: a motor wired the other way round turns
        both the torque per ampere and the back-emf seen at its terminals, and that arm's
        input-output map is exactly the reversed actuator's (sign -1 on u).

    Returns
    -------
    casadi.SX
        The modified parameter vector.
    """
    index = {name: i for i, name in enumerate(parameter_names())}
    scaled = ca.SX(p)
    for k, key in enumerate(IDENTIFIED):
        i = index[f"nominal.{key}"]
        scaled[i] = p[i] * ca.exp(theta[k]) * (sign if key in ("Kt", "Kb") else 1)
    return scaled


@cache
def probe_step() -> ca.Function:
    """The nominal arm over one hold period: ``(x[5], v, theta, sign, p, h) -> x_next``.

    One RK4 step of h with u = DZ(v) of the nominal dead zone (eq. (4)) held: the plant's
    modes (at most about 1 rad/s for Table 1's arm within +-50 %) make h = 10 ms accurate to
    about (h omega)^4 / 120 ~ 1e-10 of the signal, far under an encoder count.

    Returns
    -------
    casadi.Function
        ``(x[5], v, theta[N_THETA], sign, p, h) -> x_next[5]``.
    """
    x, v, theta, sign = _sym("x", 5), _sym("v"), _sym("theta", N_THETA), _sym("sign")
    p, h = _sym("p", n_parameters()), _sym("h")
    q = scaled_parameters(theta, p, sign)
    u = dead_zone("nominal")(v, q)
    x_next = rk4(lambda _t, xx: plant("nominal")(xx, u, q), 0, x, h)
    return ca.Function(
        "probe_step", [x, v, theta, sign, p, h], [x_next], ["x", "v", "theta", "sign", "p", "h"], ["x_next"]
    )


@cache
def probe_sensitivity_step() -> ca.Function:
    """:func:`probe_step` with its forward sensitivity: ``(z, v, theta, sign, p, h) -> z_next``.

    z = [x; vec(S)] with S = dx/dtheta (5 x N_THETA, column-major), S_next = (dx_next/dx) S
    + dx_next/dtheta: the chain rule through one step, derived by CasADi on the step's SX
    expression (cheaper to build and to run than differentiating the whole record).

    Returns
    -------
    casadi.Function
        ``(z[5 + 5 N_THETA], v, theta, sign, p, h) -> z_next``.
    """
    x, S = _sym("x", 5), ca.SX.sym("S", 5, N_THETA)
    v, theta, sign, p, h = _sym("v"), _sym("theta", N_THETA), _sym("sign"), _sym("p", n_parameters()), _sym("h")
    x_next = probe_step()(x, v, theta, sign, p, h)
    S_next = ca.mtimes(ca.jacobian(x_next, x), S) + ca.jacobian(x_next, theta)
    z, z_next = ca.vertcat(x, ca.vec(S)), ca.vertcat(x_next, ca.vec(S_next))
    return ca.Function(
        "probe_sensitivity_step", [z, v, theta, sign, p, h], [z_next], ["z", "v", "theta", "sign", "p", "h"], ["z_next"]
    )


@cache
def probe_prediction(n: int) -> ca.Function:
    """The predicted record of a probe of n periods and its sensitivity to theta.

    ``(theta, v[n], sign, p, h) -> (y[n], dy_dtheta[n x N_THETA])``: y_k = q1(k h) +
    offset, from the rest state (:func:`rest_state`, independent of theta but for N, which
    is not estimated) under v_j held over [j h, (j + 1) h); the sensitivity is marched with
    the state (:func:`probe_sensitivity_step`), and the offset's column is 1.

    Parameters
    ----------
    n : int
        Periods in the record (>= 2).

    Returns
    -------
    casadi.Function
        ``(theta, v, sign, p, h) -> (y, dy_dtheta)``.
    """
    theta, v, sign = ca.MX.sym("theta", N_THETA), ca.MX.sym("v", n), ca.MX.sym("sign")
    p, h = ca.MX.sym("p", n_parameters()), ca.MX.sym("h")
    z0 = ca.vertcat(*rest_state(p[parameter_names().index("nominal.N")]), ca.MX.zeros(5 * N_THETA))
    z = ca.horzcat(z0, probe_sensitivity_step().mapaccum(n - 1)(z0, v[: n - 1].T, theta, sign, p, h))
    y = z[0, :].T + theta[N_THETA - 1]
    rows = [5 * j for j in range(N_THETA)]  # dx1/dtheta_j in vec(S), after the 5 states
    dy = z[[5 + r for r in rows], :].T + ca.repmat(ca.DM([0.0] * (N_THETA - 1) + [1.0]).T, n, 1)
    return ca.Function(
        "probe_prediction",
        [theta, v, sign, p, h],
        [y, dy],
        ["theta", "v", "sign", "p", "h"],
        ["y", "dy_dtheta"],
    )


__all__ = [
    "IDENTIFIED",
    "N_THETA",
    "probe_prediction",
    "probe_sensitivity_step",
    "probe_step",
    "rest_state",
    "scaled_parameters",
]
