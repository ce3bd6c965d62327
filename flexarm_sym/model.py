"""``build_model(settings)``: the symbolic closed loop with the numbers of one setting."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions, state_names
from .fastcall import SampleMap
from .parameters import parameter_names, parameter_vector
from .settings import Settings, validate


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

    def evaluate_signals(self, t: np.ndarray, X: np.ndarray, signals: ca.Function | None = None) -> dict[str, np.ndarray]:
        """Signals along a trajectory: arrays of shape (n,) or (n, k).

        ``signals`` evaluates them instead of :attr:`signals` (the same Function compiled,
        for one); it must have the same inputs and outputs.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.atleast_2d(np.asarray(X, dtype=float))
        values = SampleMap(self.signals if signals is None else signals)(t, X, self.p)
        return dict(zip(self.signal_names, values))


def build_model(settings: Settings, true_model: bool = False) -> Model:
    """The model for ``settings``; ``true_model=True`` is the test mode of CONTROL_LAW.md.

    In the test mode the observer is replaced by the plant state, each fuzzy term by the
    true f_k of the pure-feedback form (3), and there is no dead zone or voltage limit.
    """
    validate(settings)
    f = build_functions(true_model)
    p = parameter_vector(settings)
    x0 = np.asarray(f["initial_state"](p)).ravel()
    return Model(settings=settings, closed_loop=f["closed_loop"], signals=f["signals"],
                 alpha_dot=f["alpha_dot"], initial_state_function=f["initial_state"], monitor=f["monitor"], p=p,
                 p_names=parameter_names(), state_names=state_names(), initial_state=x0,
                 slices=dict(SLICES), signal_names=list(SIGNAL_NAMES), true_model=true_model)
