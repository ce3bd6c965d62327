"""An independent derivation of eq. (1)-(2) with sympy, by Euler-Lagrange.

Kinetic energy T = 1/2 J1 q1'^2 + 1/2 J2 q2'^2; potential V = 1/2 K (q1 - q2/N)^2 +
m g d sin q1 (so that dV/dq1 carries m g d cos q1 as in (1)); Rayleigh dissipation
D = 1/2 F1 q1'^2 + 1/2 F2 q2'^2; the motor torque Kt i is the generalised force on q2,
and the armature obeys Kirchhoff's voltage law L i' + R i + Kb q2' = sign * u.
Also :func:`casadi_to_sympy`, which turns an SX Function into sympy expressions by
walking its instruction list, so the two derivations can be compared symbolically.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import sympy as sp

ARM_SYMBOLS = "J1 J2 F1 F2 K N m g d Kt Kb R L input_gain_sign"


def euler_lagrange_plant() -> tuple[list[Any], Any, dict[str, Any], list[Any]]:
    """The plant of eq. (2) derived independently with sympy from the arm's Lagrangian.

    Kinetic energy, spring and gravity potential, Rayleigh dissipation and the motor's
    circuit; the tests compare it with :func:`flexarm_sym.model.plant.plant`.

    Returns
    -------
    x : list of sympy.Symbol
        The state x1..x5.
    u : sympy.Symbol
        The input voltage.
    params : dict of str to sympy.Symbol
        The arm's parameters by name (``ARM_SYMBOLS``).
    dx : list of sympy.Expr
        The state derivative.
    """
    t = sp.symbols("t")
    J1, J2, F1, F2, K, N, m, g, d, Kt, Kb, R, L, sgn = sp.symbols(ARM_SYMBOLS)
    q1, q2, i = sp.Function("q1")(t), sp.Function("q2")(t), sp.Function("i")(t)
    T = sp.Rational(1, 2) * J1 * q1.diff(t) ** 2 + sp.Rational(1, 2) * J2 * q2.diff(t) ** 2
    V = sp.Rational(1, 2) * K * (q1 - q2 / N) ** 2 + m * g * d * sp.sin(q1)
    D = sp.Rational(1, 2) * F1 * q1.diff(t) ** 2 + sp.Rational(1, 2) * F2 * q2.diff(t) ** 2
    Lag = T - V
    forces = {q1: 0, q2: Kt * i}
    eqs = [sp.diff(Lag.diff(q.diff(t)), t) - Lag.diff(q) + D.diff(q.diff(t)) - forces[q] for q in (q1, q2)]
    x = sp.symbols("x1:6")
    u = sp.symbols("u")
    acc = sp.solve(eqs, [q1.diff(t, 2), q2.diff(t, 2)], dict=True)[0]
    circuit = sp.solve(sp.Eq(L * i.diff(t) + R * i + Kb * q2.diff(t), sgn * u), i.diff(t))[0]
    sub = {q1.diff(t): x[1], q2.diff(t): x[3], q1: x[0], q2: x[2], i: x[4]}

    def to_state(e):
        return sp.sympify(e).subs(sub)

    dx = [x[1], to_state(acc[q1.diff(t, 2)]), x[3], to_state(acc[q2.diff(t, 2)]), to_state(circuit)]
    params = dict(zip(ARM_SYMBOLS.split(), (J1, J2, F1, F2, K, N, m, g, d, Kt, Kb, R, L, sgn)))
    return x, u, params, dx


_UNARY = {
    ca.OP_NEG: lambda a: -a,
    ca.OP_EXP: sp.exp,
    ca.OP_LOG: sp.log,
    ca.OP_SQRT: sp.sqrt,
    ca.OP_SQ: lambda a: a**2,
    ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_SIN: sp.sin,
    ca.OP_COS: sp.cos,
    ca.OP_TAN: sp.tan,
    ca.OP_FABS: sp.Abs,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_ASSIGN: lambda a: a,
}
_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: lambda a, b: a**b,
    ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_FMIN: sp.Min,
    ca.OP_FMAX: sp.Max,
    ca.OP_LT: sp.StrictLessThan,
    ca.OP_LE: sp.LessThan,
    ca.OP_IF_ELSE_ZERO: lambda c, x: sp.Piecewise((x, sp.Ne(c, 0)), (0, True)),
}


def casadi_to_sympy(f: ca.Function, inputs: list[list]) -> list[list]:
    """Evaluate an SX Function on sympy expressions.

    Parameters
    ----------
    f : casadi.Function
        An SX Function (its algorithm is replayed instruction by instruction).
    inputs : list of list
        ``inputs[k]`` are the entries of input k (sympy expressions or numbers).

    Returns
    -------
    list of list
        The outputs as lists of sympy expressions (dense, column-major).

    Raises
    ------
    NotImplementedError
        For an operation the translation does not know.
    """
    work: dict[int, object] = {}
    outs: list[list[Any]] = [[0] * f.nnz_out(k) for k in range(f.n_out())]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        o = f.instruction_output(k)
        i = f.instruction_input(k)
        if op == ca.OP_CONST:
            c = f.instruction_constant(k)
            # A double is an exact binary rational: no rounding enters the comparison.
            work[o[0]] = sp.Rational(c) if abs(c) != float("inf") else sp.sign(c) * sp.oo
        elif op == ca.OP_INPUT:
            work[o[0]] = inputs[i[0]][i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = work[i[0]]
        elif op in _UNARY:
            work[o[0]] = _UNARY[op](work[i[0]])
        elif op in _BINARY:
            work[o[0]] = _BINARY[op](work[i[0]], work[i[1]])
        else:
            raise NotImplementedError(f"casadi_to_sympy: operation {op} is not translated")
    return outs
