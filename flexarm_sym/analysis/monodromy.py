"""A local certificate for a sampled loop: its transition matrix over one period of the reference.

Theorem 1 covers the paper's continuous loop; a sampled controller on the flatness law
breaks its premises (``flexarm stability`` names them). What can still be shown is local:
linearise the sampled loop X_{k+1} = Phi(X_k, t_k) (:func:`flexarm_sym.model.sampled.sampled_period`)
along its own run and multiply the Jacobians over one period of the reference,

    M = J_{k0+K-1} ... J_{k0+1} J_{k0},   J_k = dX_{k+1}/dX_k at (X_k, t_k),   K = round(2 pi / (omega Ts)).

Once the run has settled onto the periodic response (t0 after the join), M is the loop's
monodromy matrix (to the fraction of a sample by which K Ts misses the period), and its
spectral radius rho says whether that response is locally exponentially stable: rho < 1,
small deviations shrink by rho every period (Floquet). States the law holds constant
(command filters, compensation and Nussbaum state under the flatness law, an identifier that
is off) have identity rows in every J_k and a multiplier of exactly 1 that says nothing; they
are found from the Jacobians and left out.

The certificate is of the loop with an exact sensor: an encoder's rounding has derivative 0
(it would cut the feedback out of J_k), and noise makes the run aperiodic, so both are set to
0 for it. It is local (a neighbourhood of the run, not a basin) and numerical (the Jacobians
are CasADi's AD of the same Functions the simulation runs; the product is in double).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ..errors import SettingsError
from ..model.closed_loop import state_names
from ..model.model import build_model
from ..model.sampled import sampled_period
from ..settings import Settings
from ..simulation.sampled import march, plant_substeps


def _exact_sensor(settings: Settings) -> Settings:
    return settings.replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0})


def period_jacobians(settings: Settings, k0: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """J_k = dX_{k+1}/dX_k for k = k0 .. k0 + n - 1 along the run of ``settings`` (exact sensor).

    Parameters
    ----------
    settings : Settings
        Settings with ``controller.sample_period > 0``.
    k0 : int
        The first sample.
    n : int
        How many.

    Returns
    -------
    J : numpy.ndarray
        Shape (n, N, N), N the number of closed-loop states.
    X : numpy.ndarray
        The run's states X_{k0} .. X_{k0+n}, shape (n + 1, N).

    Raises
    ------
    SettingsError
        If the controller is not sampled, or the run stops before sample k0 + n.
    """
    ts = settings.controller.sample_period
    if ts <= 0:
        raise SettingsError("controller.sample_period = 0: the monodromy is of a sampled loop; set it > 0")
    s = _exact_sensor(settings)
    model = build_model(s)
    _, X, _, _, _ = march(model, s, (k0 + n) * ts, None, s.simulation.rhs)
    if len(X) < k0 + n + 1 or not np.isfinite(X[: k0 + n + 1]).all():
        raise SettingsError(
            f"the sampled run stops before t = {(k0 + n) * ts:g} s: there is no periodic response to certify"
        )
    period = sampled_period(plant_substeps(s), s.controller.law)
    Xs, t, noise, p, tsym = (ca.SX.sym(k, period.size1_in(i)) for i, k in enumerate(("X", "t", "noise", "p", "Ts")))
    jac = ca.Function("period_jacobian", [Xs, t, noise, p, tsym], [ca.jacobian(period(Xs, t, noise, p, tsym)[0], Xs)])
    tk = np.arange(k0, k0 + n) * ts
    J = jac.map(n)(X[k0 : k0 + n].T, tk, np.zeros(n), model.p, ts)
    N = X.shape[1]
    return np.asarray(J).reshape(N, n, N).transpose(1, 0, 2), X[k0 : k0 + n + 1]


def monodromy(settings: Settings, t0: float = 15.0) -> dict[str, Any]:
    """The sampled loop's transition matrix over one reference period from t0, and its spectral radius.

    Parameters
    ----------
    settings : Settings
        Settings with ``controller.sample_period > 0`` (sensor noise and rounding are set to 0).
    t0 : float
        Where the period starts [s] (after the join, so that the run is periodic).

    Returns
    -------
    dict
        ``spectral_radius`` (of the states that move), ``multipliers`` (the six largest in
        magnitude, as [re, im]), ``rate_per_s`` (log rho / period: < 0 is contraction),
        ``held_states`` (left out: identity rows throughout), ``t0``, ``samples`` (K),
        ``period_s`` (K Ts) and ``reference_period_s`` (2 pi / omega).

    Raises
    ------
    SettingsError
        If the controller is not sampled, or the run stops before t0 + one period.
    """
    ts = settings.controller.sample_period
    omega = settings.reference.frequency
    k0 = int(round(t0 / ts)) if ts > 0 else 0
    n = int(round(2 * math.pi / omega / ts)) if ts > 0 else 0
    J, _ = period_jacobians(settings, k0, n)
    N = J.shape[1]
    identity = np.eye(N)
    held = [i for i in range(N) if np.array_equal(J[:, i, :], np.broadcast_to(identity[i], (n, N)))]
    active = [i for i in range(N) if i not in held]
    M = np.eye(len(active))
    for Jk in J:
        M = Jk[np.ix_(active, active)] @ M
    lam = np.linalg.eigvals(M)
    order = np.argsort(-np.abs(lam))
    rho = float(np.abs(lam[order[0]]))
    names = state_names()
    return {
        "spectral_radius": rho,
        "multipliers": [[float(lam[i].real), float(lam[i].imag)] for i in order[:6]],
        "rate_per_s": math.log(rho) / (n * ts) if rho > 0 else -math.inf,
        "held_states": [names[i] for i in held],
        "t0": k0 * ts,
        "samples": n,
        "period_s": n * ts,
        "reference_period_s": 2 * math.pi / omega,
    }
