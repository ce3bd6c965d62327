"""Identities that pin the observer's and the adaptation laws' signs (issue 13).

* Observer error, eq. (21)-(23): with e = T x - xh (the true plant in the observer's chain
  coordinates), the closed loop must satisfy exactly
      e' = A(k) e + (0, f2 - F2, 0, f4 - F4, f5 + g u - F5 - b d u_obs),
  A(k) the companion matrix of eq. (22), f_k and g of the pure-feedback form (3) of the
  true plant, F_k = theta_k' phi_k, b = observer.input_gain and d the input direction.
* Adaptation, eq. (36), (42), (52): for any theta*, W = 1/2 sum_k |theta* - theta_k|^2 obeys
      W' + sum_k (theta* - theta_k)' (r_k phi_k - sigma_k theta_k) = 0,
  the cancellation the Lyapunov proof needs (-theta~' theta' against r_k theta~' phi_k), with
  phi_k computed here by numpy from the rule centres, not by fuzzy.py.
Each sign of the observer and of the adaptation laws, flipped, breaks its identity.
"""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions
from flexarm_sym.model.observer import companion_matrix
from flexarm_sym.model.parameters import SymbolicParameters
from flexarm_sym.model.plant import chain_scaling, pure_feedback

CASES = [
    ("paper", {}),
    ("designed", {}),
    ("designed", {"arm.input_gain_sign": -1.0}),
    ("consistent", {"observer.input": "v"}),
]


def _symbols():
    return ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", len(fa.parameter_names()))


def observer_residual() -> ca.Function:
    f = build_functions(False)
    t, X, p = _symbols()
    dX = f["closed_loop"](t, X, p)
    sig = dict(zip(SIGNAL_NAMES, f["signals"](t, X, p)))
    P = SymbolicParameters(p)
    T = chain_scaling()(p)
    x, xh = X[SLICES["x"]], X[SLICES["xh"]]
    e = T * x - xh
    de = T * dX[SLICES["x"]] - dX[SLICES["xh"]]
    A = ca.SX(ca.DM.zeros(5, 5))
    k = P.vector("observer.k")
    for i, row in enumerate(companion_matrix(k)):
        for j, v in enumerate(row):
            A[i, j] = v
    f2, f4, f5, g = pure_feedback()(x, p)
    F = sig["F"]
    # u_obs is the observer's input with its direction d already applied (signals)
    forcing = ca.vertcat(0, f2 - F[0], 0, f4 - F[1], f5 + g * sig["u"] - F[2] - P["observer.input_gain"] * sig["u_obs"])
    expected = ca.mtimes(A, e) + forcing
    scale = ca.fabs(de) + ca.fabs(ca.mtimes(A, e)) + ca.fabs(forcing)
    return ca.Function("observer_residual", [t, X, p], [de - expected, scale])


