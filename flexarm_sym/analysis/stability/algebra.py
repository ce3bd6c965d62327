"""Exact algebra over the rationals: Routh, Hurwitz minors, Lyapunov's P, Sylvester's criterion.

The observer gains, Q, sigma and c are turned into rationals (from their decimal
representation, 0.01 -> 1/100), and the Routh table, the Hurwitz minors, P of
A^T P + P A = -Q and Sylvester's criterion are decided with sympy (no float and no
``nsimplify`` in between: nsimplify turns large rationals into radicals). Exact numbers are
printed as fractions p/q; scipy gives the numerical twins.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
import sympy as sp

from ...model.observer import companion_matrix

if TYPE_CHECKING:
    pass


S = sp.Symbol("s")
K_SYMBOLS = sp.symbols("k1:6", real=True)


def rational(x: Any) -> sp.Expr:
    """A number as an exact sympy number: 0.01 -> 1/100, "-2+1j" -> -2 + I, 3 -> 3.

    Each float part is read as the exact decimal it prints as (``repr``), never as the binary
    fraction it stores.

    Parameters
    ----------
    x : number, str or sympy.Basic
        A real or complex number, a string ``complex`` reads, or a sympy number (returned as is).

    Returns
    -------
    sympy.Expr
        A Rational, or Rational + I Rational.
    """
    if isinstance(x, sp.Basic):
        return x
    z = complex(x)
    re = sp.Rational(repr(z.real)) if z.real == z.real else sp.nan
    im = sp.Rational(repr(z.imag))
    return re + sp.I * im if im != 0 else re


def characteristic_polynomial(k: Sequence[Any]) -> sp.Poly:
    """p(s) = s^5 + k1 s^4 + k2 s^3 + k3 s^2 + k4 s + k5 of the companion matrix A(k), eq. (22).

    Parameters
    ----------
    k : sequence of 5
        The gains (numbers, read exactly by :func:`rational`, or sympy expressions).

    Returns
    -------
    sympy.Poly
        det(s I - A(k)) in the symbol ``S``.
    """
    A = sp.Matrix(companion_matrix([rational(v) if not isinstance(v, sp.Basic) else v for v in k]))
    return sp.Poly((S * sp.eye(5) - A).det(), S)


def exact_str(x: Any) -> str:
    """An exact rational as the fraction p/q (or the integer p) it is.

    Parameters
    ----------
    x : sympy.Rational
        The number.

    Returns
    -------
    str
        ``"p/q"`` or ``"p"``.

    Raises
    ------
    TypeError
        If ``x`` is not a sympy Rational: a certificate never prints a float or a
        radical where it claims an exact number.
    """
    if not isinstance(x, sp.Rational):
        raise TypeError(f"{x!r} is not an exact rational")
    return str(x)


def exact_gains_from_poles(poles: Sequence[Any]) -> list[sp.Rational]:
    """k1..k5 of prod(s - pole) = s^5 + k1 s^4 + ... + k5 over the rationals (eq. 22).

    Parameters
    ----------
    poles
        Five numbers (floats, complex, strings such as "-0.9+0.35j", sympy numbers);
        each float part is read as the exact decimal it prints as (:func:`rational`).

    Returns
    -------
    list of sympy.Rational
        The gains, exactly.

    Raises
    ------
    ValueError
        If the poles do not come in conjugate pairs (a gain would not be real).
    """
    expr = sp.expand(sp.prod([S - rational(p) for p in poles]))
    coeffs = [sp.expand(c) for c in sp.Poly(expr, S).all_coeffs()[1:]]
    if any(sp.im(c) != 0 for c in coeffs):
        raise ValueError("poles must come in conjugate pairs for real gains")
    out = [sp.re(c) for c in coeffs]
    assert all(isinstance(c, sp.Rational) for c in out), out  # rationals in, rationals out
    return out


@dataclass(frozen=True)
class RouthResult:
    """The Routh table's verdict on a polynomial (:func:`routh`)."""

    first_column: list[sp.Expr]
    rhp_roots: int
    axis_roots: bool  # a zero row appeared: roots symmetric about the origin (on the axis or mirrored)
    hurwitz: bool


