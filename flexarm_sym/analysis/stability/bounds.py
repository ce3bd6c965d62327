"""Theorem 1's a-posteriori bound: the minimax fits theta_k*, eps_k along a run, D and sqrt(2 D / C)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ...settings import Settings
from .theorem import Certificate

if TYPE_CHECKING:
    from ...simulation.simulation import SimulationResult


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
    from ...model.closed_loop import SLICES
    from ...model.fuzzy import fuzzy_basis
    from ...model.parameters import parameter_vector
    from ...model.plant import pure_feedback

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
