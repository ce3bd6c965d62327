"""The restored signs, checked by the Lyapunov identity of the true-model mode.

With the observer replaced by the plant state, each fuzzy term by the true f_k of (3)
and no dead zone, the law makes V = 1/2 sum r_i^2 satisfy identically

    V' + (c1 + 1/2) r1^2 + (c2 + 1) r2^2 + (c3 + 1/2) r3^2 + (c4 + 1) r4^2
       + (c5 + 3/2) r5^2 - (1 - (g / nominal_b) N(zeta)) r5 a = 0,

where g = sign T5 / L is the plant's input gain in chain coordinates (1/L in the
paper's coordinates: it enters where m does in docs/control_law.md section 9) and
r5 a = zeta' / gamma. Any sign or index error in alpha_1..4, a, w or the filters
breaks it by O(1).
"""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions
from flexarm_sym.model.parameters import SymbolicParameters
from flexarm_sym.model.plant import chain_scaling

EXTRA = np.array([0.5, 1.0, 0.5, 1.0, 1.5])


def identity_residual():
    f = build_functions(true_model=True)
    t, X, p = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", len(fa.parameter_names()))
    dX = f["closed_loop"](t, X, p)
    sig = dict(zip(SIGNAL_NAMES, f["signals"](t, X, p)))
    r = sig["r"]
    V = 0.5 * ca.sumsqr(r)
    Vdot = ca.jtimes(V, X, dX) + ca.jacobian(V, t)
    P = SymbolicParameters(p)
    c = ca.vertcat(*P.vector("controller.c"))
    g = P["arm.input_gain_sign"] * chain_scaling()(p)[4] / P["arm.L"]
    nussbaum_term = (1 - g * sig["N"] / P["controller.nominal_b"]) * r[4] * sig["a"]
    damping = ca.dot(c + EXTRA, r**2)
    scale = ca.fabs(Vdot) + damping + ca.fabs(nussbaum_term)
    return ca.Function("residual", [t, X, p], [Vdot + damping - nussbaum_term, scale])


@pytest.mark.parametrize(
    "name,overrides",
    [
        ("paper", {}),
        ("paper", {"arm.input_gain_sign": -1.0, "controller.nussbaum_gain": 0.3}),
        ("designed", {}),
        ("consistent", {"controller.c": [5, 5, 5, 5, 5]}),
    ],
)
def test_lyapunov_identity_at_random_states(name, overrides, rng):
    s = fa.preset(name).replace(overrides)
    p = fa.parameter_vector(s)
    res = identity_residual()
    n = 1000
    X = rng.normal(size=(N_STATES, n))
    X[SLICES["zeta"].start] = rng.uniform(-2, 2, n)  # zeta: keep exp(zeta^2) in a sane range
    t = rng.uniform(0, 20, n)
    out, scale = (np.asarray(a).ravel() for a in res.map(n)(t[None, :], X, np.repeat(p[:, None], n, 1)))
    # Terms are O(1e2..1e6); 1e-9 relative leaves room for cancellation in double.
    assert np.all(np.abs(out) <= 1e-9 * scale), np.max(np.abs(out) / scale)


@pytest.mark.parametrize("stage", [0, 1, 2, 3])
def test_identity_detects_a_sign_error(stage, rng, monkeypatch):
    """The check can fail: flip the sign of the -r_i coupling term in alpha_i and it breaks."""
    import flexarm_sym.model.closed_loop as cl

    original = cl.virtual_laws()

    def mutated():
        z, r, yrd, F, abd, p = (
            ca.SX.sym("z", 5),
            ca.SX.sym("r", 5),
            ca.SX.sym("yrd"),
            ca.SX.sym("F", 3),
            ca.SX.sym("abd", 4),
            ca.SX.sym("p", len(fa.parameter_names())),
        )
        alpha = original(z, r, yrd, F, abd, p)
        coupling = r[stage - 1] if stage > 0 else r[0] / 2
        bump = ca.vertcat(*[2 * coupling if i == stage else 0 for i in range(4)])
        return ca.Function("virtual_laws", [z, r, yrd, F, abd, p], [alpha + bump])

    monkeypatch.setattr(cl, "virtual_laws", mutated)
    cl.build_functions.cache_clear()
    try:
        res = identity_residual()
        p = fa.parameter_vector(fa.paper_settings())
        n = 200
        X = rng.normal(size=(N_STATES, n))
        X[SLICES["zeta"].start] = rng.uniform(-1, 1, n)
        out, scale = (np.asarray(a).ravel() for a in res.map(n)(np.ones((1, n)), X, np.repeat(p[:, None], n, 1)))
        # the same tolerance that the correct law meets is broken at (nearly) every point
        assert np.mean(np.abs(out) > 1e-9 * scale) > 0.95
    finally:
        monkeypatch.undo()
        cl.build_functions.cache_clear()
