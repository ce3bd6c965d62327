"""Settings: every number of the closed loop, with its unit and its source.

One frozen dataclass per TOML section; each field's metadata carries ``unit``, ``source``
(Table 1, Section 5, [default] = chosen here because the paper gives none, or
[design] = a design instrument that the paper does not have) and ``doc``. A preset is a
function returning a complete :class:`Settings`; a TOML file names its base preset and
overrides fields of it. Validation runs on every construction path
(:func:`validate`) and raises :class:`~flexarm_sym.errors.SettingsError` naming the
setting, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import SettingsError


def _f(default, unit: str, source: str, doc: str):
    return field(default=default, metadata={"unit": unit, "source": source, "doc": doc})


@dataclass(frozen=True)
class Arm:
    """The flexible-joint arm and its DC motor, eq. (1)-(2)."""

    J1: float = _f(50.0, "kg m^2", "Table 1", "link inertia")
    J2: float = _f(50.0, "kg m^2", "Table 1", "rotor inertia")
    F1: float = _f(0.01, "N m s/rad", "Table 1", "link viscous friction")
    F2: float = _f(0.01, "N m s/rad", "Table 1", "rotor viscous friction")
    K: float = _f(20.0, "N m/rad", "Table 1", "joint spring stiffness")
    N: float = _f(1.0, "1", "Table 1", "gear ratio")
    m: float = _f(0.1, "kg", "Table 1", "link mass")
    g: float = _f(9.8, "m/s^2", "Table 1", "gravity")
    d: float = _f(0.5, "m", "[default]", "distance of the link's centre of gravity from the joint")
    Kt: float = _f(10.0, "N m/A", "Table 1", "motor torque constant")
    Kb: float = _f(0.976, "V s/rad", "Table 1", "back-emf constant")
    R: float = _f(2.0, "ohm", "Table 1", "armature resistance")
    L: float = _f(100.0, "H", "Table 1", "armature inductance")
    input_gain_sign: float = _f(1.0, "1", "[design]", "+1, or -1 for a reversed actuator (u enters as sign*u/L)")


@dataclass(frozen=True)
class DeadZone:
    """Input dead zone u = DZ(v), eq. (4)."""

    m_r: float = _f(1.0, "1", "[default]", "slope right of the dead band")
    m_l: float = _f(1.0, "1", "[default]", "slope left of the dead band")
    b_r: float = _f(0.5, "V", "[default]", "right break point (> 0)")
    b_l: float = _f(-0.5, "V", "[default]", "left break point (< 0)")


@dataclass(frozen=True)
class Sensor:
    """The angle sensor: what the controller measures of y = x1."""

    y_bias: float = _f(0.0, "rad", "[design]", "constant offset: the controller measures x1 + y_bias (paper: 0)")
    noise_std: float = _f(
        0.0,
        "rad",
        "[design]",
        "standard deviation of white noise added to the measured y: one value per controller sample "
        "(controller.sample_period), or, for the continuous controller, one held over each output interval "
        "simulation.dt_out (paper: 0)",
    )
    noise_seed: int = _f(0, "1", "[design]", "seed of that noise: numpy's default_rng(noise_seed)")
    resolution: float = _f(
        0.0,
        "rad/count",
        "[design]",
        "encoder resolution: the controller measures y = resolution * floor((x1 + y_bias + noise) / resolution "
        "+ 1/2); 0 = none (paper). A 16-bit encoder is 2 pi / 65536 = 9.59e-5 rad; needs "
        "controller.sample_period > 0",
    )


@dataclass(frozen=True)
class Nominal:
    """What the controller believes about the arm: its own model, apart from the true plant.

    Everything the controller computes from a physical value reads it here, never from
    ``arm.*`` or ``dead_zone.*`` (which only the plant reads): the observer's unit-chain
    scaling T (eq. (3), ``observer.scaling = 'unit_chain'``), its input u_obs = DZ(v) of
    eq. (21), and the plant model along which ``controller.consistent_init`` differentiates
    the virtual laws at t = 0. Each field left unset (None) takes the true value of the same
    name, so a preset's controller is designed on the arm it drives; a robustness study pins
    them (:meth:`Settings.with_nominal_pinned`) and then varies the arm. The nominal model's
    input direction is always +1: the sign is the unknown the Nussbaum gain is for.
    """

    J1: float | None = _f(None, "kg m^2", "[design]", "link inertia (unset: arm.J1)")
    J2: float | None = _f(None, "kg m^2", "[design]", "rotor inertia (unset: arm.J2)")
    F1: float | None = _f(None, "N m s/rad", "[design]", "link viscous friction (unset: arm.F1)")
    F2: float | None = _f(None, "N m s/rad", "[design]", "rotor viscous friction (unset: arm.F2)")
    K: float | None = _f(None, "N m/rad", "[design]", "joint spring stiffness (unset: arm.K)")
    N: float | None = _f(None, "1", "[design]", "gear ratio (unset: arm.N)")
    m: float | None = _f(None, "kg", "[design]", "link mass (unset: arm.m)")
    g: float | None = _f(None, "m/s^2", "[design]", "gravity (unset: arm.g)")
    d: float | None = _f(None, "m", "[design]", "centre-of-gravity distance (unset: arm.d)")
    Kt: float | None = _f(None, "N m/A", "[design]", "motor torque constant (unset: arm.Kt)")
    Kb: float | None = _f(None, "V s/rad", "[design]", "back-emf constant (unset: arm.Kb)")
    R: float | None = _f(None, "ohm", "[design]", "armature resistance (unset: arm.R)")
    L: float | None = _f(None, "H", "[design]", "armature inductance (unset: arm.L)")
    m_r: float | None = _f(None, "1", "[design]", "dead-zone right slope (unset: dead_zone.m_r)")
    m_l: float | None = _f(None, "1", "[design]", "dead-zone left slope (unset: dead_zone.m_l)")
    b_r: float | None = _f(None, "V", "[design]", "dead-zone right break point (unset: dead_zone.b_r)")
    b_l: float | None = _f(None, "V", "[design]", "dead-zone left break point (unset: dead_zone.b_l)")


# Where each nominal value comes from when it is unset.
NOMINAL_SOURCE = {k: "arm" for k in ("J1", "J2", "F1", "F2", "K", "N", "m", "g", "d", "Kt", "Kb", "R", "L")} | {
    k: "dead_zone" for k in ("m_r", "m_l", "b_r", "b_l")
}
# Those that must be > 0 (the rest >= 0, as in the arm; b_l < 0).
_NOMINAL_POSITIVE = ("J1", "J2", "K", "N", "Kt", "R", "L", "m_r", "m_l", "b_r")


@dataclass(frozen=True)
class Observer:
    """Fuzzy adaptive state observer, eq. (21)-(22)."""

    k: tuple[float, ...] | None = _f((10.0, 10.0, 2.0, 2.0, 0.01), "1/s^i", "Section 5", "gains k1..k5 (or give poles)")
    poles: tuple[complex, ...] | None = _f(None, "1/s", "[design]", "poles of A(k); the gains follow by pole placement")
    input: str = _f("u", "-", "eq. (21)", "signal driving xh5: 'u' (dead-zone output, as printed) or 'v'")
    input_gain: float = _f(1.0, "chain units/V", "[design]", "nominal b multiplying u_obs in xh5' (paper: 1)")
    input_direction: str = _f(
        "nominal",
        "-",
        "[design]",
        "'nominal' (paper: u_obs enters xh5' with the sign of input_gain) or 'nussbaum' "
        "(with the control direction the Nussbaum gain currently applies)",
    )
    scaling: str = _f("none", "-", "[design]", "'none' (paper) or 'unit_chain': observe s = T x")
    start: str = _f("given", "-", "[design]", "'given' (initial.xhat) or 'matched' (z2..z5 = 0 at t = 0)")


@dataclass(frozen=True)
class Controller:
    """Virtual laws, adaptation, command filters and the Nussbaum control, eq. (25)-(56)."""

    c: tuple[float, ...] = _f((60.0, 15.0, 60.0, 10.0, 10.0), "1/s", "Section 5", "c1..c5")
    sigma: tuple[float, ...] = _f((20.0, 20.0, 20.0), "1/s", "Section 5", "sigma2, sigma4, sigma5")
    omega_n: float = _f(900.0, "rad/s", "Section 5", "command-filter natural frequency")
    varsigma: float = _f(0.9, "1", "Section 5", "command-filter damping, 0 < varsigma <= 1")
    nussbaum_gain: float = _f(1.0, "1", "eq. (50)", "gamma in zeta' = gamma r5 a (paper: 1)")
    nominal_b: float = _f(1.0, "chain units/V", "[design]", "v = -N(zeta) a / nominal_b (paper: 1)")
    nussbaum_cap: float = _f(
        math.inf,
        "1",
        "[design]",
        "largest |N(zeta)|: N = exp(min(zeta^2, ln cap)) cos(pi zeta / 2), bounded lobes "
        "(paper: inf, the unbounded lobes Lemma 1 needs)",
    )
    nussbaum_rate_scale: float = _f(
        math.inf,
        "chain units^2/s",
        "[design]",
        "s0 in zeta' = gamma e a / (1 + |e a| / s0): |zeta'| <= gamma s0 (paper: inf)",
    )
    nussbaum_evidence: str = _f(
        "r5",
        "-",
        "[design]",
        "e in zeta' = gamma e a: 'r5' (paper, eq. (50)) or 'z5' (the uncompensated error, "
        "which the limit compensation cannot hide while v is clipped)",
    )
    v_max: float = _f(math.inf, "V", "[design]", "actuator voltage limit |v| <= v_max (paper: inf)")
    direction: str = _f(
        "nussbaum",
        "-",
        "[design]",
        "how the control finds the input's sign: 'nussbaum' (paper, eq. (50)) or 'identified' "
        "(the start-up sign identifier's d replaces N(zeta); zeta is then held)",
    )
    identification_scale: float = _f(
        1e-4,
        "rad",
        "[design]",
        "sign identifier: the error of a predictor of y that counts as evidence against it",
    )
    identification_evidence: float = _f(
        1e-3,
        "s",
        "[design]",
        "sign identifier: evidence time; d turns once one predictor has lost by 1 of these, "
        "confident at 2, latched at 3",
    )
    limit_compensation: bool = _f(
        False,
        "-",
        "[design]",
        "add b d (u_obs(v) - u_obs(v_cmd)) to w5': the change the limit makes in the observer's input term "
        "(anti-windup; paper: off)",
    )
    consistent_init: str = _f(
        "none", "-", "[design]", "command-filter start: 'none' (paper), 'rate' or 'rate_acceleration'"
    )
    law: str = _f(
        "backstepping",
        "-",
        "[design]",
        "'backstepping' (paper: virtual laws (32)-(41), command filters, compensation, Nussbaum control (49)) or "
        "'flatness': v = DZ^-1(u* + u_fb) of the nominal model, with u* the flat inverse of the planned reference "
        "and u_fb = -(k1 e5 + ... + k5 e1) / nominal_b on the observer's error e = xh - T x*, its gains placing "
        "the error's poles at -controller.c; the fuzzy observer (21) and the adaptation (36), (42), (52) on e",
    )
    sample_period: float = _f(
        0.0,
        "s",
        "[design]",
        "0: the controller runs in continuous time (paper); > 0: it runs at t_k = k Ts on the sampled y, "
        "advances its state by one RK4 step of Ts with v_k held, and holds v_k over [t_k, t_k + Ts) "
        "(zero-order hold), as flexarm_ctrl_step does in C",
    )


@dataclass(frozen=True)
class Fuzzy:
    """Fuzzy basis, eq. (9)-(16) and Section 5: Gaussian rules with shared centres."""

    centres: tuple[float, ...] = _f((-2.0, -1.0, 0.0, 1.0, 2.0), "input units", "Section 5", "rule centres (5)")
    width: float = _f(1.0, "input units", "Section 5", "Gaussian width")
    prior: str = _f(
        "none",
        "-",
        "[design]",
        "what the fuzzy systems approximate: 'none' (paper: F_k = theta_k' phi_k is all of f_k) or 'nominal' "
        "(F_k = f_k of the nominal arm at the estimate + theta_k' phi_k: the controller's model of the arm "
        "carries f_k and the fuzzy systems learn what it misses)",
    )


@dataclass(frozen=True)
class Filter:
    """First-order filters giving xh3_f, xh5_f, u_f (Section 6 of docs/control_law.md)."""

    tau: float = _f(0.01, "s", "[default]", "time constant")


@dataclass(frozen=True)
class Reference:
    """y_r = amplitude sin(frequency t + phase) + offset (Section 5)."""

    amplitude: float = _f(1.0, "rad", "Section 5", "amplitude")
    frequency: float = _f(1.0, "rad/s", "Section 5", "angular frequency")
    phase: float = _f(0.0, "rad", "Section 5", "phase")
    offset: float = _f(-1.0, "rad", "Section 5", "offset")
    transition_rate: float = _f(
        0.0, "1/s", "[design]", "lambda > 0: start y_r at y(0), y'(0) and join the sine at rate lambda (paper: 0)"
    )
    join_time: float = _f(
        0.0,
        "s",
        "[design]",
        "T > 0: start y_r at the arm's y(0), y'(0) with y_r''(0) .. y_r^(5)(0) = 0 and join the "
        "sine exactly (up to the fifth derivative) at t = T with a degree-17 polynomial (paper: 0)",
    )
    join_coefficients: tuple[float, ...] = _f(
        (0.0,) * 6,
        "rad",
        "[design]",
        "the join polynomial's 6 free Bernstein coefficients (flexarm plan-reference chooses them)",
    )


@dataclass(frozen=True)
class Initial:
    """Initial plant state and observer state (physical units)."""

    x: tuple[float, ...] = _f((0.03, 0.01, 0.0, 0.0, 0.0), "rad, rad/s, rad, rad/s, A", "Section 5", "x(0)")
    xhat: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0, 0.0, 0.0),
        "as x",
        "[default]",
        "xh(0): the controller's belief of x(0), from which the reference transitions start",
    )


@dataclass(frozen=True)
class Simulation:
    """Numerical settings of :func:`flexarm_sym.simulate` (they never enter p)."""

    t_final: float = _f(20.0, "s", "[default]", "horizon")
    dt_out: float = _f(1e-3, "s", "[default]", "output grid step")
    integrator: str = _f("cvodes", "-", "[default]", "'cvodes' | 'idas' | 'rk' | 'collocation'")
    rtol: float = _f(
        1e-6,
        "1",
        "[default]",
        "relative tolerance (tighter makes cvodes chase the sliding motion at the dead-zone edge)",
    )
    atol: float = _f(1e-8, "state units", "[default]", "absolute tolerance")
    linear_solver: str = _f(
        "csparse",
        "-",
        "[default]",
        "linear solver of cvodes/idas's Newton iteration: 'csparse' (sparse LU) or 'qr' (CasADi's default, which "
        "returned NaN on the 42-state loop's Newton matrix once adapted weights decayed to ~1e-48: casadi issue #2717)",
    )
    fallback: str = _f(
        "rk",
        "-",
        "[default]",
        "'rk': an output interval on which cvodes/idas fails, with the state within its limits, is integrated by "
        "RK4 at fixed_step (and the rest of its chunk), then the adaptive method resumes; 'none': stop as "
        "integrator_failed",
    )
    zeta_limit: float = _f(
        20.0, "1", "[default]", "|zeta| past which the run is declared diverged (exp(zeta^2) overflows at 26.6)"
    )
    voltage_limit: float = _f(
        1e10,
        "V",
        "[default]",
        "|v_cmd| (the commanded voltage, before the actuator limit) past which the loop counts as diverged "
        "(the paper preset passes it within 0.1 ms; the consistent preset, which tracks, peaks at 1.3e9 V)",
    )
    current_limit: float = _f(
        1e9,
        "A",
        "[default]",
        "|x5| (armature current) past which the loop counts as diverged (the consistent preset peaks at 2.3e7 A)",
    )
    state_limit: float = _f(1e12, "state units", "[default]", "|X_i| past which the run is declared diverged")
    max_steps: float = _f(
        2e6,
        "1",
        "[default]",
        "integrator steps (adaptive and fixed, every output interval at least one) after which the "
        "run stops as integrator_failed; a fixed-step run that would need more is refused",
    )
    fixed_step: float = _f(
        2.5e-4,
        "s",
        "[default]",
        "largest step of 'rk', 'collocation' and the fallback (the command filters' poles near "
        "-810 +- 392j at omega_n = 900 need RK4 steps below ~3e-3 s)",
    )
    rhs: str = _f(
        "compiled",
        "-",
        "[default]",
        "how the loop's Functions are evaluated: 'compiled' (CasADi's C code built by the system C compiler, cached "
        "on disk by the hash of the code; the CasADi VM, said once on stderr, when no compiler is found) or 'vm' "
        "(CasADi's virtual machine); the results agree to 1e-12",
    )


@dataclass(frozen=True)
class Stability:
    """Settings of the Theorem 1 certificate (Section 10 of docs/control_law.md)."""

    q: float = _f(1.0, "1", "[default]", "Q = q Q0 in A^T P + P A = -Q")
    Q: tuple[tuple[float, ...], ...] | None = _f(
        None, "1", "[default]", "Q0: a symmetric positive definite 5x5 matrix (default: the identity)"
    )


@dataclass(frozen=True)
class MonteCarlo:
    """A robustness study (``flexarm montecarlo``): plants drawn around the configured arm.

    Each sample draws the true plant's physical parameters (``PERTURBED`` in
    montecarlo.py) independently and uniformly within +-spread of their configured values;
    the controller keeps its nominal model (the configured values, pinned). Disturbances
    are off at their defaults; sensor noise is ``sensor.noise_std`` (each sample its own seed).
    """

    n: int = _f(100, "1", "[default]", "number of samples")
    spread: float = _f(0.2, "1", "[default]", "relative half-width S of the uniform draws, in [0, 1)")
    seed: int = _f(0, "1", "[default]", "seed; sample i draws from numpy's default_rng([seed, i])")
    sign_flip_share: float = _f(0.0, "1", "[default]", "share of samples whose actuator is reversed, in [0, 1]")
    x0_spread: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0, 0.0, 0.0),
        "rad, rad/s, rad, rad/s, A",
        "[default]",
        "half-width of the uniform draw of the true x(0) around initial.x (the controller still believes initial.xhat)",
    )
    rms_target: float = _f(0.02, "rad", "[design]", "a sample tracks if RMS e over [5 s, t_final] is at most this ...")
    max_target: float = _f(0.05, "rad", "[design]", "... and max |e| over [5 s, t_final] at most this")
    timeout_per_sample: float = _f(math.inf, "s", "[default]", "wall time after which a sample is stopped as an error")


SECTIONS: dict[str, type] = {
    "arm": Arm,
    "dead_zone": DeadZone,
    "sensor": Sensor,
    "nominal": Nominal,
    "observer": Observer,
    "controller": Controller,
    "fuzzy": Fuzzy,
    "filter": Filter,
    "reference": Reference,
    "initial": Initial,
    "simulation": Simulation,
    "stability": Stability,
    "montecarlo": MonteCarlo,
}


@dataclass(frozen=True)
class Settings:
    """All settings; ``preset`` records the base they were made from."""

    preset: str = "paper"
    arm: Arm = field(default_factory=Arm)
    dead_zone: DeadZone = field(default_factory=DeadZone)
    sensor: Sensor = field(default_factory=Sensor)
    nominal: Nominal = field(default_factory=Nominal)
    observer: Observer = field(default_factory=Observer)
    controller: Controller = field(default_factory=Controller)
    fuzzy: Fuzzy = field(default_factory=Fuzzy)
    filter: Filter = field(default_factory=Filter)
    reference: Reference = field(default_factory=Reference)
    initial: Initial = field(default_factory=Initial)
    simulation: Simulation = field(default_factory=Simulation)
    stability: Stability = field(default_factory=Stability)
    montecarlo: MonteCarlo = field(default_factory=MonteCarlo)

    def replace(self, overrides: dict[str, Any]) -> Settings:
        """Return a copy with ``{"section.key": value}`` overrides applied and validated.

        Parameters
        ----------
        overrides : dict
            ``{"section.key": value}`` (and optionally ``{"preset": name}``), as for
            :func:`apply_overrides`.

        Returns
        -------
        Settings
            The new settings (this object is frozen and stays as it is).

        Raises
        ------
        SettingsError
            For an unknown or invalid setting.
        """
        return apply_overrides(self, overrides)

    def nominal_value(self, key: str) -> float:
        """The controller's value of ``key`` (a field of :class:`Nominal`): set, or the true one.

        Parameters
        ----------
        key : str
            A field of :class:`Nominal` (``"J1"``, ``"L"``, ``"b_r"``, ...).

        Returns
        -------
        float
            ``nominal.<key>`` if set, else the true ``arm.<key>`` or ``dead_zone.<key>``.
        """
        value = getattr(self.nominal, key)
        return float(getattr(getattr(self, NOMINAL_SOURCE[key]), key)) if value is None else float(value)

    def with_nominal_pinned(self) -> Settings:
        """A copy whose nominal model is written out.

        Changing ``arm.*`` or ``dead_zone.*`` afterwards changes the plant only, not the
        controller (a robustness study's base).

        Returns
        -------
        Settings
            The copy, every field of ``nominal`` set.
        """
        return dataclasses.replace(self, nominal=Nominal(**{k: self.nominal_value(k) for k in NOMINAL_SOURCE}))


# The sign identifier's ranges: (scale / e)^2 must stay representable for errors up to
# simulation.state_limit, and an evidence time outside these is no start-up decision.
IDENTIFICATION_RANGES = {
    "identification_scale": (1e-9, 1.0, "rad"),
    "identification_evidence": (1e-6, 10.0, "s"),
}

# --------------------------------------------------------------------------- coercion

_LENGTHS = {
    ("observer", "k"): 5,
    ("observer", "poles"): 5,
    ("controller", "c"): 5,
    ("controller", "sigma"): 3,
    ("reference", "join_coefficients"): 6,
    ("fuzzy", "centres"): 5,
    ("initial", "x"): 5,
    ("initial", "xhat"): 5,
    ("montecarlo", "x0_spread"): 5,
}
_CHOICES = {
    ("observer", "input"): ("u", "v"),
    ("observer", "input_direction"): ("nominal", "nussbaum"),
    ("observer", "scaling"): ("none", "unit_chain"),
    ("fuzzy", "prior"): ("none", "nominal"),
    ("controller", "law"): ("backstepping", "flatness"),
    ("observer", "start"): ("given", "matched"),
    ("controller", "consistent_init"): ("none", "rate", "rate_acceleration"),
    ("controller", "nussbaum_evidence"): ("r5", "z5"),
    ("controller", "direction"): ("nussbaum", "identified"),
    ("simulation", "integrator"): ("cvodes", "idas", "rk", "collocation"),
    ("simulation", "linear_solver"): ("csparse", "qr"),
    ("simulation", "fallback"): ("rk", "none"),
    ("simulation", "rhs"): ("compiled", "vm"),
}


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{name} = {_short(value)}: must be a number")
    try:
        return float(value)
    except OverflowError:
        raise SettingsError(f"{name} = {_short(value)}: too large for a double (|x| < 1.8e308)") from None


def _short(value: Any, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _pole(name: str, value: Any) -> complex:
    if isinstance(value, str):
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            raise SettingsError(f'{name} = {value!r}: a complex pole is written like "-2+1j"') from None
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return complex(_number(name, value[0]), _number(name, value[1]))
    if isinstance(value, complex):
        return value
    return complex(_number(name, value), 0.0)


def _coerce(section: str, key: str, value: Any) -> Any:
    name = f"{section}.{key}"
    default = getattr(SECTIONS[section](), key)
    if (section, key) == ("stability", "Q"):
        if value is None:
            return None
        if not (
            isinstance(value, (list, tuple))
            and len(value) == 5
            and all(isinstance(r, (list, tuple)) and len(r) == 5 for r in value)
        ):
            raise SettingsError(f"{name}: must be a 5x5 matrix written as 5 lists of 5 numbers")
        return tuple(tuple(_number(f"{name}[{i}][{j}]", v) for j, v in enumerate(r)) for i, r in enumerate(value))
    if (section, key) in _LENGTHS:
        if value is None and key in ("k", "poles"):
            return None
        if not isinstance(value, (list, tuple)):
            hint = ' (a complex pole as a quoted string: ["-1+1j", "-1-1j", -2, -3, -4])' if key == "poles" else ""
            raise SettingsError(f"{name} = {value!r}: must be a list of {_LENGTHS[section, key]} values{hint}")
        n = _LENGTHS[section, key]
        if len(value) != n:
            raise SettingsError(f"{name} has {len(value)} entries: must have exactly {n}")
        conv = _pole if key == "poles" else _number
        return tuple(conv(f"{name}[{i}]", v) for i, v in enumerate(value))
    if section == "nominal" and value is None:
        return None
    if (section, key) in _CHOICES:
        allowed = _CHOICES[section, key]
        if value not in allowed:
            raise SettingsError(f"{name} = {value!r}: must be one of {', '.join(map(repr, allowed))}")
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SettingsError(f"{name} = {value!r}: must be true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{name} = {value!r}: must be a whole number")
        return value
    return _number(name, value)


def _did_you_mean(word: str, known) -> str:
    close = difflib.get_close_matches(word, list(known), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"known: {', '.join(known)}{hint}"


def apply_overrides(base: Settings, overrides: dict[str, Any]) -> Settings:
    """Apply ``{"section.key": value}`` (or ``{"preset": name}``) to ``base`` and validate.

    A ``preset`` entry replaces the base first. Giving ``observer.poles`` clears the
    base's ``observer.k`` and vice versa; giving both at once is an error.

    Parameters
    ----------
    base : Settings
        The settings to start from.
    overrides : dict
        ``{"section.key": value}``; values are coerced to the field's type (lists to tuples,
        pole strings to complex numbers).

    Returns
    -------
    Settings
        The new, validated settings.

    Raises
    ------
    SettingsError
        For an unknown section or key (with a "did you mean"), a value of the wrong type or
        out of range, or both ``observer.k`` and ``observer.poles``.
    """
    overrides = dict(overrides)
    if "preset" in overrides:
        name = overrides.pop("preset")
        if not isinstance(name, str):
            raise SettingsError(f"preset = {_short(name)}: must be a name, one of {', '.join(PRESETS)}")
        base = preset(name)
    per_section: dict[str, dict[str, Any]] = {}
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        if section not in SECTIONS:
            raise SettingsError(
                f"unknown section {section!r} in {dotted!r}; {_did_you_mean(section, ['preset', *SECTIONS])}"
            )
        names = [f.name for f in fields(SECTIONS[section])]
        if key not in names:
            raise SettingsError(f"unknown setting {dotted!r}; {_did_you_mean(key, names)}")
        per_section.setdefault(section, {})[key] = _coerce(section, key, value)
    changes = {}
    for section, values in per_section.items():
        if section == "observer":
            if values.get("k") is not None and values.get("poles") is not None:
                raise SettingsError("observer.k and observer.poles are both given: give one (gains, or poles to place)")
            if "poles" in values and values["poles"] is not None:
                values.setdefault("k", None)
            if "k" in values and values["k"] is not None:
                values.setdefault("poles", None)
        changes[section] = dataclasses.replace(getattr(base, section), **values)
    out = dataclasses.replace(base, **changes)
    validate(out)
    return out


# --------------------------------------------------------------------------- validation


# A sanity range for reference.join_time, not a physical limit: the join's fifth derivative
# scales as 1/T^5 (u* is 1.3e23 V at T = 1e-3 s, 1.3e158 V at 1e-30 s; 1e-300 s gives NaN).
JOIN_TIME_RANGE = (1e-3, 100.0)


def _check(cond: bool, name: str, value: Any, allowed: str) -> None:
    if not cond:
        raise SettingsError(f"{name} = {value!r}: must be {allowed}")


def check_simulation_size(sim: Simulation, t_final: float) -> None:
    """Refuse a run whose output grid or fixed-step work alone exceeds ``simulation.max_steps``.

    Every output interval costs at least one step, and a fixed-step method
    t_final / fixed_step steps: both are known before any work is done.

    Parameters
    ----------
    sim : Simulation
        The simulation settings.
    t_final : float
        The horizon [s].

    Raises
    ------
    SettingsError
        If the grid or the fixed-step work needs more than ``simulation.max_steps`` steps.
    """
    points = t_final / sim.dt_out
    if points > sim.max_steps * (1 + 1e-9):
        raise SettingsError(
            f"simulation.t_final = {t_final:g} s at simulation.dt_out = {sim.dt_out:g} s gives "
            f"{points:.3g} output intervals, more than simulation.max_steps = {sim.max_steps:g}: "
            "shorten t_final, or raise dt_out or max_steps"
        )
    if sim.integrator in ("rk", "collocation"):
        steps = t_final / sim.fixed_step
        if steps > sim.max_steps * (1 + 1e-9):
            raise SettingsError(
                f"simulation.fixed_step = {sim.fixed_step:g}: {sim.integrator} needs {steps:.3g} steps "
                f"over t_final = {t_final:g} s, more than simulation.max_steps = {sim.max_steps:g}: "
                "raise fixed_step or max_steps"
            )


SAMPLE_PERIOD_RANGE = (1e-6, 0.1)  # s: a sanity range (faster than 1 MHz or slower than 10 Hz is a typo here)


def check_sampling(s: Settings) -> None:
    """Refuse a sampled controller that the simulation cannot run as stated.

    ``controller.sample_period`` is 0 (continuous) or in :data:`SAMPLE_PERIOD_RANGE`; the
    output grid ``simulation.dt_out`` and the horizon ``simulation.t_final`` are whole
    multiples of it (the controller's samples are the grid the run is reported on), and an
    encoder (``sensor.resolution > 0``) is read by a sampled controller only (a quantised y
    in a continuous controller is a discontinuous right-hand side no integrator honours).

    Parameters
    ----------
    s : Settings
        The settings.

    Raises
    ------
    SettingsError
        Naming the setting and the fix.
    """
    ts = s.controller.sample_period
    lo, hi = SAMPLE_PERIOD_RANGE
    _check(
        math.isfinite(ts) and (ts == 0 or lo <= ts <= hi),
        "controller.sample_period",
        ts,
        f"0 (continuous) or a period in [{lo:g}, {hi:g}] [s]",
    )
    if s.sensor.resolution > 0 and ts == 0:
        raise SettingsError(
            f"sensor.resolution = {s.sensor.resolution:g}: an encoder needs a sampled controller; "
            "set controller.sample_period > 0 (e.g. 1e-3 s)"
        )
    if ts == 0:
        return
    sim = s.simulation
    for key in ("dt_out", "t_final"):
        value = getattr(sim, key)
        ratio = value / ts
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise SettingsError(
                f"simulation.{key} = {value:g} s: must be a whole multiple of controller.sample_period = {ts:g} s "
                "(the sampled run is reported on the controller's samples)"
            )


def _check_types(s: Settings) -> None:
    """Each section of the right class, each field of the right type and length: what TOML
    loading checks, also for settings built directly as dataclasses."""
    if not isinstance(s, Settings):
        raise SettingsError(f"settings: must be a flexarm_sym.Settings, got {type(s).__name__}")
    for section, cls in SECTIONS.items():
        obj = getattr(s, section)
        if not isinstance(obj, cls):
            raise SettingsError(
                f"settings.{section}: must be a flexarm_sym.settings.{cls.__name__}, got {type(obj).__name__}"
            )
        for f in fields(cls):
            _coerce(section, f.name, getattr(obj, f.name))


def validate(s: Settings) -> Settings:
    """Check every setting's type and range.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    Settings
        ``s`` itself, when valid.

    Raises
    ------
    SettingsError
        For the first setting of the wrong type or out of its allowed range; the message
        names the setting, the value and what is allowed.
    """
    _check_types(s)
    _check(isinstance(s.preset, str) and s.preset in PRESETS, "preset", s.preset, f"one of {', '.join(PRESETS)}")
    a = s.arm
    for key in ("J1", "J2", "K", "N", "Kt", "R", "L"):
        v = getattr(a, key)
        _check(math.isfinite(v) and v > 0, f"arm.{key}", v, "a finite number > 0")
    for key in ("F1", "F2", "m", "g", "d", "Kb"):
        v = getattr(a, key)
        _check(math.isfinite(v) and v >= 0, f"arm.{key}", v, "a finite number >= 0")
    _check(a.input_gain_sign in (1.0, -1.0), "arm.input_gain_sign", a.input_gain_sign, "+1 or -1")
    dz = s.dead_zone
    _check(dz.b_r > 0 and math.isfinite(dz.b_r), "dead_zone.b_r", dz.b_r, "> 0 (b_l < 0 < b_r)")
    _check(dz.b_l < 0 and math.isfinite(dz.b_l), "dead_zone.b_l", dz.b_l, "< 0 (b_l < 0 < b_r)")
    _check(dz.m_r > 0 and math.isfinite(dz.m_r), "dead_zone.m_r", dz.m_r, "a finite number > 0")
    _check(dz.m_l > 0 and math.isfinite(dz.m_l), "dead_zone.m_l", dz.m_l, "a finite number > 0")
    for key in NOMINAL_SOURCE:
        v = getattr(s.nominal, key)
        if v is None:
            continue
        unset = f"or unset for {NOMINAL_SOURCE[key]}.{key}"
        if key == "b_l":
            _check(math.isfinite(v) and v < 0, "nominal.b_l", v, f"< 0 (b_l < 0 < b_r), {unset}")
        elif key in _NOMINAL_POSITIVE:
            _check(math.isfinite(v) and v > 0, f"nominal.{key}", v, f"a finite number > 0, {unset}")
        else:
            _check(math.isfinite(v) and v >= 0, f"nominal.{key}", v, f"a finite number >= 0, {unset}")
    o = s.observer
    if o.k is None and o.poles is None:
        raise SettingsError("observer: neither k nor poles is given: give observer.k = [k1..k5] or observer.poles")
    if o.k is not None and o.poles is not None:
        raise SettingsError("observer.k and observer.poles are both given: give one (gains, or poles to place)")
    if o.k is not None:
        for i, v in enumerate(o.k):
            _check(math.isfinite(v), f"observer.k[{i}]", v, "finite")
    if o.poles is not None:
        from .design import gains_from_poles
        from .errors import DesignError

        for i, v in enumerate(o.poles):
            _check(math.isfinite(v.real) and math.isfinite(v.imag), f"observer.poles[{i}]", v, "finite")
            # poles are placed to design a Hurwitz observer; a non-Hurwitz one is studied through observer.k
            _check(
                v.real < 0,
                f"observer.poles[{i}]",
                v,
                "in the open left half-plane (real part < 0); to study a non-Hurwitz observer give observer.k",
            )
        try:
            gains = gains_from_poles(o.poles)
        except DesignError as exc:
            raise SettingsError(str(exc)) from None
        _check(
            all(math.isfinite(g) for g in gains),
            "observer.poles",
            o.poles,
            "poles whose placed gains k1..k5 are finite (|pole|^5 below 1.8e308)",
        )
    _check(
        math.isfinite(o.input_gain) and o.input_gain != 0, "observer.input_gain", o.input_gain, "finite and non-zero"
    )
    c = s.controller
    for i, v in enumerate(c.c):
        _check(math.isfinite(v) and v > 0, f"controller.c[{i}]", v, "a finite number > 0")
    for i, v in enumerate(c.sigma):
        _check(math.isfinite(v) and v > 0, f"controller.sigma[{i}]", v, "a finite number > 0")
    _check(math.isfinite(c.omega_n) and c.omega_n > 0, "controller.omega_n", c.omega_n, "a finite number > 0")
    _check(0 < c.varsigma <= 1, "controller.varsigma", c.varsigma, "in (0, 1]")
    _check(
        math.isfinite(c.nussbaum_gain) and c.nussbaum_gain > 0,
        "controller.nussbaum_gain",
        c.nussbaum_gain,
        "a finite number > 0",
    )
    _check(math.isfinite(c.nominal_b) and c.nominal_b > 0, "controller.nominal_b", c.nominal_b, "a finite number > 0")
    _check(
        c.nussbaum_cap >= 1 and not math.isnan(c.nussbaum_cap),
        "controller.nussbaum_cap",
        c.nussbaum_cap,
        ">= 1 (N(0) = 1), or inf for the paper's unbounded lobes",
    )
    _check(
        c.nussbaum_rate_scale > 0 and not math.isnan(c.nussbaum_rate_scale),
        "controller.nussbaum_rate_scale",
        c.nussbaum_rate_scale,
        "> 0, or inf for the paper's zeta' = gamma r5 a",
    )
    _check(c.v_max > 0, "controller.v_max", c.v_max, "> 0 (inf for no limit)")
    for key, (lo, hi, unit) in IDENTIFICATION_RANGES.items():
        v = getattr(c, key)
        _check(lo <= v <= hi, f"controller.{key}", v, f"in [{lo:g}, {hi:g}] [{unit}]")
    for i, v in enumerate(s.fuzzy.centres):
        _check(math.isfinite(v), f"fuzzy.centres[{i}]", v, "finite")
    _check(math.isfinite(s.fuzzy.width) and s.fuzzy.width > 0, "fuzzy.width", s.fuzzy.width, "a finite number > 0")
    _check(math.isfinite(s.filter.tau) and s.filter.tau > 0, "filter.tau", s.filter.tau, "a finite number > 0")
    for key in ("amplitude", "frequency", "phase", "offset"):
        v = getattr(s.reference, key)
        _check(math.isfinite(v), f"reference.{key}", v, "finite")
    ref = s.reference
    lo, hi = JOIN_TIME_RANGE
    _check(
        math.isfinite(ref.join_time) and (ref.join_time == 0 or lo <= ref.join_time <= hi),
        "reference.join_time",
        ref.join_time,
        f"0 (off) or a time in [{lo:g}, {hi:g}] [s]",
    )
    _check(
        not (ref.join_time > 0 and ref.transition_rate > 0),
        "reference.join_time",
        ref.join_time,
        "0 while reference.transition_rate > 0 (choose one transition)",
    )
    for i, v in enumerate(ref.join_coefficients):
        _check(math.isfinite(v), f"reference.join_coefficients[{i}]", v, "finite")
    _check(
        math.isfinite(s.reference.transition_rate) and s.reference.transition_rate >= 0,
        "reference.transition_rate",
        s.reference.transition_rate,
        "a finite number >= 0 (0 = the paper's reference)",
    )
    for key in ("x", "xhat"):
        for i, v in enumerate(getattr(s.initial, key)):
            _check(math.isfinite(v), f"initial.{key}[{i}]", v, "finite")
    sim = s.simulation
    _check(math.isfinite(sim.t_final) and sim.t_final > 0, "simulation.t_final", sim.t_final, "a finite number > 0 [s]")
    _check(
        math.isfinite(sim.dt_out) and 0 < sim.dt_out <= sim.t_final,
        "simulation.dt_out",
        sim.dt_out,
        f"in (0, t_final = {sim.t_final:g}] [s]",
    )
    _check(0 < sim.rtol < 1, "simulation.rtol", sim.rtol, "in (0, 1)")
    _check(0 < sim.atol < 1, "simulation.atol", sim.atol, "in (0, 1)")
    _check(
        0 < sim.zeta_limit <= 26,
        "simulation.zeta_limit",
        sim.zeta_limit,
        "in (0, 26] (exp(zeta^2) overflows past 26.6)",
    )
    for key, unit in (("voltage_limit", "V"), ("current_limit", "A"), ("state_limit", "state units")):
        v = getattr(sim, key)
        _check(v > 0 and not math.isnan(v), f"simulation.{key}", v, f"> 0 [{unit}] (inf for none)")
    _check(
        math.isfinite(sim.max_steps) and 1 <= sim.max_steps <= 1e12,
        "simulation.max_steps",
        sim.max_steps,
        "a number in [1, 1e12]",
    )
    _check(
        math.isfinite(sim.fixed_step) and sim.fixed_step > 0,
        "simulation.fixed_step",
        sim.fixed_step,
        "a finite step > 0 [s]",
    )
    check_simulation_size(sim, sim.t_final)
    sn = s.sensor
    _check(math.isfinite(sn.y_bias), "sensor.y_bias", sn.y_bias, "finite [rad]")
    _check(
        math.isfinite(sn.noise_std) and sn.noise_std >= 0,
        "sensor.noise_std",
        sn.noise_std,
        "a finite standard deviation >= 0 [rad]",
    )
    _check(0 <= sn.noise_seed < 2**63, "sensor.noise_seed", sn.noise_seed, "a whole number in [0, 2^63)")
    _check(
        math.isfinite(sn.resolution) and 0 <= sn.resolution <= 1,
        "sensor.resolution",
        sn.resolution,
        "in [0, 1] [rad/count] (0 = no quantisation; 2 pi / 65536 for a 16-bit encoder)",
    )
    check_sampling(s)
    mc = s.montecarlo
    _check(1 <= mc.n <= 10**7, "montecarlo.n", mc.n, "a whole number in [1, 1e7]")
    _check(0 <= mc.spread < 1, "montecarlo.spread", mc.spread, "in [0, 1) (a relative half-width)")
    _check(0 <= mc.seed < 2**63, "montecarlo.seed", mc.seed, "a whole number in [0, 2^63)")
    _check(0 <= mc.sign_flip_share <= 1, "montecarlo.sign_flip_share", mc.sign_flip_share, "in [0, 1]")
    for i, v in enumerate(mc.x0_spread):
        _check(math.isfinite(v) and v >= 0, f"montecarlo.x0_spread[{i}]", v, "a finite half-width >= 0")
    for key in ("rms_target", "max_target"):
        v = getattr(mc, key)
        _check(v > 0 and not math.isnan(v), f"montecarlo.{key}", v, "> 0 [rad]")
    _check(
        mc.timeout_per_sample > 0 and not math.isnan(mc.timeout_per_sample),
        "montecarlo.timeout_per_sample",
        mc.timeout_per_sample,
        "> 0 [s] (inf for none)",
    )
    _check(math.isfinite(s.stability.q) and s.stability.q > 0, "stability.q", s.stability.q, "a finite number > 0")
    if s.stability.Q is not None:
        import numpy as np

        Q = np.array(s.stability.Q)
        _check(
            bool(np.all(np.isfinite(Q))) and np.array_equal(Q, Q.T),
            "stability.Q",
            s.stability.Q,
            "finite and symmetric",
        )
        _check(bool(np.linalg.eigvalsh(Q).min() > 0), "stability.Q", s.stability.Q, "positive definite")
    return s


# --------------------------------------------------------------------------- presets


def paper_settings() -> Settings:
    """The paper's printed values (Table 1, Section 5) and the [default]s of docs/control_law.md.

    Returns
    -------
    Settings
        The ``paper`` preset.
    """
    return validate(Settings())


def consistent_settings() -> Settings:
    """Table 1 with L chosen so that the paper's premise Kt K = J1 J2 N L holds.

    L = Kt K / (J1 J2 N) = 0.08 H makes the unit-chain input gain 1; observer poles
    all at -5 (Hurwitz) and gamma = 1e-12 slow the Nussbaum argument: the paper's law
    where its theorem's assumptions are true. Simulated with the default cvodes (its
    stall at 0.85 s was CasADi's qr linear solver, see ``simulation.linear_solver``).

    Returns
    -------
    Settings
        The ``consistent`` preset.
    """
    from .design import premise_inductance

    s = Settings(preset="consistent")
    return apply_overrides(
        s,
        {
            "arm.L": premise_inductance(s.arm),
            "observer.poles": [-5.0] * 5,
            "controller.nussbaum_gain": 1e-12,
        },
    )


def designed_settings() -> Settings:
    """Table 1's real arm (L = 100 H) with the paper's structure made to track.

    See ``scripts/design_study.py`` and the README for how each value was chosen.

    Returns
    -------
    Settings
        The ``designed`` preset.
    """
    from .design import unit_chain_input_gain

    s = Settings(preset="designed")
    b = unit_chain_input_gain(s.arm)
    return apply_overrides(s, DESIGNED_OVERRIDES | {"observer.input_gain": b, "controller.nominal_b": b})


# The join coefficients are the output of `flexarm plan-reference --join-time 5` on this
# preset (planning.plan_join: least max |u*| = 1.56 kV; tests/test_planning.py re-plans).
DESIGNED_JOIN_COEFFICIENTS = (
    -0.16110172175778503,
    -0.0765097433447914,
    -0.14483719348665114,
    0.11614319580548507,
    -0.07035801996028625,
    0.05794879926843653,
)

DESIGNED_OVERRIDES: dict[str, Any] = {
    "observer.poles": [-20.0] * 5,
    "observer.scaling": "unit_chain",
    "observer.input_direction": "nussbaum",
    "initial.xhat": [0.03, 0.01, 0.0, 0.0, 0.0],
    "controller.c": [2.0] * 5,
    "controller.omega_n": 60.0,
    "controller.nussbaum_gain": 1e-6,
    "controller.v_max": 3000.0,
    "controller.limit_compensation": True,
    "reference.join_time": 5.0,
    "reference.join_coefficients": list(DESIGNED_JOIN_COEFFICIENTS),
}


def robust_settings() -> Settings:
    """The designed preset for an actuator whose sign is not known: the start-up sign identifier.

    ``controller.direction = 'identified'``: two nominal-model predictors of y (input as
    designed and reversed) decide the sign in the first half second, under the designed 3 kV
    limit (:mod:`flexarm_sym.model.sign_identifier`).
    See ``scripts/sign_identifier.py`` for how the values were chosen.

    Returns
    -------
    Settings
        The ``robust`` preset.
    """
    base = designed_settings()
    return apply_overrides(dataclasses.replace(base, preset="robust"), ROBUST_OVERRIDES)


ROBUST_OVERRIDES: dict[str, Any] = {
    "controller.direction": "identified",
    "controller.identification_scale": 3e-4,
    "controller.identification_evidence": 1e-3,
}


def deployable_settings() -> Settings:
    """The designed arm and reference for the bench it will meet: a sampled controller, a real encoder.

    The controller runs at 1 kHz on a 16-bit encoder (2 pi / 65536 rad per count) with
    1e-4 rad of white noise and a 1e-4 rad offset on y, under the designed 3 kV limit. Its
    structure is ``controller.law = 'flatness'`` with ``fuzzy.prior = 'nominal'``
    (docs/deployable.md); its gains were found by ``flexarm tune`` (provenance in
    :data:`DEPLOYABLE_PROVENANCE`). The paper's backstepping tracks on this bench at no
    setting the tune tried (``scripts/tune/backstepping``, ``scripts/deployable_study.md``).

    Returns
    -------
    Settings
        The ``deployable`` preset.
    """
    base = designed_settings()
    return apply_overrides(dataclasses.replace(base, preset="deployable"), DEPLOYABLE_OVERRIDES)


# Found by flexarm tune (trial 30 of 48, objective 3.777 against
# 4.765 for the hand-set start, scripts/tune/deployable_start.toml); the study is
# scripts/tune/deployable/ (summary.json, trials.csv), and tests/test_tune.py checks that this
# preset is its best.toml.
DEPLOYABLE_PROVENANCE: dict[str, Any] = {
    "command": (
        "flexarm tune --config scripts/tune/deployable_start.toml --trials 48 --seed 1 --workers 2 "
        "--out scripts/tune/deployable"
    ),
    "objective": 3.777302411234469,
    "baseline_objective": 4.7645833066448695,
    "trial": 30,
    "date": "2026-12-18",
}
DEPLOYABLE_OVERRIDES: dict[str, Any] = {
    "controller.law": "flatness",
    "fuzzy.prior": "nominal",
    "observer.poles": [-3.4411845873079496] * 5,
    "controller.c": [1.5410838727748195] * 5,
    "controller.sigma": [35.213673842577805] * 3,
    "controller.omega_n": 48.743675155660945,  # the command filters are held by the flatness law
    "controller.varsigma": 0.8137142072162029,
    "filter.tau": 0.003622173309134952,
    "fuzzy.width": 1.1146311092565082,
    "controller.sample_period": 1e-3,
    "sensor.resolution": 2 * math.pi / 65536,
    "sensor.noise_std": 1e-4,
    "sensor.y_bias": 1e-4,
}

PRESETS = {
    "paper": paper_settings,
    "consistent": consistent_settings,
    "designed": designed_settings,
    "robust": robust_settings,
    "deployable": deployable_settings,
}


def preset(name: str) -> Settings:
    """Return the named preset.

    Parameters
    ----------
    name : str
        ``"paper"``, ``"consistent"``, ``"designed"`` or ``"robust"`` (the keys of ``PRESETS``).

    Returns
    -------
    Settings
        The preset's settings.

    Raises
    ------
    SettingsError
        For an unknown name (with a "did you mean").
    """
    if name not in PRESETS:
        raise SettingsError(f"preset = {name!r}: unknown; {_did_you_mean(name, list(PRESETS))}")
    return PRESETS[name]()


# --------------------------------------------------------------------------- TOML


def _flatten(d: dict[str, Any], where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for section, table in d.items():
        if section == "preset":
            out["preset"] = table
            continue
        if section not in SECTIONS:
            raise SettingsError(
                f"{where}: unknown section [{section}]; {_did_you_mean(section, ['preset', *SECTIONS])}"
            )
        if not isinstance(table, dict):
            raise SettingsError(f"{where}: [{section}] must be a table of settings")
        for key, value in table.items():
            out[f"{section}.{key}"] = value
    return out


MAX_SETTINGS_BYTES = 1 << 20  # a settings file is a few kB; this bounds reading /dev/zero or a wrong file


def read_settings_text(path: str | Path) -> str:
    """The text of a settings file, or a one-line SettingsError saying why it cannot be one.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        Its UTF-8 text.

    Raises
    ------
    SettingsError
        If the file is missing, a folder, unreadable, larger than ``MAX_SETTINGS_BYTES``,
        binary or not UTF-8.
    """
    path = Path(path)
    where = f"settings file {str(path)!r}"
    try:
        if path.is_dir():
            raise SettingsError(f"{where} is a folder: give a TOML file")
        with open(path, "rb") as fh:
            data = fh.read(MAX_SETTINGS_BYTES + 1)
    except FileNotFoundError:
        raise SettingsError(f"{where} not found") from None
    except OSError as exc:
        raise SettingsError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_SETTINGS_BYTES:
        raise SettingsError(f"{where} is larger than {MAX_SETTINGS_BYTES} bytes: not a settings file")
    if b"\x00" in data:
        raise SettingsError(f"{where} is binary: give a TOML text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SettingsError(f"{where} is not UTF-8 text (byte {exc.start}): save it as UTF-8") from None


def load_settings(path: str | Path) -> Settings:
    """Read a TOML settings file: ``preset = name`` plus tables that override it.

    Parameters
    ----------
    path : str or Path
        The TOML file (``preset`` defaults to ``"paper"``).

    Returns
    -------
    Settings
        The validated settings; :func:`save_settings` of them gives an equal object back.

    Raises
    ------
    SettingsError
        If the file cannot be read, is not valid TOML, or holds an unknown or invalid
        setting (the message starts with the file's name).
    """
    path = Path(path)
    text = read_settings_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path}: not valid TOML ({exc})") from None
    flat = _flatten(data, str(path))
    if not flat:
        raise SettingsError(
            f'{path}: sets nothing: give a base preset (preset = "designed", one of {", ".join(PRESETS)}) '
            "and the settings to change"
        )
    name = flat.pop("preset", "paper")
    if not isinstance(name, str):
        raise SettingsError(f"{path}: preset = {name!r}: must be a string")
    base = preset(name)
    try:
        return apply_overrides(base, flat)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def _toml_value(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_toml_value(x) for x in v]
    if isinstance(v, complex):
        if v.imag == 0:
            return v.real
        return f"{v.real!r}{'+' if v.imag >= 0 else '-'}{abs(v.imag)!r}j"
    return v


def settings_to_dict(s: Settings) -> dict[str, Any]:
    """Settings as a TOML-ready dict (None fields omitted, complex poles as strings).

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    dict
        ``{"preset": name, section: {key: value}}``.
    """
    out: dict[str, Any] = {"preset": s.preset}
    for section in SECTIONS:
        obj = getattr(s, section)
        out[section] = {
            f.name: _toml_value(getattr(obj, f.name)) for f in fields(obj) if getattr(obj, f.name) is not None
        }
    return out


def settings_to_toml(s: Settings) -> str:
    """The complete settings as TOML text; :func:`load_settings` of it gives back an equal object.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    str
        The TOML text.
    """
    import tomli_w

    return tomli_w.dumps(settings_to_dict(s))


def settings_hash(s: Settings) -> str:
    """SHA-256 of the settings' TOML text: the same for equal settings, recorded in every output.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    str
        The hex digest of :func:`settings_to_toml`.
    """
    import hashlib

    return hashlib.sha256(settings_to_toml(s).encode()).hexdigest()


def save_settings(s: Settings, path: str | Path) -> None:
    """Write the complete settings to TOML (atomically); :func:`load_settings` gives back an equal object.

    Parameters
    ----------
    s : Settings
        The settings.
    path : str or Path
        The file.
    """
    from .outputs import write_text

    write_text(path, settings_to_toml(s))


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``section.key=value`` from the CLI; the value is read as TOML, else a string.

    Parameters
    ----------
    text : str
        The argument of ``--set``.

    Returns
    -------
    key : str
        ``section.key`` (or ``preset``).
    value : object
        The value: TOML (numbers, lists, booleans, quoted strings), else the raw text.

    Raises
    ------
    SettingsError
        If ``text`` has no ``=`` or no key.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SettingsError(f"--set {text!r}: write it as section.key=value (e.g. controller.omega_n=300)")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def describe_schema() -> list[tuple[str, str, str, str, str]]:
    """Rows (setting, paper default, unit, source, meaning) of every setting, from the fields' metadata.

    Returns
    -------
    list of tuple of str
        One row per setting, in the order of the sections and their fields.
    """
    s = Settings()
    rows = []
    for section, cls in SECTIONS.items():
        for f in fields(cls):
            rows.append(
                (
                    f"{section}.{f.name}",
                    repr(_toml_value(getattr(getattr(s, section), f.name))),
                    f.metadata["unit"],
                    f.metadata["source"],
                    f.metadata["doc"],
                )
            )
    return rows


def settings_reference() -> str:
    """The settings reference page (docs/settings.md), generated from the settings' own metadata.

    ``tests/test_docs.py`` fails when the committed page differs: regenerate it with
    ``python scripts/settings_reference.py``.

    Returns
    -------
    str
        The page's Markdown.
    """

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    out = [
        "# Settings reference",
        "",
        "Generated from the settings' own metadata by `python scripts/settings_reference.py`; "
        "a test fails when this page is stale.",
        "",
        'A TOML file names its base preset (`preset = "designed"`) and overrides any field below in its '
        "section's table; the CLI takes `--config FILE` and any number of `--set section.key=value` (values "
        "are TOML). Source legend: *Table 1*, *Section 5* and equation numbers are the paper's; *[default]* "
        "is a value the paper never gives; *[design]* is an instrument the paper does not have (its paper "
        "value switches it off). The paper value is the `paper` preset's; `preset(name)` gives the others.",
        "",
    ]
    for section, cls in SECTIONS.items():
        out += [
            f"## `[{section}]`",
            "",
            " ".join((cls.__doc__ or "").split()),
            "",
            "| setting | paper value | unit | source | meaning |",
            "|---|---|---|---|---|",
        ]
        for name, value, unit, source, doc in describe_schema():
            if name.split(".")[0] == section:
                out.append(f"| `{name}` | {cell(value)} | {cell(unit)} | {source} | {cell(doc)} |")
        out.append("")
    return "\n".join(out)