def _softmax_phi(z: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:
    s = -0.5 * (((z[:, None, :] - centres[None, :, None]) / width) ** 2).sum(axis=2)  # (n, rules)
    s -= s.max(axis=1, keepdims=True)
    e = np.exp(s)
    return e / e.sum(axis=1, keepdims=True)


def adaptation_residual(X: np.ndarray, t: np.ndarray, s: fa.Settings, theta_star: np.ndarray) -> np.ndarray:
    f = build_functions(False)
    p = fa.parameter_vector(s)
    n = X.shape[1]
    tt, XX, pp = _symbols()
    dX = f["closed_loop"](tt, XX, pp)
    ts = ca.SX.sym("ts", 15)
    W = 0.5 * ca.sumsqr(ts - XX[SLICES["theta2"].start : SLICES["kappa"].start])
    Wdot = ca.Function("Wdot", [tt, XX, pp, ts], [ca.jtimes(W, XX, dX)]).map(n)
    lhs = np.asarray(Wdot(t[None, :], X, np.repeat(p[:, None], n, 1), np.repeat(theta_star[:, None], n, 1))).ravel()
    sig = fa.build_model(s).evaluate_signals(t, X.T)
    r = sig["r"]
    Xt = X.T
    y, xh, filt = Xt[:, 0], Xt[:, SLICES["xh"]], Xt[:, SLICES["filtered"]]
    c, w = np.asarray(s.fuzzy.centres), s.fuzzy.width
    phis = {
        2: _softmax_phi(np.c_[y, xh[:, 1], filt[:, 0]], c, w),
        4: _softmax_phi(np.c_[y, xh[:, 1], xh[:, 2], xh[:, 3], filt[:, 1]], c, w),
        5: _softmax_phi(np.c_[y, xh[:, 1:5], filt[:, 2]], c, w),
    }
    total = np.zeros(n)
    scale = np.abs(lhs)
    for j, (kk, sigma) in enumerate(zip((2, 4, 5), s.controller.sigma)):
        theta = Xt[:, SLICES[f"theta{kk}"]]
        tilde = theta_star[5 * j : 5 * j + 5][None, :] - theta
        term = (tilde * (r[:, kk - 1 : kk] * phis[kk] - sigma * theta)).sum(axis=1)
        total += term
        scale = scale + np.abs(term)
    return (lhs + total) / scale


def _states(rng, n):
    X = rng.normal(size=(N_STATES, n))
    X[SLICES["zeta"].start] = rng.uniform(-2, 2, n)
    return X, rng.uniform(0, 20, n)


@pytest.mark.parametrize("name,overrides", CASES)
def test_observer_error_identity(name, overrides, rng):
    s = fa.preset(name).replace(overrides)
    p = fa.parameter_vector(s)
    X, t = _states(rng, 500)
    out, scale = (np.asarray(a) for a in observer_residual().map(500)(t[None, :], X, np.repeat(p[:, None], 500, 1)))
    # terms are O(1..1e6); 1e-11 relative is rounding in double
    assert np.all(np.abs(out) <= 1e-11 * scale + 1e-300), np.max(np.abs(out) / scale)


@pytest.mark.parametrize("name,overrides", CASES)
def test_adaptation_identity(name, overrides, rng):
    s = fa.preset(name).replace(overrides)
    X, t = _states(rng, 300)
    res = adaptation_residual(X, t, s, rng.normal(size=15))
    assert np.all(np.abs(res) <= 1e-12), np.max(np.abs(res))


def _mutated_observer(term: str, index: int):
    """observer() with one term's sign flipped: 'gain' (k_i e1), 'fuzzy' (F) or 'input' (b u_obs)."""
    from flexarm_sym.model.observer import observer

    original = observer()

    def build():
        xh, y, F, u_obs, p = (
            ca.SX.sym("xh", 5),
            ca.SX.sym("y"),
            ca.SX.sym("F", 3),
            ca.SX.sym("u_obs"),
            ca.SX.sym("p", len(fa.parameter_names())),
        )
        d = original(xh, y, F, u_obs, p)
        P = SymbolicParameters(p)
        e1 = y - xh[0]
        flip = [0] * 5
        if term == "gain":
            flip[index] = -2 * P.vector("observer.k")[index] * e1
        elif term == "fuzzy":
            flip[[1, 3, 4][index]] = -2 * F[index]
        else:
            flip[4] = -2 * P["observer.input_gain"] * u_obs
        return ca.Function("observer", [xh, y, F, u_obs, p], [d + ca.vertcat(*flip)])

    return build


def _mutated_adaptation(which: int, term: str):
    from flexarm_sym.model.control_law import adaptation_laws

    original = adaptation_laws()

    def build():
        r, p = ca.SX.sym("r", 5), ca.SX.sym("p", len(fa.parameter_names()))
        phis = [ca.SX.sym(f"phi{k}", 5) for k in (2, 4, 5)]
        thetas = [ca.SX.sym(f"theta{k}", 5) for k in (2, 4, 5)]
        out = list(original(r, *phis, *thetas, p))
        k = (2, 4, 5)[which]
        sigma = SymbolicParameters(p).vector("controller.sigma")[which]
        out[which] = out[which] + (-2 * r[k - 1] * phis[which] if term == "r phi" else 2 * sigma * thetas[which])
        return ca.Function("adaptation_laws", [r, *phis, *thetas, p], out)

    return build


@pytest.mark.parametrize(
    "term,index", [("gain", i) for i in range(5)] + [("fuzzy", i) for i in range(3)] + [("input", 0)]
)
def test_observer_identity_catches_each_flipped_sign(term, index, rng, monkeypatch):
    import flexarm_sym.model.closed_loop as cl

    monkeypatch.setattr(cl, "observer", _mutated_observer(term, index))
    cl.build_functions.cache_clear()
    try:
        s = fa.designed_settings()
        p = fa.parameter_vector(s)
        X, t = _states(rng, 200)
        X[SLICES["theta2"].start : SLICES["kappa"].start] = rng.normal(size=(15, 200))  # F != 0
        out, scale = (np.asarray(a) for a in observer_residual().map(200)(t[None, :], X, np.repeat(p[:, None], 200, 1)))
        broken = np.any(np.abs(out) > 1e-11 * scale + 1e-300, axis=0)
        assert broken.mean() > 0.95
    finally:
        monkeypatch.undo()
        cl.build_functions.cache_clear()


@pytest.mark.parametrize("which,term", [(w, t) for w in range(3) for t in ("r phi", "sigma")])
def test_adaptation_identity_catches_each_flipped_sign(which, term, rng, monkeypatch):
    import flexarm_sym.model.closed_loop as cl

    monkeypatch.setattr(cl, "adaptation_laws", _mutated_adaptation(which, term))
    cl.build_functions.cache_clear()
    try:
        s = fa.designed_settings()
        X, t = _states(rng, 200)
        res = adaptation_residual(X, t, s, rng.normal(size=15))
        assert np.mean(np.abs(res) > 1e-12) > 0.95
    finally:
        monkeypatch.undo()
        cl.build_functions.cache_clear()
