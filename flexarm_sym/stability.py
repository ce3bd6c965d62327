"""The stability certificate: Hurwitz gains, the Lyapunov matrix P, Theorem 1's constants.

Exact where exactness is possible: the observer gains are turned into rationals (from
their decimal representation), the Routh table, the Hurwitz minors, P of
A^T P + P A = -Q and Sylvester's criterion are computed over the rationals with sympy;
scipy gives the numerical twins, and the certificate reports both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import sympy as sp

from .observer import companion_matrix
from .parameters import observer_gains
from .settings import Settings

S = sp.Symbol("s")
K_SYMBOLS = sp.symbols("k1:6", real=True)


def rational(x) -> sp.Expr:
    """A number as an exact sympy number: 0.01 -> 1/100, "-2+1j" -> -2 + I, 3 -> 3."""
    if isinstance(x, sp.Basic):
        return x
    z = complex(x)
    re = sp.Rational(repr(z.real)) if z.real == z.real else sp.nan
    im = sp.Rational(repr(z.imag))
    return re + sp.I * im if im != 0 else re


def characteristic_polynomial(k) -> sp.Poly:
    """p(s) = s^5 + k1 s^4 + k2 s^3 + k3 s^2 + k4 s + k5 of the companion matrix A(k), eq. (22)."""
    A = sp.Matrix(companion_matrix([rational(v) if not isinstance(v, sp.Basic) else v for v in k]))
    return sp.Poly((S * sp.eye(5) - A).det(), S)


def exact_gains_from_poles(poles) -> list[sp.Expr]:
    """Gains from poles over the rationals: exact rationals in, exact rationals out."""
    expr = sp.expand(sp.prod([S - rational(p) for p in poles]))
    coeffs = sp.Poly(expr, S).all_coeffs()[1:]
    out = [sp.nsimplify(sp.re(c)) if sp.im(c) == 0 else c for c in coeffs]
    if any(sp.im(c) != 0 for c in out):
        raise ValueError("poles must come in conjugate pairs for real gains")
    return out


@dataclass
class RouthResult:
    first_column: list[sp.Expr]
    rhp_roots: int
    axis_roots: bool          # a zero row appeared: roots symmetric about the origin (on the axis or mirrored)
    hurwitz: bool


def routh(coeffs) -> RouthResult:
    """Routh table over the rationals for a0 s^n + a1 s^(n-1) + ... (a0 > 0).

    A zero leading entry is replaced by eps -> 0+ (the sign is taken in that limit); a
    zero row is replaced by the derivative of the auxiliary polynomial. The number of
    sign changes of the first column is the number of roots with Re > 0.
    """
    eps = sp.Symbol("eps", positive=True)
    a = [rational(c) for c in coeffs]   # exact as given: nsimplify would turn big rationals into radicals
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
        new = [sp.simplify((lead * prev2[j + 1] - prev2[0] * prev[j + 1]) / lead) if j + 1 < width else sp.Integer(0)
               for j in range(width)]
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


def hurwitz_minors(coeffs=None) -> list[sp.Expr]:
    """Leading principal minors of the Hurwitz matrix of s^5 + k1 s^4 + ... + k5.

    With ``coeffs=None`` they are returned in the symbols k1..k5: A(k) is Hurwitz iff
    every one of them is > 0 (the five Hurwitz conditions).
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
    """P with A^T P + P A = -Q (scipy), symmetrised, and the residual's max-abs norm."""
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    return P, float(np.max(np.abs(A.T @ P + P @ A + Q)))


def lyapunov_exact(A: sp.Matrix, Q: sp.Matrix) -> sp.Matrix | None:
    """P = P^T with A^T P + P A = -Q over the rationals: 15 unknowns, one linear system."""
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
    """Leading principal minors of P (all > 0 iff P > 0)."""
    return [sp.nsimplify(P[:m, :m].det()) for m in range(1, P.shape[0] + 1)]


@dataclass
class Certificate:
    data: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key):
        return self.data[key]


def _pstr(x) -> str:
    return str(sp.nsimplify(x))


