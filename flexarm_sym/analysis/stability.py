"""The stability certificate: Hurwitz gains, the Lyapunov matrix P, Theorem 1's constants.

Exact where exactness is possible: the observer gains, Q, sigma and c are turned into
rationals (from their decimal representation, 0.01 -> 1/100), and the Routh table, the
Hurwitz minors, P of A^T P + P A = -Q, Sylvester's criterion and every premise of
Theorem 1 are decided over the rationals with sympy (no float and no ``nsimplify`` in
between: nsimplify turns large rationals into radicals). Exact numbers are printed as
fractions p/q. scipy gives the numerical twins, and the certificate reports both.

Theorem 1's C, D and the bound are numbers only when every premise they rest on holds
(:data:`PREMISE_NAMES`); otherwise the certificate names the premises that fail and
gives None in their place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import casadi as ca
import numpy as np
import scipy.linalg
import sympy as sp

from ..model.observer import companion_matrix
from ..model.parameters import observer_gains
from ..outputs import Record
from ..settings import Settings

if TYPE_CHECKING:
    from ..simulation.simulation import SimulationResult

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


class Premise(TypedDict):
    """One premise of Theorem 1: whether it holds, decided exactly, and the numbers behind it."""

    holds: bool
    detail: str


@dataclass(frozen=True)
class Certificate(Record):
    """The stability certificate of one setting (:func:`certificate`; ``flexarm stability --json``).

    Exact numbers are fractions p/q as strings; their float twins are beside them.
    ``cert["C"]`` reads a field like the dict the certificate once was; :meth:`to_dict`
    gives the JSON keys of ``flexarm stability --json``, in this order.
    """

    observer_gains: list[float]
    observer_gains_exact: list[str]
    char_poly_roots: list[list[float]]  # [re, im] of each root of p(s)
    hurwitz: bool
    rhp_roots: int
    imaginary_axis_roots: bool
    routh_first_column: list[str]
    hurwitz_minors: list[str]  # at the exact gains
    hurwitz_conditions: list[str]  # in the symbols k1..k5
    stability_margin: float  # max Re of the roots
    Q: list[list[float]]
    q: float
    P: list[list[float]]
    P_exact: list[list[str]] | None  # None: A^T P + P A = -Q has no unique solution
    sylvester_minors: list[str]
    P_positive_definite: bool
    lyapunov_residual: float
    lambda_min_P: float
    lambda_max_P: float
    norm_P: float
    condition_number_P: float
    C_terms: dict[str, float | None]
    C: float | None  # None unless every premise holds
    C_binding: str | None
    premises: dict[str, Premise]
    premises_hold: bool
    failing_premises: list[str]
    D: float | None = None  # from a run: :func:`ultimate_bound`
    bound: float | None = None
    message: str = ""


SIGMA_INDICES = (2, 4, 5)  # the fuzzy terms theta_k^T phi_k, k = 2, 4, 5 (eq. 21)

#: Every premise Theorem 1's C, D and bound rest on, in the order they are checked.
PREMISE_NAMES = (
    "A Hurwitz",
    "P > 0",
    "lambda_min(Q) > 3",
    "c_i > 0",
    *(f"sigma{k} > 1/2 + ||P||^2" for k in SIGMA_INDICES),
    "direction by N(zeta)",
    "no voltage limit",
    "no limit compensation",
    "N(zeta) uncapped",
    "zeta' not rate-limited",
    "evidence r5",
    "continuous-time controller",
    "exact measurement",
    "backstepping law",
    "fuzzy systems carry all of f_k",
)
#: The premises that say the loop is the one Theorem 1 proves (not a property of k, Q, c, sigma):
#: each structural departure the settings allow fails one of them by name (:func:`structural_premises`).
STRUCTURAL_PREMISES = PREMISE_NAMES[PREMISE_NAMES.index("direction by N(zeta)") :]


def structural_premises(s: Settings) -> dict[str, Premise]:
    """Whether the loop of ``s`` is the one Theorem 1 proves, one premise per departure.

    The proof (eq. (24)-(62)) is for the continuous-time loop of eq. (21)-(56) with the
    unbounded Nussbaum gain N(zeta) = exp(zeta^2) cos(pi zeta / 2) of Lemma 1 driven by
    zeta' = gamma r5 a (eq. (50)), v applied as commanded, and y measured continuously.
    Each setting that changes that structure, at any value other than its default "as in
    the paper", fails a premise here:

    - direction by N(zeta): ``controller.direction = 'nussbaum'`` (the start-up sign
      identifier's d is not Lemma 1's gain);
    - no voltage limit: ``controller.v_max = inf`` (a saturated v is not the v of eq. (49),
      and Lemma 1 needs N(zeta) to reach any magnitude through v);
    - no limit compensation: ``controller.limit_compensation = False`` (the extra term in
      w5' is not in eq. (28), so the r-steps of the proof do not close);
    - N(zeta) uncapped: ``controller.nussbaum_cap = inf`` (a capped N has bounded lobes,
      which Lemma 1's integral argument rules out);
    - zeta' not rate-limited: ``controller.nussbaum_rate_scale = inf`` (a rate-limited
      zeta' is not eq. (50), and Lemma 1 integrates eq. (50)'s zeta');
    - evidence r5: ``controller.nussbaum_evidence = 'r5'`` (zeta' = gamma z5 a leaves the
      r5 cross term of V5 in the proof uncancelled);
    - continuous-time controller: ``controller.sample_period = 0`` (a sampled controller
      holds v between samples; read with getattr so that settings without the field, all
      continuous, pass);
    - exact measurement: ``sensor.resolution = 0`` and ``sensor.noise_std = 0`` (a quantised
      or noisy y enters the observer's injection k (y - xh1) in rows 1 and 3 of eq. (24),
      which have no fuzzy term to absorb it);
    - backstepping law: ``controller.law = 'backstepping'`` (the flatness law is another
      controller);
    - fuzzy systems carry all of f_k: ``fuzzy.prior = 'none'`` (with the nominal prior the
      approximation of eq. (9) is of the residual, which the proof does not treat).

    What is *not* a premise, and why (docs/stability.md, "Sensor bias and nominal model"):
    a constant ``sensor.y_bias`` is the proved loop for the shifted arm x1 + y_bias (only
    f2 and f4 change, as functions; the bound is then on the measured z1); a nominal model
    off the arm changes f2, f4 and f5 of the chain coordinates, which the fuzzy terms stand
    for (eq. (24)'s eps, fitted along the run by :func:`approximation_errors`).

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    dict
        name -> {"holds": bool, "detail": str}, the names of :data:`STRUCTURAL_PREMISES`, in order.
    """
    c, sn = s.controller, s.sensor
    sample_period, resolution = c.sample_period, sn.resolution

    def premise(holds: bool, setting: str, why: str) -> Premise:
        return {"holds": bool(holds), "detail": setting + ("" if holds else f": {why}")}

    direction = c.direction
    return {
        "direction by N(zeta)": premise(
            direction == "nussbaum",
            f"controller.direction = {direction!r}",
            "the sign identifier's switch is not Lemma 1's Nussbaum gain",
        ),
        "no voltage limit": premise(
            math.isinf(c.v_max),
            f"controller.v_max = {c.v_max:g} V",
            "a saturated v is not eq. (49)'s, and Lemma 1 needs N(zeta) a / b to reach any size",
        ),
        "no limit compensation": premise(
            not c.limit_compensation,
            f"controller.limit_compensation = {c.limit_compensation}",
            "its term in w5' is not in eq. (28)",
        ),
        "N(zeta) uncapped": premise(
            math.isinf(c.nussbaum_cap),
            f"controller.nussbaum_cap = {c.nussbaum_cap:g}",
            "a capped N(zeta) has bounded lobes, which Lemma 1 rules out",
        ),
        "zeta' not rate-limited": premise(
            math.isinf(c.nussbaum_rate_scale),
            f"controller.nussbaum_rate_scale = {c.nussbaum_rate_scale:g}",
            "zeta' = gamma e a / (1 + |e a| / s0) is not eq. (50)",
        ),
        "evidence r5": premise(
            c.nussbaum_evidence == "r5",
            f"controller.nussbaum_evidence = {c.nussbaum_evidence!r}",
            "zeta' = gamma z5 a is not eq. (50)'s gamma r5 a",
        ),
        "continuous-time controller": premise(
            sample_period == 0.0,
            f"controller.sample_period = {sample_period:g} s",
            "a sampled controller holds v between samples; Theorem 1 is for the continuous loop",
        ),
        "exact measurement": premise(
            resolution == 0.0 and sn.noise_std == 0.0,
            f"sensor.resolution = {resolution:g} rad/count, sensor.noise_std = {sn.noise_std:g} rad",
            "a quantised or noisy y drives rows 1 and 3 of eq. (24), which no fuzzy term covers",
        ),
        "backstepping law": premise(
            c.law == "backstepping",
            f"controller.law = {c.law!r}",
            "the flatness law's feedforward and error feedback are not the virtual laws (32)-(50) "
            "the proof steps through",
        ),
        "fuzzy systems carry all of f_k": premise(
            s.fuzzy.prior == "none",
            f"fuzzy.prior = {s.fuzzy.prior!r}",
            "F_k = f_k(nominal) + theta_k' phi_k is not eq. (9)'s approximation of f_k alone; "
            "the proof's eps_k bounds are for theta_k' phi_k",
        ),
    }


def theorem_premises(
    rt: RouthResult,
    P_exact: sp.Matrix | None,
    Q_exact: sp.Matrix,
    c: Sequence[float],
    sigma: Sequence[float],
    P: np.ndarray,
    Q: np.ndarray,
) -> dict[str, Premise]:
    """Each premise of Theorem 1 on the gains (eq. 23, 59-62), decided exactly over the rationals.

    - A Hurwitz: the Routh table of p(s) (eq. 22);
    - P > 0: Sylvester's criterion on the exact P of A^T P + P A = -Q (eq. 23);
    - lambda_min(Q) > 3: Q - 3 I > 0 by Sylvester (the 3 |e|^2 of V0's Young bounds);
    - c_i > 0 for i = 1..5 (the 2 c_i of C);
    - sigma_k > 1/2 + ||P||^2 for k = 2, 4, 5: (sigma_k - 1/2) I - P^2 > 0 by Sylvester,
      which for a symmetric P is the same inequality (the eigenvalues of P^2 are
      lambda_i(P)^2, the largest ||P||^2) without the irrational ||P||.

    Whether the loop is the one the theorem proves is :func:`structural_premises`.

    Parameters
    ----------
    rt
        The Routh result of p(s).
    P_exact, Q_exact
        The exact Lyapunov pair (P_exact None: the equation has no unique solution).
    c, sigma
        The controller's c1..c5 and sigma2, sigma4, sigma5 (read as exact decimals).
    P, Q
        Their float twins, for the margins printed in each ``detail``.

    Returns
    -------
    dict
        name -> {"holds": bool, "detail": str}: the names of :data:`PREMISE_NAMES` before
        :data:`STRUCTURAL_PREMISES`.
    """
    out: dict[str, Premise] = {}
    axis = " and roots on the imaginary axis" if rt.axis_roots else ""
    out["A Hurwitz"] = {"holds": bool(rt.hurwitz), "detail": f"{rt.rhp_roots} roots in the right half-plane{axis}"}
    if P_exact is None:
        out["P > 0"] = {"holds": False, "detail": "A and -A^T share an eigenvalue: A^T P + P A = -Q has no unique P"}
    else:
        signs = "".join("+" if m > 0 else ("0" if m == 0 else "-") for m in sylvester(P_exact))
        out["P > 0"] = {
            "holds": positive_definite(P_exact),
            "detail": f"Sylvester's criterion over the rationals: minors' signs {signs}",
        }
    lam_q = float(np.min(np.linalg.eigvalsh(Q)))
    out["lambda_min(Q) > 3"] = {
        "holds": positive_definite(Q_exact - 3 * sp.eye(Q_exact.shape[0])),
        "detail": f"lambda_min(Q) = {lam_q:.6g}",
    }
    out["c_i > 0"] = {"holds": all(rational(ci) > 0 for ci in c), "detail": f"c = {tuple(c)}"}
    norm_p = float(np.linalg.norm(P, 2))
    for k, sg in zip(SIGMA_INDICES, sigma):
        name = f"sigma{k} > 1/2 + ||P||^2"
        if P_exact is None:
            out[name] = {"holds": False, "detail": "no P"}
            continue
        margin = (rational(sg) - sp.Rational(1, 2)) * sp.eye(P_exact.shape[0]) - P_exact * P_exact
        out[name] = {"holds": positive_definite(margin), "detail": f"{sg:g} vs {0.5 + norm_p**2:.6g}"}
    return out


def theorem_constants(
    P: np.ndarray, Q: np.ndarray, c: Sequence[float], sigma: Sequence[float], premises: dict[str, Premise]
) -> dict[str, Any]:
    """The terms of C = min{(lambda_min(Q) - 3)/lambda_max(P), 2 c_i, 2 sigma_k - 1 - 2||P||^2} (eq. 62).

    [fix] the paper divides by lambda_min(P); V0 = e^T P e <= lambda_max(P) |e|^2 needs lambda_max.

    A term is a number only if what it rests on holds: the observer and sigma terms
    need V0 = e^T P e to be a Lyapunov function (A Hurwitz and P > 0; for an indefinite P
    lambda_max(P) bounds nothing), and C itself needs every premise in ``premises``
    (then every term is > 0). Otherwise the term, C and the binding term are None.

    Parameters
    ----------
    P : numpy.ndarray
        The Lyapunov matrix (float).
    Q : numpy.ndarray
        Q of A^T P + P A = -Q (float).
    c : sequence of float
        c1..c5.
    sigma : sequence of float
        sigma2, sigma4, sigma5.
    premises : dict of str to Premise
        :func:`theorem_premises`.

    Returns
    -------
    dict
        ``C_terms`` (name -> float or None), ``C`` (float or None), ``binding`` (the name
        of the least term, or None) and ``lambda_min_Q``.
    """
    lam_q = float(np.min(np.linalg.eigvalsh(Q)))
    lyapunov = premises["A Hurwitz"]["holds"] and premises["P > 0"]["holds"]
    lam_max = float(np.linalg.eigvalsh(P).max())
    norm_p = float(np.linalg.norm(P, 2))
    terms: dict[str, float | None] = {"observer": (lam_q - 3) / lam_max if lyapunov else None}
    for i, ci in enumerate(c):
        terms[f"2c{i + 1}"] = 2 * ci
    for k, s in zip(SIGMA_INDICES, sigma):
        terms[f"sigma{k}"] = 2 * s - 1 - 2 * norm_p**2 if lyapunov else None
    C, binding = None, None
    if all(p["holds"] for p in premises.values()):
        numbers = {name: v for name, v in terms.items() if v is not None}  # every term, when the premises hold
        binding = min(numbers, key=numbers.__getitem__)
        C = float(numbers[binding])
    return {"C_terms": terms, "C": C, "binding": binding, "lambda_min_Q": lam_q}


def optimal_q(P1: np.ndarray, c: Sequence[float], sigma: Sequence[float]) -> tuple[float | None, float]:
    """q maximising C for Q = q I (P scales with q). Returns (q, C) or (None, best C <= 0).

    Parameters
    ----------
    P1 : numpy.ndarray
        The P of Q = I.
    c : sequence of float
        c1..c5.
    sigma : sequence of float
        sigma2, sigma4, sigma5.

    Returns
    -------
    q : float or None
        The best q, or None if no q gives C > 0.
    C : float
        C at that q (the best C, <= 0, when q is None).

    Raises
    ------
    ValueError
        If P1 (the P of Q = I) is not positive definite: then A is not Hurwitz and no q
        makes e^T P e a Lyapunov function.
    """
    ev = np.linalg.eigvalsh(P1)
    if ev.min() <= 0:
        raise ValueError("optimal_q: P(Q = I) is not positive definite (A is not Hurwitz)")
    lam1 = float(ev.max())

    def C_of(q):
        return min((q - 3) / (q * lam1), 2 * min(c), 2 * min(sigma) - 1 - 2 * (q * lam1) ** 2)

    qs = np.concatenate([[3.0], np.geomspace(3.0001, 1e6, 4000)])
    vals = np.array([C_of(q) for q in qs])
    i = int(np.argmax(vals))
    return (float(qs[i]), float(vals[i])) if vals[i] > 0 else (None, float(vals[i]))


@dataclass
class _Hurwitz:
    """The characteristic polynomial's verdict: Routh table, roots, margin and Hurwitz minors."""

    routh: RouthResult
    roots: np.ndarray
    margin: float  # max Re of the roots
    minors: list[sp.Expr]  # the Hurwitz minors at the exact gains


@dataclass
class _Lyapunov:
    """Q = q Q0 and P of A^T P + P A = -Q, in floats and over the rationals (P_exact None: singular)."""

    Q: np.ndarray
    Q_exact: sp.Matrix
    P: np.ndarray
    residual: float
    P_exact: sp.Matrix | None


def _gains(s: Settings) -> tuple[tuple[float, ...], list[sp.Rational]]:
    """The observer gains k1..k5 as floats and exactly: poles give exact gains by expansion over
    the rationals; printed gains are read as exact decimals."""
    k = observer_gains(s)
    k_exact = exact_gains_from_poles(s.observer.poles) if s.observer.poles is not None else [rational(v) for v in k]
    return k, k_exact


def _hurwitz(k, k_exact) -> _Hurwitz:
    """The Routh table of p(s) over the rationals, its roots in floats and the Hurwitz minors."""
    rt = routh([1] + list(k_exact))
    roots = np.roots([1.0, *k])
    return _Hurwitz(routh=rt, roots=roots, margin=float(np.max(roots.real)), minors=hurwitz_minors(k_exact))


def _choose_q(
    s: Settings, A: np.ndarray, Q0: np.ndarray, hurwitz: bool, q: float | None, optimise_q: bool
) -> tuple[float, list[str]]:
    """q of Q = q Q0: ``q``, else ``stability.q``, or with ``optimise_q`` the q maximising C
    (:func:`optimal_q`) when A is Hurwitz; and the messages saying what was not done."""
    c, sigma = s.controller.c, s.controller.sigma
    q_used = s.stability.q if q is None else q
    msgs = []
    if optimise_q and not hurwitz:
        msgs.append(f"q not optimised: A(k) is not Hurwitz, so no Q gives P > 0 (q = {q_used:g} kept)")
    elif optimise_q:
        # optimal_q works with lambda_min(Q) = q: normalise Q0 to lambda_min = 1, then undo it
        lam0 = float(np.linalg.eigvalsh(Q0).min())
        P1, _ = lyapunov_numeric(A, Q0 / lam0)
        q_best, C_best = optimal_q(P1, c, sigma)
        if q_best is None:
            msgs.append(
                f"no Q = q I gives C > 0 (best C = {C_best:.3g}): sigma_k > 1/2 + ||P||^2 and "
                "lambda_min(Q) > 3 cannot hold together for these gains"
            )
        else:
            q_used = q_best / lam0
    return q_used, msgs


def _lyapunov(s: Settings, k, A: np.ndarray, A_exact: sp.Matrix, Q0: np.ndarray, q_used: float) -> _Lyapunov:
    """Q = q Q0 and P of A^T P + P A = -Q, by scipy and over the rationals.

    Raises
    ------
    SettingsError
        If P (or A) is not representable in double: the gains make it overflow.
    """
    Q0_exact = sp.eye(5) if s.stability.Q is None else sp.Matrix([[rational(v) for v in r] for r in s.stability.Q])
    Q = q_used * Q0
    Q_exact = rational(q_used) * Q0_exact
    P, residual = lyapunov_numeric(A, Q)
    if not (np.isfinite(A).all() and np.isfinite(P).all()):
        from ..errors import SettingsError

        raise SettingsError(
            f"observer gains k = {tuple(k)}: A^T P + P A = -Q has no P representable in double "
            "for these gains (it overflows); give smaller gains or observer.poles"
        )
    # backward error of the solve: 1e-19 for the presets' gains up to q = 1e200, 1 once q P overflows;
    # and Theorem 1's premises square ||P|| (sigma > 1/2 + ||P||^2), which overflows from ||P|| ~ 1e154
    norm_p = np.linalg.norm(P, 2)
    scale = 2 * np.linalg.norm(A, 2) * norm_p + np.linalg.norm(Q, 2)
    if not (residual <= 1e-8 * scale and norm_p < 1e154):  # 1e154**2 is near the largest double
        from ..errors import SettingsError

        # P scales with q: a q near the double range leaves a P whose products overflow
        raise SettingsError(
            f"stability.q = {q_used:g}: P of A^T P + P A = -Q is beyond double (||P|| = {norm_p:.3g}, "
            f"residual {residual:.3g}); give a smaller q (P scales with q)"
        )
    return _Lyapunov(Q=Q, Q_exact=Q_exact, P=P, residual=residual, P_exact=lyapunov_exact(A_exact, Q_exact))


def _verdict(rt: RouthResult, ly: _Lyapunov, premises: dict[str, Premise], th: dict[str, Any]) -> list[str]:
    """The certificate's message in parts: A not Hurwitz (and P indefinite), the failing premises
    or C with its binding term."""
    msgs = []
    failing = [name for name, pr in premises.items() if not pr["holds"]]
    if not rt.hurwitz:
        msgs.append(
            f"A(k) is not Hurwitz: {rt.rhp_roots} roots in the right half-plane"
            + (" (and roots on the imaginary axis)" if rt.axis_roots else "")
            + "; P solves the Lyapunov equation but is indefinite"
            * (ly.P_exact is not None and not premises["P > 0"]["holds"])
        )
    if failing:
        msgs.append(
            "Theorem 1 gives no C and no bound: failing premise"
            + "s" * (len(failing) > 1)
            + ": "
            + "; ".join(f"{name} ({premises[name]['detail']})" for name in failing)
        )
    else:
        msgs.append(f"all premises of Theorem 1 hold: C = {th['C']:.6g} (binding term: {th['binding']})")
    return msgs


def certificate(s: Settings, q: float | None = None, optimise_q: bool = False) -> Certificate:
    """Hurwitz verdict, P, Sylvester, Theorem 1's premises and C for the settings ``s``.

    The steps: the observer gains, exact (:func:`_gains`); the Routh table, roots and
    Hurwitz minors of p(s) (:func:`_hurwitz`); the q of Q = q Q0 (:func:`_choose_q`);
    the Lyapunov pair P, numerically and exactly (:func:`_lyapunov`); Theorem 1's
    premises on the gains (:func:`theorem_premises`) and on the loop's structure
    (:func:`structural_premises`), its constants (:func:`theorem_constants`); the
    verdict in words (:func:`_verdict`).

    Parameters
    ----------
    s
        The settings (observer gains or poles, controller c and sigma, stability.q/Q).
    q
        Q = q Q0 (default ``stability.q``).
    optimise_q
        Choose q to maximise C instead (only when A is Hurwitz).

    Returns
    -------
    Certificate
        The keys of ``flexarm stability --json`` (README, *Stability certificate and
        audit*). Exact numbers (``observer_gains_exact``, ``hurwitz_minors``, ``P_exact``,
        ``sylvester_minors``) are fractions p/q. ``premises`` holds each premise of
        :data:`PREMISE_NAMES` with ``holds`` and ``detail``; ``premises_hold`` says whether
        all do and ``failing_premises`` names those that do not. ``C`` and ``C_binding``
        are None unless every premise holds (then C > 0); ``D`` and ``bound`` are None
        (:func:`ultimate_bound` computes them from a run).

    Raises
    ------
    SettingsError
        If A^T P + P A = -Q has no P representable in double for these gains (it overflows).
    """
    k, k_exact = _gains(s)
    hz = _hurwitz(k, k_exact)
    rt = hz.routh
    A = np.array(companion_matrix(k), dtype=float)
    A_exact = sp.Matrix(companion_matrix(k_exact))
    Q0 = np.eye(5) if s.stability.Q is None else np.array(s.stability.Q, float)
    q_used, msgs = _choose_q(s, A, Q0, rt.hurwitz, q, optimise_q)
    ly = _lyapunov(s, k, A, A_exact, Q0, q_used)
    c, sigma = s.controller.c, s.controller.sigma
    premises = theorem_premises(rt, ly.P_exact, ly.Q_exact, c, sigma, ly.P, ly.Q) | structural_premises(s)
    th = theorem_constants(ly.P, ly.Q, c, sigma, premises)
    msgs += _verdict(rt, ly, premises, th)
    failing = [name for name, pr in premises.items() if not pr["holds"]]
    P, P_exact = ly.P, ly.P_exact
    syl = sylvester(P_exact) if P_exact is not None else []
    ev = np.linalg.eigvalsh(P)
    return Certificate(
        observer_gains=list(k),
        observer_gains_exact=[exact_str(v) for v in k_exact],
        char_poly_roots=[[float(r.real), float(r.imag)] for r in hz.roots],
        hurwitz=bool(rt.hurwitz),
        rhp_roots=int(rt.rhp_roots),
        imaginary_axis_roots=bool(rt.axis_roots),
        routh_first_column=[str(v) for v in rt.first_column],
        hurwitz_minors=[exact_str(m) for m in hz.minors],
        hurwitz_conditions=[f"{sp.sstr(m)} > 0" for m in hurwitz_minors()],
        stability_margin=hz.margin,
        Q=ly.Q.tolist(),
        q=q_used,
        P=P.tolist(),
        P_exact=[[exact_str(v) for v in row] for row in P_exact.tolist()] if P_exact is not None else None,
        sylvester_minors=[exact_str(m) for m in syl],
        P_positive_definite=premises["P > 0"]["holds"],
        lyapunov_residual=ly.residual,
        lambda_min_P=float(ev.min()),
        lambda_max_P=float(ev.max()),
        norm_P=float(np.linalg.norm(P, 2)),
        condition_number_P=float(abs(ev).max() / abs(ev).min()) if abs(ev).min() > 0 else float("inf"),
        C_terms=th["C_terms"],
        C=th["C"],
        C_binding=th["binding"],
        premises=premises,
        premises_hold=not failing,
        failing_premises=failing,
        D=None,
        bound=None,
        message="; ".join(msgs),
    )


def dead_zone_residual_bound(s: Settings) -> float:
    """h_bar with u = m v + h, |h| <= h_bar, eq. (17): the dead band's reach max(m_r b_r, m_l |b_l|).

    Parameters
    ----------
    s : Settings
        The dead zone (``dead_zone.*``).

    Returns
    -------
    float
        h_bar [V].
    """
    dz = s.dead_zone
    return max(dz.m_r * dz.b_r, dz.m_l * abs(dz.b_l))


def minimax_fit(Phi: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, float]:
    """theta* = argmin_theta max_j |f_j - Phi_j theta| (Chebyshev fit, eq. (15)) by linprog.

    Parameters
    ----------
    Phi : numpy.ndarray
        The basis at each sample, shape (n, m).
    f : numpy.ndarray
        The target at each sample, shape (n,).

    Returns
    -------
    theta : numpy.ndarray
        The minimax coefficients, shape (m,).
    eps : float
        The least max |f_j - Phi_j theta|.

    Raises
    ------
    RuntimeError
        If the linear program fails.
    """
    from scipy.optimize import linprog

    n, m = Phi.shape
    cost = np.r_[np.zeros(m), 1.0]
    A = np.block([[Phi, -np.ones((n, 1))], [-Phi, -np.ones((n, 1))]])
    b = np.r_[f, -f]
    res = linprog(cost, A_ub=A, b_ub=b, bounds=[(None, None)] * m + [(0, None)], method="highs")
    if not res.success:
        raise RuntimeError(f"minimax fit failed: {res.message}")
    return res.x[:m], float(res.x[m])


def approximation_errors(result: SimulationResult, max_samples: int = 3000) -> dict[int, dict[str, Any]]:
    """theta_k* and eps_k for k = 2, 4, 5 over the states a simulated trajectory visits.

    The targets are what each fuzzy term stands for in the observer: f2 = s2' - s3,
    f4 = s4' - s5 and f5 = s5' - b_obs u_obs (chain coordinates s = T x with the controller's
    T, exact plant: s5' = f5 + g u with the true dead zone's u, so a nominal model off the
    arm lands in these targets). The basis is evaluated on what the loop's basis reads,
    the measured y (with ``sensor.y_bias``) and the observer's states.

    Parameters
    ----------
    result : SimulationResult
        A run (its settings give p and the observer's input gain).
    max_samples : int
        At most this many samples of the run, evenly spaced, enter the fits.

    Returns
    -------
    dict of int to dict
        For k = 2, 4, 5: ``theta_star`` (list) and ``eps`` (float).
    """
    from ..model.closed_loop import SLICES
    from ..model.fuzzy import fuzzy_basis
    from ..model.parameters import parameter_vector
    from ..model.plant import pure_feedback

    s = result.settings
    p = parameter_vector(s)
    idx = np.linspace(0, len(result.t) - 1, min(max_samples, len(result.t))).astype(int)
    X = result.X[idx]
    sig = {k: v[idx] for k, v in result.signals.items()}
    x, xh, filt = X[:, SLICES["x"]], X[:, SLICES["xh"]], X[:, SLICES["filtered"]]
    pf = pure_feedback().map(len(idx))
    f2, f4, f5, g = (np.asarray(v).ravel() for v in pf(x.T, np.repeat(p[:, None], len(idx), 1)))
    # s5' - b_obs u_obs with the input the plant received (u) and the one the observer was given (u_obs)
    f5 = f5 + g * sig["u"] - s.observer.input_gain * sig["u_obs"]
    y = sig["y_measured"]
    inputs = {
        2: np.c_[y, xh[:, 1], filt[:, 0]],
        4: np.c_[y, xh[:, 1], xh[:, 2], xh[:, 3], filt[:, 1]],
        5: np.c_[y, xh[:, 1], xh[:, 2], xh[:, 3], xh[:, 4], filt[:, 2]],
    }
    out: dict[int, dict[str, Any]] = {}
    for kk, target in ((2, f2), (4, f4), (5, f5)):
        z = inputs[kk]
        phi = np.asarray(fuzzy_basis(z.shape[1]).map(len(idx))(z.T, np.repeat(p[:, None], len(idx), 1))).T
        theta, eps = minimax_fit(phi, target)
        out[kk] = {"theta_star": theta.tolist(), "eps": eps}
    return out


def ultimate_bound(cert: Certificate, result: SimulationResult) -> dict[str, Any]:
    """D of Theorem 1 from the minimax fit, the bound sqrt(2 D / C) on |z1|, and |z1| observed.

    D = sum_k sigma_k ||theta_k*||^2 + 1/2 sum_k eps_k^2 + 1/2 h_bar^2 + ||P||^2 sum_k eps_k^2,
    k = 2, 4, 5 (eq. (24): eps = (0, eps2, 0, eps4, eps5); eq. (62)).

    Parameters
    ----------
    cert
        The certificate of ``result.settings`` (:func:`certificate`).
    result
        A simulated run of the same settings.

    Returns
    -------
    dict
        ``D``, ``bound`` (None with ``reason`` saying why unless every premise of Theorem 1
        holds and the run reached its end), ``fits`` (theta_k* and eps_k, None when
        refused), ``h_bar``, ``observed_max_abs_z1_second_half`` and ``conservatism``
        (bound / observed).
    """
    s = result.settings
    h_bar = dead_zone_residual_bound(s)
    # z1 as the controller defines it, on the measured y (a sensor bias shifts the arm's error by y_bias)
    z1 = np.abs(result.signals["y_measured"] - result.signals["y_r"])
    late = result.t >= result.t[-1] / 2 if len(result.t) else np.zeros(0, bool)
    observed = float(z1[late].max()) if late.any() and np.isfinite(z1[late]).all() else None
    out: dict[str, Any] = {
        "fits": None,
        "h_bar": h_bar,
        "D": None,
        "bound": None,
        "reason": None,
        "observed_max_abs_z1_second_half": observed,
        "conservatism": None,
    }
    if not cert.premises_hold:
        out["reason"] = (
            "Theorem 1 gives no bound: failing premise"
            + "s" * (len(cert.failing_premises) > 1)
            + ": "
            + ", ".join(cert.failing_premises)
        )
        return out
    if not result.success:
        # theta* and eps are fitted over the visited states: a run that stopped early visits too few
        out["reason"] = f"no bound from a run that did not reach its end ({result.status}: {result.message})"
        return out
    fits = approximation_errors(result)
    norm_p = cert.norm_P
    eps2 = sum(f["eps"] ** 2 for f in fits.values())
    D = (
        sum(sg * float(np.dot(f["theta_star"], f["theta_star"])) for sg, f in zip(s.controller.sigma, fits.values()))
        + 0.5 * eps2
        + 0.5 * h_bar**2
        + norm_p**2 * eps2
    )
    bound = float(np.sqrt(2 * D / cert.C))
    out.update(
        {
            "fits": {str(k): v for k, v in fits.items()},
            "D": float(D),
            "bound": bound,
            "conservatism": (bound / observed) if observed else None,
        }
    )
    return out


def search_feasible(s: Settings, pole_grid: Sequence[float] = (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)) -> dict[str, Any]:
    """Search Q = q I and observer poles all at -p for C > 0 at the settings' sigma.

    P scales with q, so for each p the best q is found on a grid; if none gives C > 0 the
    sigma that would is reported: sigma_k > 1/2 + (q ||P(Q = I)||)^2 with q just above 3.
    The gains cannot mend a loop that is not the one Theorem 1 proves: when a premise of
    :func:`structural_premises` fails, ``feasible`` is False whatever the rows' C (which is
    then what the gains would give the proved loop) and ``failing_premises`` names it.

    Parameters
    ----------
    s : Settings
        The controller's c and sigma.
    pole_grid : sequence of float
        The p of the poles all at -p.

    Returns
    -------
    dict
        ``rows`` (per pole: ``pole``, ``norm_P_at_Q_I``, ``q``, ``C``, ``sigma_needed``),
        ``feasible`` (some q gives C > 0 and every structural premise holds),
        ``failing_premises`` (the structural premises that fail) and ``best`` (the row of
        largest C, or of least sigma needed when no q gives C > 0).
    """
    from ..design import gains_from_poles

    rows: list[dict[str, Any]] = []
    for pole in pole_grid:
        k = gains_from_poles([-pole] * 5)
        P1, _ = lyapunov_numeric(np.array(companion_matrix(k), dtype=float), np.eye(5))
        q, C = optimal_q(P1, s.controller.c, s.controller.sigma)
        norm1 = float(np.linalg.norm(P1, 2))
        rows.append({"pole": -pole, "norm_P_at_Q_I": norm1, "q": q, "C": C, "sigma_needed": 0.5 + (3.03 * norm1) ** 2})
    feasible = [r for r in rows if r["q"] is not None]
    best = max(feasible, key=lambda r: r["C"]) if feasible else min(rows, key=lambda r: r["sigma_needed"])
    failing = [name for name, pr in structural_premises(s).items() if not pr["holds"]]
    return {"rows": rows, "feasible": bool(feasible) and not failing, "failing_premises": failing, "best": best}


# --------------------------------------------------------------------------------------
# A tighter bound: the exact linear structure of the compensated errors

#: The extra damping each step's law puts on r_i: -r1/2 in alpha1, -r2 in alpha2, -r3/2 in
#: alpha3, -r4 in alpha4 and 3/2 r5 in a (eq. 32, 35, 38, 41, 49; control_law.py).
LAW_DAMPING = (0.5, 1.0, 0.5, 1.0, 1.5)


def error_system(s: Settings) -> tuple[np.ndarray, np.ndarray]:
    """A_r and A_w of r' = A_r r + d + e5 q and w' = A_w w + f (see :func:`tighter_bound`).

    A_r = -diag(c_i + LAW_DAMPING_i) + (couplings +1 above, -1 below the diagonal): the
    backstepping cross terms r_i r_{i+1} cancel in r^T A_r r, which is why the paper's V
    works; A_w = -diag(c_i) + (+1 above the diagonal), eq. (33)-(51).

    Parameters
    ----------
    s : Settings
        The controller's c.

    Returns
    -------
    A_r : numpy.ndarray
        Shape (5, 5).
    A_w : numpy.ndarray
        Shape (5, 5).
    """
    c = np.asarray(s.controller.c, float)
    A_r = np.diag(-(c + np.asarray(LAW_DAMPING))) + np.diag(np.ones(4), 1) - np.diag(np.ones(4), -1)
    A_w = np.diag(-c) + np.diag(np.ones(4), 1)
    return A_r, A_w


def driving_terms() -> ca.Function:
    """``driving_terms(t, X, p) -> (d[5], q, f[5], m[5])``: what drives r, w and e (CasADi).

    In chain coordinates, with e = T x - xh the observer error (e1 = y - xh1):

    - d = (e2, k2 e1, k3 e1, k4 e1, k5 e1): the observer injections that the r-steps see
      (y' = xh2 + e2 in step 1, the k_i e1 of eq. (21) in steps 2..5; the paper's
      "eps_i = k_i (y - xh1)", which its proof treats as constants);
    - q = a + b_obs u_obs - [limit compensation] b_obs limit_error: what the input leaves in
      step 5 (the Nussbaum term (1 - b_obs m N / nominal_b) a and the dead-zone residual
      b_obs h, eq. (17), (49));
    - f = (ab_1 - alpha_1, ..., ab_4 - alpha_4, [limit compensation] b_obs limit_error): the
      command filters' errors that drive the compensation signals w (limit_error, a signal, is
      the change the voltage limit makes in the observer's input u_obs);
    - m = (0, f2 - theta2'phi2, 0, f4 - theta4'phi4, f5 + g u - theta5'phi5 - b_obs u_obs):
      the observer's model error, e' = A e + m (eq. 24: Theorem 1's eps + theta~'phi).

    Returns
    -------
    casadi.Function
        ``(t, X, p) -> (d[5], q, f[5], m[5])``.
    """
    from ..model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions
    from ..model.parameters import SymbolicParameters
    from ..model.plant import _sym, chain_scaling, n_parameters, pure_feedback

    f = build_functions(False)
    t, X, p = _sym("t"), _sym("X", N_STATES), _sym("p", n_parameters())
    sig = dict(zip(SIGNAL_NAMES, f["signals"](t, X, p)))
    P = SymbolicParameters(p)
    k = P.vector("observer.k")
    x, xh = X[SLICES["x"]], X[SLICES["xh"]]
    e = chain_scaling()(p) * x - xh
    d = ca.vertcat(e[1], k[1] * e[0], k[2] * e[0], k[3] * e[0], k[4] * e[0])
    b_obs = P["observer.input_gain"]
    limit = ca.if_else(P["controller.limit_compensation"] > 0.5, b_obs * sig["limit_error"], 0)
    q = sig["a"] + b_obs * sig["u_obs"] - limit
    fw = ca.vertcat(sig["ab"] - sig["alpha"], limit)
    f2, f4, f5, g = pure_feedback()(x, p)
    F = sig["F"]
    m = ca.vertcat(0, f2 - F[0], 0, f4 - F[1], f5 + g * sig["u"] - F[2] - b_obs * sig["u_obs"])
    return ca.Function("driving_terms", [t, X, p], [d, q, fw, m], ["t", "X", "p"], ["d", "q", "f", "m"])


def _free_response(A: np.ndarray, x0: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """e^{A tau_j} x0 for increasing tau (tau_0 = 0), stepping by e^{A (tau_j - tau_{j-1})}.

    The output grid is uniform up to rounding, so one expm per distinct step (to 1e-12 s)
    serves the whole window.
    """
    out = np.empty((len(tau), len(x0)))
    out[0] = x0
    steps: dict[float, np.ndarray] = {}
    for j in range(1, len(tau)):
        h = round(float(tau[j] - tau[j - 1]), 12)
        if h not in steps:
            steps[h] = scipy.linalg.expm(A * h)
        out[j] = steps[h] @ out[j - 1]
    return out


def tighter_bound(
    result: SimulationResult, window_start: float = 0.5, horizon_factor: float = 40.0, intervals: int = 8000
) -> dict[str, Any]:
    """An a-posteriori peak-to-peak bound on |z1| along a run, from the loop's exact structure.

    Derivation. With the laws of eq. (32)-(49) and the compensation signals of eq.
    (33)-(51), the compensated errors r = z - w obey, exactly (no Young inequality),

        r' = A_r r + d + e5 q,        w' = A_w w + f,        e' = A e + m,

    with A_r, A_w of :func:`error_system`, A the observer's companion matrix and d, q, f, m
    of :func:`driving_terms` (tests/test_stability.py checks each identity symbolically at
    random states). V = r^T r / 2 gives V' = -sum (c_i + LAW_DAMPING_i) r_i^2 + r^T (d + e5 q):
    the identity behind the paper's steps 1-5, whose Young bounds (1/2 each) only trade
    the damping for the squares of d, q, theta~ and h. Since z1 = r1 + w1 is the output of
    a linear system driven by d, q and f, its sharpest bound from the magnitudes alone is
    the peak-to-peak (L1) gain: for t >= t0

        |z1(t)| <= |e1^T e^{A_r (t - t0)} r(t0) + e1^T e^{A_w (t - t0)} w(t0)|
                   + sum_j ||e1^T e^{A_r tau} e_j||_1 dbar_j + ||e1^T e^{A_r tau} e5||_1 qbar
                   + sum_j ||e1^T e^{A_w tau} e_j||_1 fbar_j,

    where dbar, qbar, fbar are the largest |d_j|, |q|, |f_j| over [t0, t]; the last three
    terms are ``bound`` (the ultimate bound if the magnitudes persist), the first decays.
    The L1 norms are bounded from above rigorously (:func:`flexarm_sym.analysis.kernels.l1_norm_upper`).
    Two weaker variants are reported beside it: ``bound_from_model_error`` drives the
    cascade (e -> d -> r1) by the observer's model error m instead of d (Theorem 1's
    ingredients, eps + theta~'phi, measured rather than fitted; needs A Hurwitz), and
    ``bound_quadratic`` bounds |r1| by V = r^T r / 2 with the Young weights optimised
    (r_i delta_i <= beta_i r_i^2 / 2 + delta_i^2 / (2 beta_i), delta = d + e5 q; C and D of
    V' <= -C V + D traded by a scalar minimisation of D / C), plus the L1 bound on |w1|.

    What it is: a bound along the run, rigorous given the measured magnitudes (that is,
    a posteriori, like Theorem 1's D, whose theta* and eps are fitted along the run too);
    it does not prove that d, q and f stay bounded. It needs neither lambda_min(Q) > 3 nor
    sigma_k > 1/2 + ||P||^2. (Theorem 1's own proof, as printed, rests on
    -sigma theta~^T theta_hat <= -sigma |theta~|^2 + sigma |theta*|^2, which fails whenever
    theta*^T theta_hat < 0 (the valid split gives -sigma/2 |theta~|^2 + sigma/2 |theta*|^2),
    and on treating k_i (y - xh1) as constants.)

    Parameters
    ----------
    result
        A simulated run (it must have reached its end).
    window_start
        t0 as a fraction of the run's end time.
    horizon_factor, intervals
        The L1 integrals run to horizon_factor / (slowest decay rate) on ``intervals``
        intervals, with a rigorous tail beyond.

    Returns
    -------
    dict
        ``bound``, ``bound_from_model_error`` (None with ``reason_model_error`` if A is not
        Hurwitz), ``bound_quadratic``, ``observed_max_abs_z1`` (over [t0, end]),
        ``conservatism`` (bound / observed), ``pointwise_holds`` and ``pointwise_min_margin``
        (the bound with its decaying term against |z1(t)| at every output time in
        [t0, end]), ``window``, ``bars`` (dbar, qbar, fbar, mbar) and ``gains`` (the L1 norms).
        With ``bound`` None, ``reason`` says why.

    Raises
    ------
    ValueError
        If ``window_start`` is not in [0, 1).
    """
    from ..model.closed_loop import SLICES
    from .kernels import l1_norm_upper

    if not 0.0 <= window_start < 1.0:
        raise ValueError(f"window_start = {window_start}: must be in [0, 1)")
    if not result.success:
        return {"bound": None, "reason": f"no bound from a run that did not reach its end ({result.message})"}
    s = result.settings
    A_r, A_w = error_system(s)
    if min(s.controller.c) <= 0:
        return {"bound": None, "reason": "c_i > 0 fails: A_w is not Hurwitz"}
    t, X = result.t, result.X
    t0 = window_start * t[-1]
    win = t >= t0
    n = int(win.sum())
    terms = driving_terms().map(n)(t[win][None, :], X[win].T, np.repeat(result.p[:, None], n, 1))
    d, q, fw, m = (np.atleast_2d(np.asarray(v)).T for v in terms)
    dbar, qbar, fbar, mbar = (np.abs(v).max(axis=0) for v in (d, q, fw, m))
    e1 = np.eye(5)[0]

    def gains(c_out, A, B):
        rate = float(-np.max(np.linalg.eigvals(A).real))
        return l1_norm_upper(c_out, A, B, horizon_factor / rate, intervals)

    g_r = gains(e1, A_r, np.eye(5))
    g_w = gains(e1, A_w, np.eye(5))
    w_part = float(g_w @ fbar)
    bound = float(g_r @ dbar + g_r[4] * qbar[0] + w_part)
    # the cascade e -> d -> r1 driven by the model error m (components 2, 4, 5)
    k = np.asarray(observer_gains(s), float)
    A = np.array(companion_matrix(k), dtype=float)
    out: dict[str, Any] = {"reason_model_error": None, "bound_from_model_error": None}
    if np.max(np.linalg.eigvals(A).real) < 0:
        De = np.zeros((5, 5))
        De[0, 1] = 1.0
        De[1:, 0] = k[1:]
        big = np.block([[A, np.zeros((5, 5))], [De, A_r]])
        Bm = np.vstack([np.eye(5), np.zeros((5, 5))])[:, [1, 3, 4]]
        g_m = gains(np.r_[np.zeros(5), e1], big, Bm)
        out["bound_from_model_error"] = float(g_m @ mbar[[1, 3, 4]] + g_r[4] * qbar[0] + w_part)
        out["gains_model_error"] = g_m.tolist()
    else:
        out["reason_model_error"] = "A is not Hurwitz: the observer error is not driven stably by m"
    # the quadratic Lyapunov bound with optimised Young weights: V' <= -C V + D,
    # C = min 2 (lam_i - beta_i / 2), D = sum delta_i^2 / (2 beta_i); beta_i = 2 lam_i - C is best
    from scipy.optimize import minimize_scalar

    lam = np.asarray(s.controller.c, float) + np.asarray(LAW_DAMPING)
    delta = dbar.copy()
    delta[4] += qbar[0]
    res = minimize_scalar(
        lambda C: float(np.sum(delta**2 / (2 * (2 * lam - C)))) / C,
        bounds=(1e-12, 2 * lam.min() * (1 - 1e-9)),
        method="bounded",
    )
    bound_quadratic = float(np.sqrt(2 * res.fun)) + w_part
    # along the run: the decaying response from r(t0), w(t0) plus the bound
    tau = t[win] - t[win][0]
    r0, w0 = result.signals["r"][win][0], X[win][0, SLICES["w"]]
    free = np.abs(_free_response(A_r, r0, tau)[:, 0] + _free_response(A_w, w0, tau)[:, 0])
    z1 = np.abs(result.signals["y"] - result.signals["y_r"])[win]
    observed = float(z1.max())
    margin = free + bound - z1
    out.update(
        {
            "bound": bound,
            "bound_quadratic": bound_quadratic,
            "observed_max_abs_z1": observed,
            "conservatism": bound / observed if observed > 0 else None,
            "pointwise_holds": bool(np.all(margin >= 0)),
            "pointwise_min_margin": float(margin.min()),
            "window": [float(t0), float(t[-1])],
            "bars": {"d": dbar.tolist(), "q": float(qbar[0]), "f": fbar.tolist(), "m": mbar.tolist()},
            "gains": {"r": g_r.tolist(), "w": g_w.tolist()},
            "reason": None,
        }
    )
    return out
