"""The arm is differentially flat in y = q1: the voltage that tracking a reference needs.

From eq. (1)-(2), y and its first five derivatives fix the whole state and the input:

    x1 = y,  x2 = y',  x3 = N (y + (J1 y'' + F1 y' + m g d cos y) / K),  x4 = x3',
    x5 = (J2 x4' + F2 x4 - (K/N)(x1 - x3/N)) / Kt,  u = (L x5' + R x5 + Kb x4) / sign.

So u*(t) = u(y_r, y_r', ..., y_r^(5)) is the input (after the dead zone) with which the
arm follows y_r exactly from the matching state. It belongs to the reference and the arm,
not to any controller: no controller that tracks y_r closely can do with much less. It is
the yardstick for the "start a motor driver could deliver" of the designed preset.
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters
from .reference import reference

FLAT_ORDER = 5  # relative degree of y = q1 with respect to u


@cache
def flat_inverse(model: str = "arm") -> ca.Function:
    """``flat_inverse(Y[6], p) -> (x[5], u)``: state and input from Y = (y, y', ..., y^(5)).

    Each time derivative is the directional derivative along Y' = (y', ..., y^(5)),
    taken by CasADi (``jtimes``), so the map is exact for any setting in p.

    Parameters
    ----------
    model : {"arm", "nominal"}
        The true arm (``arm.*``, with its input sign) or the controller's nominal model
        (``nominal.*``, input sign +1): what the flatness law of
        ``controller.law = 'flatness'`` plans with.

    Returns
    -------
    casadi.Function
        ``(Y[6], p) -> (x[5], u)``.

    Raises
    ------
    ValueError
        If ``model`` is neither ``"arm"`` nor ``"nominal"``.
    """
    if model not in ("arm", "nominal"):
        raise ValueError(f"flat_inverse(model={model!r}): 'arm' or 'nominal'")
    Y, p = _sym("Y", FLAT_ORDER + 1), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    J1, J2, F1, F2 = (P[f"{model}.{k}"] for k in ("J1", "J2", "F1", "F2"))
    K, N, Kt, Kb, R, L = (P[f"{model}.{k}"] for k in ("K", "N", "Kt", "Kb", "R", "L"))

    def dt(e):
        return ca.jtimes(e, Y[:FLAT_ORDER], Y[1:])

    x1, x2 = Y[0], Y[1]
    gravity = P[f"{model}.m"] * P[f"{model}.g"] * P[f"{model}.d"] * ca.cos(x1)
    x3 = N * (x1 + (J1 * Y[2] + F1 * Y[1] + gravity) / K)
    x4 = dt(x3)
    x5 = (J2 * dt(x4) + F2 * x4 - K / N * (x1 - x3 / N)) / Kt
    u = L * dt(x5) + R * x5 + Kb * x4
    if model == "arm":
        u = u / P["arm.input_gain_sign"]
    name = "flat_inverse" if model == "arm" else "nominal_flat_inverse"
    return ca.Function(name, [Y, p], [ca.vertcat(x1, x2, x3, x4, x5), u], ["Y", "p"], ["x", "u"])


def reference_derivatives() -> ca.Function:
    """``reference_derivatives(t, p) -> Y[6]``: y_r and its first five time derivatives (AD).

    Returns
    -------
    casadi.Function
        ``(t, p) -> Y[6]``.
    """
    t, p = _sym("t"), _sym("p", n_parameters())
    ders = [reference()(t, p)[0]]
    for _ in range(FLAT_ORDER):
        ders.append(ca.jacobian(ders[-1], t))
    return ca.Function("reference_derivatives", [t, p], [ca.vertcat(*ders)], ["t", "p"], ["Y"])


@cache
def reference_input(model: str = "arm") -> ca.Function:
    """``reference_input(t, p) -> (x_star[5], u_star)``: the arm's state on y_r and the input it needs.

    u* is the input that makes the arm follow y_r exactly (the flat inverse at the
    reference's derivatives); ``summary.json`` reports max |u*| as the yardstick for |v|.

    Parameters
    ----------
    model : {"arm", "nominal"}
        Of the true arm (the yardstick) or of the controller's nominal model (the
        feedforward of ``controller.law = 'flatness'``).

    Returns
    -------
    casadi.Function
        ``(t, p) -> (x_star[5], u_star)``.
    """
    t, p = _sym("t"), _sym("p", n_parameters())
    x, u = flat_inverse(model)(reference_derivatives()(t, p), p)
    name = "reference_input" if model == "arm" else "nominal_reference_input"
    return ca.Function(name, [t, p], [x, u], ["t", "p"], ["x_star", "u_star"])