def theorem_constants(P: np.ndarray, Q: np.ndarray, c, sigma) -> dict[str, Any]:
    """The terms of C = min{(lambda_min(Q) - 3)/lambda_max(P), 2 c_i, 2 sigma_k - 1 - 2||P||^2}.

    [fix] the paper divides by lambda_min(P); V0 = e^T P e <= lambda_max(P) |e|^2 needs lambda_max.
    """
    lam_q = float(np.min(np.linalg.eigvalsh(Q)))
    ev = np.linalg.eigvalsh(P)
    lam_max = float(ev.max())
    norm_p = float(np.linalg.norm(P, 2))
    terms = {"observer": (lam_q - 3) / lam_max if lam_max > 0 else -np.inf}
    for i, ci in enumerate(c):
        terms[f"2c{i + 1}"] = 2 * ci
    for k, s in zip((2, 4, 5), sigma):
        terms[f"sigma{k}"] = 2 * s - 1 - 2 * norm_p**2
    binding = min(terms, key=terms.get)
    return {"C_terms": terms, "C": float(terms[binding]), "binding": binding, "lambda_min_Q": lam_q}


def optimal_q(P1: np.ndarray, c, sigma) -> tuple[float | None, float]:
    """q maximising C for Q = q I (P scales with q). Returns (q, C) or (None, best C <= 0)."""
    lam1 = float(np.linalg.eigvalsh(P1).max())

    def C_of(q):
        return min((q - 3) / (q * lam1), 2 * min(c), 2 * min(sigma) - 1 - 2 * (q * lam1) ** 2)

    qs = np.concatenate([np.linspace(3, 3 + 1e-9, 1), np.geomspace(3.0001, 1e6, 4000)])
    vals = np.array([C_of(q) for q in qs])
    i = int(np.argmax(vals))
    return (float(qs[i]), float(vals[i])) if vals[i] > 0 else (None, float(vals[i]))


