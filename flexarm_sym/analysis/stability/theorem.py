"""The Theorem 1 certificate: its premises, decided exactly, and its constants C and D.

Theorem 1's C, D and the bound are numbers only when every premise they rest on holds
(:data:`PREMISE_NAMES`); otherwise the certificate names the premises that fail and
gives None in their place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np
import sympy as sp

from ...model.observer import companion_matrix
from ...model.parameters import observer_gains
from ...outputs import Record
from ...settings import Settings
from .algebra import (
    RouthResult,
    exact_gains_from_poles,
    exact_str,
    hurwitz_minors,
    lyapunov_exact,
    lyapunov_numeric,
    positive_definite,
    rational,
    routh,
    sylvester,
)

if TYPE_CHECKING:
    pass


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
        from ...errors import SettingsError

        raise SettingsError(
            f"observer gains k = {tuple(k)}: A^T P + P A = -Q has no P representable in double "
            "for these gains (it overflows); give smaller gains or observer.poles"
        )
    # backward error of the solve: 1e-19 for the presets' gains up to q = 1e200, 1 once q P overflows;
    # and Theorem 1's premises square ||P|| (sigma > 1/2 + ||P||^2), which overflows from ||P|| ~ 1e154
    norm_p = np.linalg.norm(P, 2)
    scale = 2 * np.linalg.norm(A, 2) * norm_p + np.linalg.norm(Q, 2)
    if not (residual <= 1e-8 * scale and norm_p < 1e154):  # 1e154**2 is near the largest double
        from ...errors import SettingsError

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
