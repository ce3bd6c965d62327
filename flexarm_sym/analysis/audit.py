"""``flexarm audit``: each computable claim of the paper, what it says, what we compute, a verdict."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ..design import premise_inductance, unit_chain_input_gain
from ..outputs import Record
from ..settings import Settings, paper_settings
from .stability import certificate

Verdict = Literal["holds", "fails", "fixed", "missing"]


@dataclass(frozen=True)
class AuditRow(Record):
    """One computable claim of the paper: what it says, what we compute, and the verdict."""

    claim: str
    paper: str  # what the paper says
    computed: str  # what flexarm_sym computes
    verdict: Verdict  # holds / fails / fixed (a typo or error we correct) / missing (a value never given)


def audit(s: Settings | None = None, simulate_paper: bool = True) -> list[AuditRow]:
    """Each computable claim of the paper, what it says, what we compute, and a verdict.

    Parameters
    ----------
    s : Settings, optional
        The settings audited (default the paper's).
    simulate_paper : bool
        Also simulate 0.05 s of the loop and report whether it tracks.

    Returns
    -------
    list of AuditRow
        Rows with claim, paper, computed, verdict (holds / fails / fixed / missing).
    """
    s = s or paper_settings()
    cert = certificate(s)
    a = s.arm
    rows: list[AuditRow] = []

    def row(claim: str, paper: str, computed: str, verdict: Verdict) -> None:
        rows.append(AuditRow(claim=claim, paper=paper, computed=computed, verdict=verdict))

    roots = ", ".join(f"{r[0]:.4g}{r[1]:+.4g}j" for r in cert.char_poly_roots)
    row(
        "observer gains are Hurwitz (Section 3)",
        f"k = {tuple(cert.observer_gains)} chosen so that p(s) is Hurwitz",
        f"Routh first column {cert.routh_first_column}: {cert.rhp_roots} roots in the right half-plane; roots {roots}",
        "holds" if cert.hurwitz else "fails",
    )
    row(
        "P = P^T > 0 with A^T P + P A = -Q exists (eq. 23)",
        "P > 0 exists for the chosen k",
        f"P solves the equation (residual {cert.lyapunov_residual:.1e}); Sylvester minors "
        f"{'all > 0' if cert.P_positive_definite else 'not all > 0: P is indefinite'}",
        "holds" if cert.P_positive_definite else "fails",
    )
    lhs, rhs = a.Kt * a.K, a.J1 * a.J2 * a.N * a.L
    row(
        "Kt K = J1 J2 N L (premise of eq. 2)",
        "assumed",
        f"Kt K = {lhs:g}, J1 J2 N L = {rhs:g} under Table 1 (b = {unit_chain_input_gain(a):.3g}; "
        f"the premise needs L = {premise_inductance(a):g} H)",
        "holds" if abs(lhs - rhs) <= 1e-12 * rhs else "fails",
    )
    row(
        "z5 = xh4 - ab4 (eq. 25)",
        "z5 = xh4 - ab4",
        "z5 = xh5 - ab4: the printed index is a typo (V5 needs z5' to contain u)",
        "fixed",
    )
    row(
        "v = N'(zeta)(...) (eq. 49)",
        "v = N-dot(zeta) (...)",
        "v = -N(zeta) a: Lemma 1 needs (1 - m N(zeta)) zeta' in r5 r5' "
        "(checked identically in tests/test_true_model.py)",
        "fixed",
    )
    row(
        "C divides by lambda_min(P) (eq. 62)",
        "(lambda_min(Q) - 3) / lambda_min(P)",
        "(lambda_min(Q) - 3) / lambda_max(P): V0 = e^T P e <= lambda_max(P) |e|^2",
        "fixed",
    )
    broken = cert.failing_premises
    # C is computed only when every premise holds: otherwise there is no number to print
    computed = (
        f"C = {cert.C:.4g} (binding {cert.C_binding}); every premise holds"
        if not broken
        else f"no C: failing premises {', '.join(broken)}"
    )
    row(
        "premises of Theorem 1 at the paper's values",
        "C > 0 by choosing the design parameters",
        computed,
        "fails" if broken else "holds",
    )
    row(
        "values the paper never gives",
        "-",
        f"d = {a.d} m, dead zone m_r = m_l = {s.dead_zone.m_r}, b_r = {s.dead_zone.b_r}, b_l = {s.dead_zone.b_l}; "
        f"Q = {s.stability.q} I; filters tau = {s.filter.tau} s; horizon {s.simulation.t_final} s; "
        f"xh(0) = {s.initial.xhat}",
        "missing",
    )
    if simulate_paper:
        from ..simulation.simulation import simulate

        r = simulate(s, t_final=min(s.simulation.t_final, 0.05))
        row(
            "the paper's simulation settings track (Figures 4-12)",
            "y tracks y_r; the observer estimates the state",
            r.message,
            "holds" if r.success else "fails",
        )
    return rows


def format_table(rows: list[AuditRow]) -> str:
    """A short plain-text table: verdict, claim, what was computed.

    Parameters
    ----------
    rows : list of AuditRow
        :func:`audit`'s rows.

    Returns
    -------
    str
        The table, three lines a row.
    """
    lines = []
    for r in rows:
        lines.append(f"[{r.verdict:>7}] {r.claim}\n          paper: {r.paper}\n          computed: {r.computed}")
    return "\n".join(lines)