def certificate(s: Settings, q: float | None = None, optimise_q: bool = False) -> Certificate:
    """Hurwitz verdict, P, Sylvester, Theorem 1's C for the settings ``s``."""
    k = observer_gains(s)
    # Poles give exact gains by expansion over the rationals; printed gains are read as exact decimals.
    k_exact = (exact_gains_from_poles(s.observer.poles) if s.observer.poles is not None
               else [rational(v) for v in k])
    coeffs = [1] + list(k_exact)
    rt = routh(coeffs)
    roots = np.roots([1.0, *k])
    margin = float(np.max(roots.real))
    minors = hurwitz_minors(k_exact)
    A = np.array(companion_matrix(k), dtype=float)
    A_exact = sp.Matrix(companion_matrix(k_exact))
    c, sigma = s.controller.c, s.controller.sigma
    q_used = s.stability.q if q is None else q
    msgs = []
    Q0 = np.eye(5) if s.stability.Q is None else np.array(s.stability.Q, float)
    if optimise_q:
        # optimal_q works with lambda_min(Q) = q: normalise Q0 to lambda_min = 1, then undo it
        lam0 = float(np.linalg.eigvalsh(Q0).min())
        P1, _ = lyapunov_numeric(A, Q0 / lam0)
        q_best, C_best = optimal_q(P1, c, sigma)
        if q_best is None:
            msgs.append(f"no Q = q I gives C > 0 (best C = {C_best:.3g}): sigma_k > 1/2 + ||P||^2 and "
                        "lambda_min(Q) > 3 cannot hold together for these gains")
        else:
            q_used = q_best / lam0
    Q0_exact = sp.eye(5) if s.stability.Q is None else sp.Matrix([[rational(v) for v in r] for r in s.stability.Q])
    Q = q_used * Q0
    P, residual = lyapunov_numeric(A, Q)
    P_exact = lyapunov_exact(A_exact, rational(q_used) * Q0_exact)
    syl = sylvester(P_exact) if P_exact is not None else []
    pd_exact = bool(syl) and all(m > 0 for m in syl)
    ev = np.linalg.eigvalsh(P)
    th = theorem_constants(P, Q, c, sigma)
    norm_p = float(np.linalg.norm(P, 2))
    premises = {
        "A Hurwitz": {"holds": rt.hurwitz, "detail": f"{rt.rhp_roots} roots in the right half-plane"},
        "P > 0": {"holds": pd_exact, "detail": "Sylvester's criterion over the rationals"},
        "lambda_min(Q) > 3": {"holds": th["lambda_min_Q"] > 3, "detail": f"lambda_min(Q) = {th['lambda_min_Q']:.6g}"},
    }
    for kk, sg in zip((2, 4, 5), sigma):
        premises[f"sigma{kk} > 1/2 + ||P||^2"] = {"holds": sg > 0.5 + norm_p**2,
                                                 "detail": f"{sg:g} vs {0.5 + norm_p**2:.6g}"}
    if not rt.hurwitz:
        msgs.append(f"A(k) is not Hurwitz: {rt.rhp_roots} roots in the right half-plane"
                    + (" (and roots on the imaginary axis)" if rt.axis_roots else "")
                    + "; P solves the Lyapunov equation but is indefinite" * (not pd_exact))
    if th["C"] <= 0:
        msgs.append(f"C = {th['C']:.6g} <= 0 (binding term: {th['binding']}): Theorem 1 gives no bound")
    data = {
        "observer_gains": list(k),
        "observer_gains_exact": [_pstr(v) for v in k_exact],
        "char_poly_roots": [[float(r.real), float(r.imag)] for r in roots],
        "hurwitz": bool(rt.hurwitz),
        "rhp_roots": int(rt.rhp_roots),
        "imaginary_axis_roots": bool(rt.axis_roots),
        "routh_first_column": [str(v) for v in rt.first_column],
        "hurwitz_minors": [_pstr(m) for m in minors],
        "hurwitz_conditions": [f"{sp.sstr(m)} > 0" for m in hurwitz_minors()],
        "stability_margin": margin,
        "Q": Q.tolist(),
        "q": q_used,
        "P": P.tolist(),
        "P_exact": [[_pstr(v) for v in row] for row in P_exact.tolist()] if P_exact is not None else None,
        "sylvester_minors": [_pstr(m) for m in syl],
        "P_positive_definite": pd_exact,
        "lyapunov_residual": residual,
        "lambda_min_P": float(ev.min()),
        "lambda_max_P": float(ev.max()),
        "norm_P": norm_p,
        "condition_number_P": float(abs(ev).max() / abs(ev).min()) if abs(ev).min() > 0 else float("inf"),
        "C_terms": th["C_terms"],
        "C": th["C"],
        "C_binding": th["binding"],
        "premises": premises,
        "D": None,
        "bound": None,
        "message": "; ".join(msgs) if msgs else "all premises of Theorem 1 hold",
    }
    return Certificate(data)


def dead_zone_residual_bound(s: Settings) -> float:
    """h_bar with u = m v + h, |h| <= h_bar, eq. (17): the dead band's reach max(m_r b_r, m_l |b_l|)."""
    dz = s.dead_zone
    return max(dz.m_r * dz.b_r, dz.m_l * abs(dz.b_l))


def minimax_fit(Phi: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, float]:
    """theta* = argmin_theta max_j |f_j - Phi_j theta| (Chebyshev fit, eq. (15)) by linprog."""
    from scipy.optimize import linprog
    n, m = Phi.shape
    cost = np.r_[np.zeros(m), 1.0]
    A = np.block([[Phi, -np.ones((n, 1))], [-Phi, -np.ones((n, 1))]])
    b = np.r_[f, -f]
    res = linprog(cost, A_ub=A, b_ub=b, bounds=[(None, None)] * m + [(0, None)], method="highs")
    if not res.success:
        raise RuntimeError(f"minimax fit failed: {res.message}")
    return res.x[:m], float(res.x[m])


