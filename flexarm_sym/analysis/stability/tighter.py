"""A tighter bound: the exact linear structure of the compensated errors, and its peak-to-peak gains."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.linalg

from ...model.observer import companion_matrix
from ...model.parameters import observer_gains
from ...settings import Settings

if TYPE_CHECKING:
    from ...simulation.simulation import SimulationResult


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
    from ...model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions
    from ...model.parameters import SymbolicParameters
    from ...model.plant import _sym, chain_scaling, n_parameters, pure_feedback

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
    if not 0.0 <= window_start < 1.0:
        raise ValueError(f"window_start = {window_start}: must be in [0, 1)")
    if not result.success:
        return {"bound": None, "reason": f"no bound from a run that did not reach its end ({result.message})"}
    s = result.settings
    A_r, A_w = error_system(s)
    if min(s.controller.c) <= 0:
        return {"bound": None, "reason": "c_i > 0 fails: A_w is not Hurwitz"}
    t = result.t
    t0 = window_start * t[-1]
    win = t >= t0
    dbar, qbar, fbar, mbar = _driving_bars(result, win)
    e1 = np.eye(5)[0]

    def gains(c_out, A, B):
        return _l1_gains(c_out, A, B, horizon_factor, intervals)

    g_r = gains(e1, A_r, np.eye(5))
    g_w = gains(e1, A_w, np.eye(5))
    w_part = float(g_w @ fbar)
    bound = float(g_r @ dbar + g_r[4] * qbar[0] + w_part)
    out = _model_error_bound(s, A_r, mbar, g_r[4] * qbar[0], w_part, gains)
    bound_quadratic = _quadratic_bound(s, dbar, qbar) + w_part
    free = _decaying_part(result, win, A_r, A_w)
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


def _driving_bars(result: SimulationResult, win: np.ndarray) -> tuple[np.ndarray, ...]:
    """dbar, qbar, fbar, mbar: the largest |d_j|, |q|, |f_j|, |m_j| over the window ``win``."""
    n = int(win.sum())
    terms = driving_terms().map(n)(result.t[win][None, :], result.X[win].T, np.repeat(result.p[:, None], n, 1))
    d, q, fw, m = (np.atleast_2d(np.asarray(v)).T for v in terms)
    return tuple(np.abs(v).max(axis=0) for v in (d, q, fw, m))


def _l1_gains(c_out: np.ndarray, A: np.ndarray, B: np.ndarray, horizon_factor: float, intervals: int) -> np.ndarray:
    """Rigorous upper bounds of ||c_out^T e^{A tau} B_j||_1 over tau >= 0, column by column."""
    from ..kernels import l1_norm_upper

    rate = float(-np.max(np.linalg.eigvals(A).real))
    return l1_norm_upper(c_out, A, B, horizon_factor / rate, intervals)


def _model_error_bound(
    s: Settings, A_r: np.ndarray, mbar: np.ndarray, q_part: float, w_part: float, gains: Any
) -> dict[str, Any]:
    """The cascade e -> d -> r1 driven by the model error m (components 2, 4, 5), plus the q and
    w parts; None with a reason when the observer's A is not Hurwitz."""
    k = np.asarray(observer_gains(s), float)
    A = np.array(companion_matrix(k), dtype=float)
    out: dict[str, Any] = {"reason_model_error": None, "bound_from_model_error": None}
    if np.max(np.linalg.eigvals(A).real) < 0:
        De = np.zeros((5, 5))
        De[0, 1] = 1.0
        De[1:, 0] = k[1:]
        big = np.block([[A, np.zeros((5, 5))], [De, A_r]])
        Bm = np.vstack([np.eye(5), np.zeros((5, 5))])[:, [1, 3, 4]]
        g_m = gains(np.r_[np.zeros(5), np.eye(5)[0]], big, Bm)
        out["bound_from_model_error"] = float(g_m @ mbar[[1, 3, 4]] + q_part + w_part)
        out["gains_model_error"] = g_m.tolist()
    else:
        out["reason_model_error"] = "A is not Hurwitz: the observer error is not driven stably by m"
    return out


def _quadratic_bound(s: Settings, dbar: np.ndarray, qbar: np.ndarray) -> float:
    """The bound on |r1| from V = r^T r / 2 with optimised Young weights: V' <= -C V + D,
    C = min 2 (lam_i - beta_i / 2), D = sum delta_i^2 / (2 beta_i); beta_i = 2 lam_i - C is best."""
    from scipy.optimize import minimize_scalar

    lam = np.asarray(s.controller.c, float) + np.asarray(LAW_DAMPING)
    delta = dbar.copy()
    delta[4] += qbar[0]
    res = minimize_scalar(
        lambda C: float(np.sum(delta**2 / (2 * (2 * lam - C)))) / C,
        bounds=(1e-12, 2 * lam.min() * (1 - 1e-9)),
        method="bounded",
    )
    return float(np.sqrt(2 * res.fun))


def _decaying_part(result: SimulationResult, win: np.ndarray, A_r: np.ndarray, A_w: np.ndarray) -> np.ndarray:
    """|e1^T e^{A_r tau} r(t0) + e1^T e^{A_w tau} w(t0)| along the window: the bound's decaying term."""
    from ...model.closed_loop import SLICES

    tau = result.t[win] - result.t[win][0]
    r0, w0 = result.signals["r"][win][0], result.X[win][0, SLICES["w"]]
    return np.abs(_free_response(A_r, r0, tau)[:, 0] + _free_response(A_w, w0, tau)[:, 0])
