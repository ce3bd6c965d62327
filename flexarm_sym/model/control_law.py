"""Virtual controls, adaptation laws and the Nussbaum control, eq. (32)-(56).

Signs restored as in docs/control_law.md sections 8-9. Each r_i coefficient is what the
Young bounds of the paper's step i need: 1/2 for k_i (y - xh1), 1/2 more for the fuzzy
error in steps 2 and 4, 1/2 more for the dead-zone residual h in step 5.
"""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def virtual_laws() -> ca.Function:
    """Eq. (32), (35), (38), (41): ``virtual_laws(z[5], r[5], y_r_dot, F[3], ab_dot[4], p) -> alpha[4]``.

    alpha1 = -c1 z1 + y_r' - r1/2;  alpha2 = -c2 z2 - theta2'phi2 + ab1' - r1 - r2;
    alpha3 = -c3 z3 + ab2' - r2 - r3/2;  alpha4 = -c4 z4 - theta4'phi4 + ab3' - r3 - r4.

    Returns
    -------
    casadi.Function
        ``(z[5], r[5], y_r_dot, F[3], ab_dot[4], p) -> alpha[4]``.
    """
    z, r, yrd, F, abd, p = (
        _sym("z", 5),
        _sym("r", 5),
        _sym("y_r_dot"),
        _sym("F", 3),
        _sym("ab_dot", 4),
        _sym("p", n_parameters()),
    )
    c = SymbolicParameters(p).vector("controller.c")
    alpha = ca.vertcat(
        -c[0] * z[0] + yrd - r[0] / 2,
        -c[1] * z[1] - F[0] + abd[0] - r[0] - r[1],
        -c[2] * z[2] + abd[1] - r[1] - r[2] / 2,
        -c[3] * z[3] - F[1] + abd[2] - r[2] - r[3],
    )
    return ca.Function(
        "virtual_laws", [z, r, yrd, F, abd, p], [alpha], ["z", "r", "y_r_dot", "F", "ab_dot", "p"], ["alpha"]
    )


def adaptation_laws() -> ca.Function:
    """Eq. (36), (42), (52): ``adaptation_laws(r[5], phi2, phi4, phi5, theta2, theta4, theta5, p)``.

    theta_k' = r_k phi_k - sigma_k theta_k for k = 2, 4, 5 (sigma-modification).

    Returns
    -------
    casadi.Function
        ``(r[5], phi2, phi4, phi5, theta2, theta4, theta5, p) -> (dtheta2, dtheta4, dtheta5)``.
    """
    r, p = _sym("r", 5), _sym("p", n_parameters())
    phis = [_sym(f"phi{k}", 5) for k in (2, 4, 5)]
    thetas = [_sym(f"theta{k}", 5) for k in (2, 4, 5)]
    sigma = SymbolicParameters(p).vector("controller.sigma")
    out = [r[k - 1] * phi - s * th for k, phi, th, s in zip((2, 4, 5), phis, thetas, sigma)]
    return ca.Function(
        "adaptation_laws",
        [r, *phis, *thetas, p],
        out,
        ["r", "phi2", "phi4", "phi5", "theta2", "theta4", "theta5", "p"],
        ["dtheta2", "dtheta4", "dtheta5"],
    )


def control() -> ca.Function:
    """Eq. (49)-(50), with the [fix] v = -N(zeta) a (not N'(zeta)).

    ``control(z5, r4, r5, F5, ab4_dot, N, p) -> (a, v_cmd, zeta_dot)`` (N = N(zeta), eq. (51)) with
    a = c5 z5 + theta5'phi5 - ab4' + r4 + 3/2 r5, v_cmd = -N(zeta) a / nominal_b and
    zeta' = gamma e a / (1 + |e a| / s0), s0 = ``controller.nussbaum_rate_scale``, e = r5 (the
    paper) or z5 (``controller.nussbaum_evidence = 'z5'``).
    (nominal_b = gamma = 1 and s0 = inf are the paper's law.) A finite s0 bounds the rate
    at gamma s0, so that the cascade's start-up peaking (|r5 a| ~ 1e6 and more) cannot
    carry zeta through several lobes before the evidence on the control direction is in.

    Returns
    -------
    casadi.Function
        ``(z5, r4, r5, F5, ab4_dot, N, p) -> (a, v_cmd, zeta_dot)``: seven inputs.
    """
    z5, r4, r5, F5, abd4, nussbaum_n, p = (
        _sym("z5"),
        _sym("r4"),
        _sym("r5"),
        _sym("F5"),
        _sym("ab4_dot"),
        _sym("N"),
        _sym("p", n_parameters()),
    )
    P = SymbolicParameters(p)
    c5 = P.vector("controller.c")[4]
    a = c5 * z5 + F5 - abd4 + r4 + 1.5 * r5
    # the paper's evidence on the control direction is r5 a; with evidence = 'z5' it is z5 a,
    # which the limit compensation w5 (r5 = z5 - w5) cannot hide while v is clipped
    evidence = ca.if_else(P["controller.nussbaum_evidence_z"] > 0.5, z5, r5) * a
    rate = P["controller.nussbaum_gain"] * evidence / (1 + ca.fabs(evidence) / P["controller.nussbaum_rate_scale"])
    return ca.Function(
        "control",
        [z5, r4, r5, F5, abd4, nussbaum_n, p],
        [a, -nussbaum_n * a / P["controller.nominal_b"], rate],
        ["z5", "r4", "r5", "F5", "ab4_dot", "N", "p"],
        ["a", "v_cmd", "zeta_dot"],
    )
