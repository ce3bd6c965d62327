"""The flexible-joint arm and its DC motor, eq. (1)-(2), and its unit-chain form (3).

Positive senses (link angle q1, motor angle q2 seen through the gear N)::

      motor  q2 --[ N:1 ]-- q2/N --/\\/\\/\\-- q1  link (mass m, centre of gravity at d)
                                 K
    spring torque on the link: -K (q1 - q2/N); on the motor shaft: +(K/N)(q1 - q2/N)

States x = (q1, q1', q2, q2', i), input the armature voltage u (entering as
``input_gain_sign * u``), output y = q1.
"""

from __future__ import annotations

import casadi as ca

from .. import formulas
from .parameters import SymbolicParameters, parameter_names


def _sym(name: str, n: int = 1) -> ca.SX:
    return ca.SX.sym(name, n)


def n_parameters() -> int:
    """The length of the parameter vector p (``len(parameter_names())``).

    Returns
    -------
    int
        How many entries p has.
    """
    return len(parameter_names())


def plant(model: str = "arm") -> ca.Function:
    """Right-hand side of eq. (2): ``plant(x[5], u, p) -> dx[5]``.

    Parameters
    ----------
    model : {"arm", "nominal"}
        ``"arm"`` is the true plant (``arm.*``, with ``arm.input_gain_sign``);
        ``"nominal"`` is the controller's model of it (``nominal.*``, input direction +1).

    Returns
    -------
    casadi.Function
        ``(x[5], u, p) -> dx[5]``, x in physical units (q1, q1', q2, q2', i).

    Raises
    ------
    ValueError
        If ``model`` is neither ``"arm"`` nor ``"nominal"``.
    """
    if model not in ("arm", "nominal"):
        raise ValueError(f"plant(model={model!r}): 'arm' or 'nominal'")
    x, u, p = _sym("x", 5), _sym("u"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    J1, J2, F1, F2 = (P[f"{model}.{k}"] for k in ("J1", "J2", "F1", "F2"))
    K, N, Kt, Kb, R, L = (P[f"{model}.{k}"] for k in ("K", "N", "Kt", "Kb", "R", "L"))
    gravity = P[f"{model}.m"] * P[f"{model}.g"] * P[f"{model}.d"] * ca.cos(x[0])
    spring = K * (x[0] - x[2] / N)
    sign = P["arm.input_gain_sign"] if model == "arm" else 1
    dx = ca.vertcat(
        x[1],
        (-gravity - F1 * x[1] - spring) / J1,
        x[3],
        (spring / N - F2 * x[3] + Kt * x[4]) / J2,
        (-R * x[4] - Kb * x[3] + sign * u) / L,
    )
    return ca.Function("plant" if model == "arm" else "nominal_plant", [x, u, p], [dx], ["x", "u", "p"], ["dx"])


def chain_scaling() -> ca.Function:
    """Diagonal of T in s = T x: ``chain_scaling(p) -> T[5]``, from the controller's nominal model.

    With ``observer.scaling = 'unit_chain'`` T = (1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2))
    with the ``nominal.*`` values, which turns (2) into a chain whose only non-unit gain is b
    at the input (when the nominal model is the arm); otherwise T = 1 (the paper's
    coordinates). The inverse map is x = s / T.

    Returns
    -------
    casadi.Function
        ``(p) -> T[5]``.
    """
    p = _sym("p", n_parameters())
    P = SymbolicParameters(p)
    on = P["observer.unit_chain"] > 0.5
    t3, t5 = formulas.chain_scaling(**{k: P[f"nominal.{k}"] for k in ("K", "J1", "N", "Kt", "J2")})
    t3 = ca.if_else(on, t3, 1)
    t5 = ca.if_else(on, t5, 1)
    return ca.Function("chain_scaling", [p], [ca.vertcat(1, 1, t3, t3, t5)], ["p"], ["T"])


def pure_feedback(model: str = "arm") -> ca.Function:
    """The pure-feedback form (3) of the plant in the controller's chain coordinates s = T x.

    ``pure_feedback(x[5], p) -> (f2, f4, f5, g)`` with s2' = f2 + s3, s4' = f4 + s5 and
    s5' = f5 + g u exactly, g = sign T5 / L. (The paper folds g into f5 as
    (1/L - 1) u; keeping g apart makes f independent of u.)

    Parameters
    ----------
    model : {"arm", "nominal"}
        The true arm (``arm.*``) or the controller's nominal model (``nominal.*``).

    Returns
    -------
    casadi.Function
        ``(x[5], p) -> (f2, f4, f5, g)``.
    """
    x, p = _sym("x", 5), _sym("p", n_parameters())
    T = chain_scaling()(p)
    ds = T * plant(model)(x, 0, p)
    s = T * x
    P = SymbolicParameters(p)
    sign = P["arm.input_gain_sign"] if model == "arm" else 1
    g = sign * T[4] / P[f"{model}.L"]
    return ca.Function(
        "pure_feedback" if model == "arm" else "nominal_pure_feedback",
        [x, p],
        [ds[1] - s[2], ds[3] - s[4], ds[4], g],
        ["x", "p"],
        ["f2", "f4", "f5", "g"],
    )
