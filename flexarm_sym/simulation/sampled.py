"""The sampled controller in the loop: the simulation of what a target runs.

With ``controller.sample_period`` = Ts > 0, :func:`flexarm_sym.simulation.simulation.simulate`
hands the run to :func:`simulate_sampled`: at t_k = k Ts the sensor reads x1 (offset, the
sample's noise, encoder counts: :func:`flexarm_sym.model.sampled.sensor`), the controller
computes v_k and its next state (:func:`flexarm_sym.model.sampled.controller_step`, the
Function ``flexarm_ctrl_step`` runs in C), and the true arm moves under v_k held for Ts
(RK4 substeps of at most ``simulation.fixed_step``). The controller starts from what it
measures: xc(0) = ``controller_initial_state(y_0)``, as ``flexarm_ctrl_init`` does.

The noise is one value per sample, ``numpy.random.default_rng(sensor.noise_seed).normal(0,
noise_std, K)`` for the K samples of the run (:func:`measurement_noise`); the C
software-in-the-loop run reads the same sequence, so the two agree to rounding.

The run is marched in chunks of :data:`CHUNK` periods, each one ``mapaccum`` call, and
stopped at the first sample out of the limits (``simulation.*_limit``: checked at the
samples, where v is the held value itself) or non-finite.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ..model.closed_loop import SLICES, controller_functions
from ..model.model import Model
from ..model.sampled import sampled_period, sensor
from ..settings import Settings
from .compiled import compile_functions

CHUNK = 1000  # sample periods per mapaccum call: amortises the call, and a divergence stops within one chunk


def measurement_noise(settings: Settings, n: int, seed: int | None = None) -> np.ndarray:
    """The sensor noise of the n samples of a sampled run (or of a probe) [rad].

    Parameters
    ----------
    settings : Settings
        ``sensor.noise_std`` and ``sensor.noise_seed``.
    n : int
        Samples.
    seed : int, optional
        The seed in place of ``sensor.noise_seed`` (a probe's, ``probe.noise_seed``).

    Returns
    -------
    numpy.ndarray
        ``default_rng(seed).normal(0, noise_std, n)``, or zeros without noise.
    """
    sensor = settings.sensor
    if sensor.noise_std == 0:
        return np.zeros(n)
    return np.random.default_rng(sensor.noise_seed if seed is None else seed).normal(0.0, sensor.noise_std, size=n)


def plant_substeps(settings: Settings) -> int:
    """RK4 substeps of the plant per sample period: ceil(Ts / simulation.fixed_step).

    Parameters
    ----------
    settings : Settings
        ``controller.sample_period`` and ``simulation.fixed_step``.

    Returns
    -------
    int
        At least 1.
    """
    ts = settings.controller.sample_period
    return max(1, math.ceil(ts / settings.simulation.fixed_step - 1e-9))


_CHUNKS: dict[tuple[int, int, str, str], tuple[ca.Function, str]] = {}


def _chunk(substeps: int, n: int, rhs: str, law: str) -> tuple[ca.Function, str]:
    """n periods in one call, compiled when ``rhs = 'compiled'`` and a compiler is found."""
    key = (substeps, n, rhs, law)
    if key not in _CHUNKS:
        period, used = sampled_period(substeps, law), "vm"
        if rhs == "compiled":
            lib = compile_functions(f"flexarm_sampled_{substeps}_{law}", [period], load=[period.name()])
            if lib is not None:
                period, used = lib[0], "compiled"
        _CHUNKS[key] = (period.mapaccum(f"sampled_{substeps}_{n}", n, [0], [0]), used)
    return _CHUNKS[key]


def initial_controller_state(model: Model, y0: float) -> np.ndarray:
    """xc(0), the controller's 49 states, from the measured y(0) (Lemma 2's start).

    Parameters
    ----------
    model : Model
        The model (its p).
    y0 : float
        The first measurement [rad].

    Returns
    -------
    numpy.ndarray
        Shape (49,).
    """
    law = model.settings.controller.law
    return np.asarray(controller_functions(law)["controller_initial_state"](y0, model.p)).ravel()


def march(
    model: Model, settings: Settings, t_final: float, X0: np.ndarray | None, rhs: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """March the sampled loop from t = 0 over the K = t_final / Ts samples.

    Parameters
    ----------
    model : Model
        The model.
    settings : Settings
        The settings (validated: t_final and dt_out are multiples of Ts).
    t_final : float
        Horizon [s].
    X0 : numpy.ndarray or None
        The closed-loop state at t = 0; None: the plant's ``initial.x`` and the controller's
        start from its first measurement y_0.
    rhs : str
        ``simulation.rhs``.

    Returns
    -------
    t : numpy.ndarray
        The sample times k Ts, k = 0..K (or up to the stop).
    X : numpy.ndarray
        The state at those times, shape (len(t), 54).
    y : numpy.ndarray
        The measurement y_k taken at t_k (NaN at t_K, where no sample is taken).
    v : numpy.ndarray
        The voltage v_k held over [t_k, t_k + Ts) (NaN at t_K).
    info : dict
        ``substeps``, ``rhs`` used, ``noise`` (the sequence).
    """
    ts = settings.controller.sample_period
    k_total = int(round(t_final / ts))
    noise = measurement_noise(settings, k_total)
    substeps = plant_substeps(settings)
    p = model.p
    if X0 is None:
        x0 = np.asarray(settings.initial.x, dtype=float)
        y0 = float(np.asarray(sampled_sensor(model, x0[0], noise[0])))
        X0 = np.concatenate([x0, initial_controller_state(model, y0)])
    Xs, ys, vs = [X0[None, :]], [], []
    used = "vm"
    X = X0
    for start in range(0, k_total, CHUNK):
        n = min(CHUNK, k_total - start)
        fn, used = _chunk(substeps, n, rhs, settings.controller.law)
        tk = np.arange(start, start + n) * ts
        with np.errstate(all="ignore"):
            Xn, y, v = fn(X, tk, noise[start : start + n], p, ts)
        Xn = np.asarray(Xn).T
        Xs.append(Xn)
        ys.append(np.asarray(y).ravel())
        vs.append(np.asarray(v).ravel())
        X = Xn[-1]
        if not np.isfinite(Xn).all() or _out_of_limits(settings, Xn).any():
            break
    Xall = np.concatenate(Xs)
    t = np.arange(len(Xall)) * ts
    y_all = np.concatenate(ys + [[np.nan]])
    v_all = np.concatenate(vs + [[np.nan]])
    return t, Xall, y_all, v_all, {"substeps": substeps, "rhs": used, "noise": noise}


def sampled_sensor(model: Model, x1: float, noise: float) -> float:
    """The measurement of x1 with one noise value (:func:`flexarm_sym.model.sampled.sensor`).

    Parameters
    ----------
    model : Model
        The model (its p).
    x1 : float
        The link angle [rad].
    noise : float
        The sample's noise [rad].

    Returns
    -------
    float
        y [rad].
    """
    return float(sensor()(x1, noise, model.p))


def _out_of_limits(settings: Settings, X: np.ndarray) -> np.ndarray:
    sim = settings.simulation
    with np.errstate(invalid="ignore"):
        return (
            (np.abs(X[:, SLICES["zeta"].start]) > sim.zeta_limit)
            | (np.abs(X[:, SLICES["x"].start + 4]) > sim.current_limit)
            | (np.abs(X).max(axis=1) > sim.state_limit)
        )


__all__ = ["CHUNK", "march", "measurement_noise", "plant_substeps", "initial_controller_state"]