def routh(coeffs: Sequence[Any]) -> RouthResult:
    """Routh table over the rationals for a0 s^n + a1 s^(n-1) + ... (a0 > 0).

    A zero leading entry is replaced by eps -> 0+ (the sign is taken in that limit); a
    zero row is replaced by the derivative of the auxiliary polynomial. The number of
    sign changes of the first column is the number of roots with Re > 0.

    Parameters
    ----------
    coeffs : sequence
        a0, a1, ..., an (numbers, read exactly, or sympy expressions).

    Returns
    -------
    RouthResult
        The first column, the number of right-half-plane roots, whether a zero row
        appeared and the Hurwitz verdict.
    """
    eps = sp.Symbol("eps", positive=True)
    a = [rational(c) for c in coeffs]  # exact as given: nsimplify would turn big rationals into radicals
    n = len(a) - 1
    rows = [a[0::2], a[1::2]]
    width = len(rows[0])
    rows = [r + [sp.Integer(0)] * (width - len(r)) for r in rows]
    axis = False
    for i in range(2, n + 1):
        prev2, prev = rows[-2], rows[-1]
        if all(sp.simplify(v) == 0 for v in prev):
            axis = True
            deg = n - (i - 2)  # degree of the auxiliary polynomial held in row prev2
            prev = [sp.expand(prev2[j] * (deg - 2 * j)) for j in range(width)]
            rows[-1] = prev
        lead = prev[0]
        if sp.simplify(lead) == 0:
            lead = eps
            prev = [eps] + prev[1:]
            rows[-1] = prev
        new = [
            sp.simplify((lead * prev2[j + 1] - prev2[0] * prev[j + 1]) / lead) if j + 1 < width else sp.Integer(0)
            for j in range(width)
        ]
        rows.append(new)
    first = [r[0] for r in rows[: n + 1]]
    signs = []
    for v in first:
        lim = sp.limit(v, eps, 0, "+") if v.has(eps) else v
        if lim == 0:
            lim = sp.limit(v / eps, eps, 0, "+") if v.has(eps) else lim
        signs.append(sp.sign(lim))
    changes = sum(1 for x, y in zip(signs, signs[1:]) if x * y < 0)
    hurwitz = (not axis) and all(s > 0 for s in signs) and not any(v.has(eps) for v in first)
    return RouthResult(first_column=first, rhp_roots=changes, axis_roots=axis, hurwitz=hurwitz)


def hurwitz_minors(coeffs: Sequence[Any] | None = None) -> list[sp.Expr]:
    """Leading principal minors of the Hurwitz matrix of s^5 + k1 s^4 + ... + k5.

    With ``coeffs=None`` they are returned in the symbols k1..k5: A(k) is Hurwitz iff
    every one of them is > 0 (the five Hurwitz conditions).

    Parameters
    ----------
    coeffs : sequence of 5, optional
        k1..k5 (read exactly); None for the symbols.

    Returns
    -------
    list of sympy.Expr
        The five minors, exact.
    """
    k = list(K_SYMBOLS) if coeffs is None else [rational(c) for c in coeffs]
    a = [sp.Integer(1)] + k
    n = 5
    H = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            idx = 2 * j - i + 1
            H[i, j] = a[idx] if 0 <= idx <= n else 0
    return [sp.expand(H[:m, :m].det()) for m in range(1, n + 1)]


def lyapunov_numeric(A: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, float]:
    """P with A^T P + P A = -Q (scipy), symmetrised, and the residual's max-abs norm.

    Parameters
    ----------
    A : numpy.ndarray
        Shape (n, n).
    Q : numpy.ndarray
        Shape (n, n), symmetric.

    Returns
    -------
    P : numpy.ndarray
        The symmetrised solution.
    residual : float
        max |A^T P + P A + Q|.
    """
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    return P, float(np.max(np.abs(A.T @ P + P @ A + Q)))


def lyapunov_exact(A: sp.Matrix, Q: sp.Matrix) -> sp.Matrix | None:
    """P = P^T with A^T P + P A = -Q over the rationals: 15 unknowns, one linear system.

    Parameters
    ----------
    A : sympy.Matrix
        Shape (n, n), rational.
    Q : sympy.Matrix
        Shape (n, n), rational and symmetric.

    Returns
    -------
    sympy.Matrix or None
        The exact P, or None when the system is singular (A and -A^T share an eigenvalue).
    """
    n = A.shape[0]
    syms = {}
    P = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            syms[i, j] = sp.Symbol(f"p{i}{j}")
            P[i, j] = P[j, i] = syms[i, j]
    eqs = A.T * P + P * A + Q
    unknowns = list(syms.values())
    rows = [eqs[i, j] for i in range(n) for j in range(i, n)]
    M, b = sp.linear_eq_to_matrix(rows, unknowns)
    try:
        sol = M.LUsolve(b)
    except (ValueError, ZeroDivisionError):
        return None  # singular: A and -A^T share an eigenvalue
    return P.subs(dict(zip(unknowns, sol)))


def sylvester(P: sp.Matrix) -> list[sp.Expr]:
    """Leading principal minors of the symmetric P (all > 0 iff P > 0, Sylvester's criterion).

    Computed by fraction-free (Bareiss) elimination, so a rational P gives rational
    minors, exactly.

    Parameters
    ----------
    P : sympy.Matrix
        A symmetric matrix.

    Returns
    -------
    list of sympy.Expr
        Its leading principal minors, of orders 1..n.
    """
    return [P[:m, :m].det(method="bareiss") for m in range(1, P.shape[0] + 1)]


def positive_definite(M: sp.Matrix) -> bool:
    """M = M^T > 0, decided exactly by Sylvester's criterion (M rational).

    Parameters
    ----------
    M : sympy.Matrix
        A rational symmetric matrix.

    Returns
    -------
    bool
        Whether every leading principal minor is > 0.
    """
    return all(m > 0 for m in sylvester(M))
