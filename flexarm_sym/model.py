"""``build_model(settings)``: the symbolic closed loop with the numbers of one setting."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions, state_names
from .parameters import parameter_names, parameter_vector
from .errors import SettingsError
from .settings import Settings, validate


_SIGNAL_BLOCK = 2000
# Lemma 2's start is a fixed point reached by a few passes; a start further from it than
# this (relative) is not the start the setting asks for. Measured: 0 for 'none' and 'rate'
# (one pass settles them), 8.6e-7 for 'rate_acceleration' on the designed preset
# (omega_n = 60), 2.5e-4 at omega_n = 10, 4.8 at omega_n = 2 (ab' and alpha' 140 apart).
INITIAL_RESIDUAL_TOL = 1e-3


@lru_cache(maxsize=64)
def _signal_map(signals: ca.Function, n: int) -> ca.Function:
    return signals.map(n)


@dataclass(frozen=True)
class Model:
    """The closed-loop Functions (shared by every setting) and this setting's p and X(0)."""

    settings: Settings
    closed_loop: ca.Function      # (t[1], X[42], p[n_p]) -> dX[42]
    signals: ca.Function          # (t, X, p) -> named signals (SIGNAL_NAMES)
    alpha_dot: ca.Function        # (t, X, p) -> (alpha[4], alpha_dot[4], alpha_ddot[4])
    initial_state_function: ca.Function  # (p) -> X0[42]
    monitor: ca.Function          # (t, X, p) -> v_cmd, for the divergence limits
    p: np.ndarray
    p_names: list[str]
    state_names: list[str]
    initial_state: np.ndarray
    slices: dict[str, slice]
    signal_names: list[str]
    true_model: bool = False

    @property
    def n_states(self) -> int:
        return N_STATES

    def evaluate_signals(self, t: np.ndarray, X: np.ndarray) -> dict[str, np.ndarray]:
        """Signals along a trajectory: arrays of shape (n,) or (n, k)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.atleast_2d(np.asarray(X, dtype=float))
        parts: list[list[np.ndarray]] = [[] for _ in self.signal_names]
        # one map of _SIGNAL_BLOCK evaluations reused block by block: building a map
        # Function of n = 20 000 costs more than evaluating it
        for start in range(0, len(t), _SIGNAL_BLOCK):
            tb, Xb = t[start:start + _SIGNAL_BLOCK], X[start:start + _SIGNAL_BLOCK]
            n = len(tb)
            f = _signal_map(self.signals, _SIGNAL_BLOCK if n == _SIGNAL_BLOCK else n)
            for k, value in enumerate(f(tb[None, :], Xb.T, self.p)):
                parts[k].append(np.asarray(value).T)
        result = {}
        for name, chunks in zip(self.signal_names, parts):
            arr = np.concatenate(chunks) if chunks else np.zeros((0, 1))
            result[name] = arr[:, 0] if arr.shape[1] == 1 else arr
        return result


def build_model(settings: Settings, true_model: bool = False) -> Model:
    """The model for ``settings``; ``true_model=True`` is the test mode of CONTROL_LAW.md.

    In the test mode the observer is replaced by the plant state, each fuzzy term by the
    true f_k of the pure-feedback form (3), and there is no dead zone or voltage limit.
    """
    validate(settings)
    f = build_functions(true_model)
    p = parameter_vector(settings)
    x0 = np.asarray(f["initial_state"](p)).ravel()
    residual = float(f["initial_residual"](p))
    if not residual <= INITIAL_RESIDUAL_TOL:
        c = settings.controller
        raise SettingsError(
            f"controller.consistent_init = {c.consistent_init!r}: the command filters' start did not settle "
            f"(relative residual {residual:.3g} after the fixed-point passes, tolerance {INITIAL_RESIDUAL_TOL:g}): "
            f"the stages do not decouple at controller.omega_n = {c.omega_n:g}; raise omega_n or use 'none'")
    return Model(settings=settings, closed_loop=f["closed_loop"], signals=f["signals"],
                 alpha_dot=f["alpha_dot"], initial_state_function=f["initial_state"], monitor=f["monitor"], p=p,
                 p_names=parameter_names(), state_names=state_names(), initial_state=x0,
                 slices=dict(SLICES), signal_names=list(SIGNAL_NAMES), true_model=true_model)