def approximation_errors(result, max_samples: int = 3000) -> dict[str, Any]:
    """theta_k* and eps_k for k = 2, 4, 5 over the states a simulated trajectory visits.

    The targets are what each fuzzy term stands for in the observer: f2 = s2' - s3,
    f4 = s4' - s5 and f5 = s5' - b_obs u_obs (chain coordinates, exact plant).
    """
    from .closed_loop import SLICES
    from .fuzzy import fuzzy_basis
    from .parameters import parameter_vector
    from .plant import pure_feedback
    s = result.settings
    p = parameter_vector(s)
    idx = np.linspace(0, len(result.t) - 1, min(max_samples, len(result.t))).astype(int)
    X = result.X[idx]
    sig = {k: v[idx] for k, v in result.signals.items()}
    x, xh, filt = X[:, SLICES["x"]], X[:, SLICES["xh"]], X[:, SLICES["filtered"]]
    pf = pure_feedback().map(len(idx))
    f2, f4, f5, g = (np.asarray(v).ravel() for v in pf(x.T, np.repeat(p[:, None], len(idx), 1)))
    f5 = f5 + (g - s.observer.input_gain) * sig["u_obs"]
    y = x[:, 0]
    inputs = {2: np.c_[y, xh[:, 1], filt[:, 0]], 4: np.c_[y, xh[:, 1], xh[:, 2], xh[:, 3], filt[:, 1]],
              5: np.c_[y, xh[:, 1], xh[:, 2], xh[:, 3], xh[:, 4], filt[:, 2]]}
    out = {}
    for kk, target in ((2, f2), (4, f4), (5, f5)):
        z = inputs[kk]
        phi = np.asarray(fuzzy_basis(z.shape[1]).map(len(idx))(z.T, np.repeat(p[:, None], len(idx), 1))).T
        theta, eps = minimax_fit(phi, target)
        out[kk] = {"theta_star": theta.tolist(), "eps": eps}
    return out


def ultimate_bound(cert: Certificate, result) -> dict[str, Any]:
    """D of Theorem 1 from the minimax fit, the bound sqrt(2 D / C) on |z1|, and |z1| observed.

    D = sum_k sigma_k ||theta_k*||^2 + 1/2 sum_k eps_k^2 + 1/2 h_bar^2 + ||P||^2 sum_k eps_k^2,
    k = 2, 4, 5 (eq. (24): eps = (0, eps2, 0, eps4, eps5)).
    """
    s = result.settings
    fits = approximation_errors(result)
    h_bar = dead_zone_residual_bound(s)
    norm_p = cert["norm_P"]
    eps2 = sum(f["eps"] ** 2 for f in fits.values())
    D = (sum(sg * float(np.dot(f["theta_star"], f["theta_star"])) for sg, f in zip(s.controller.sigma, fits.values()))
         + 0.5 * eps2 + 0.5 * h_bar**2 + norm_p**2 * eps2)
    C = cert["C"]
    z1 = np.abs(result.signals["y"] - result.signals["y_r"])
    late = result.t >= result.t[-1] / 2
    observed = float(z1[late].max()) if late.any() else None
    bound = float(np.sqrt(2 * D / C)) if C > 0 else None
    return {"fits": {str(k): v for k, v in fits.items()}, "h_bar": h_bar, "D": float(D), "bound": bound,
            "observed_max_abs_z1_second_half": observed,
            "conservatism": (bound / observed) if bound and observed else None}


def search_feasible(s: Settings, pole_grid=(0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)) -> dict[str, Any]:
    """Search Q = q I and observer poles all at -p for C > 0 at the settings' sigma.

    P scales with q, so for each p the best q is found on a grid; if none gives C > 0 the
    sigma that would is reported: sigma_k > 1/2 + (q ||P(Q = I)||)^2 with q just above 3.
    """
    from .design import gains_from_poles
    rows = []
    for pole in pole_grid:
        k = gains_from_poles([-pole] * 5)
        P1, _ = lyapunov_numeric(np.array(companion_matrix(k), float), np.eye(5))
        q, C = optimal_q(P1, s.controller.c, s.controller.sigma)
        norm1 = float(np.linalg.norm(P1, 2))
        rows.append({"pole": -pole, "norm_P_at_Q_I": norm1, "q": q, "C": C,
                     "sigma_needed": 0.5 + (3.03 * norm1) ** 2})
    feasible = [r for r in rows if r["q"] is not None]
    best = max(feasible, key=lambda r: r["C"]) if feasible else min(rows, key=lambda r: r["sigma_needed"])
    return {"rows": rows, "feasible": bool(feasible), "best": best}
