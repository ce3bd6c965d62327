"""The settings' fields: one frozen dataclass per TOML section, each field with its unit and source.

Each field's metadata carries ``unit``, ``source`` (Table 1, Section 5, [default] = chosen
here because the paper gives none, or [design] = a design instrument that the paper does
not have) and ``doc``. :class:`Settings` gathers the sections; :data:`SECTIONS` maps each
TOML section's name to its class. What a value may be is checked in
:mod:`~flexarm_sym.settings.validation`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any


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
    input enters with +1: the sign is the unknown the Nussbaum gain is for, unless the
    controller has learned it (``flexarm identify`` with ``probe.signs = 'both'``): a motor
    wired the other way round is Kt < 0 with Kb < 0 (both turn), and that nominal arm's
    input-output map is exactly the reversed actuator's.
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
    Kt: float | None = _f(None, "N m/A", "[design]", "motor torque constant, < 0 for a reversed motor (unset: arm.Kt)")
    Kb: float | None = _f(None, "V s/rad", "[design]", "back-emf constant, with Kt's sign (unset: arm.Kb)")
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
        "'flatness': v = DZ^-1(d (u* + u_fb)) of the nominal model (d = +1, or the start-up identifier's sign "
        "with controller.direction = 'identified'), with u* the flat inverse of the planned reference "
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
    simulation/montecarlo/drawing.py) independently and uniformly within +-spread of their configured values;
    the controller keeps its nominal model (the configured values, pinned), or with ``nominal =
    'arm'`` gets each sample's own arm, off by ``nominal_error``, or with ``nominal =
    'identified'`` the fit of a probe on it (``probe.*``). Disturbances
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
    nominal: str = _f(
        "pinned",
        "-",
        "[default]",
        "the controller's nominal model in each sample: 'pinned' (the configured values), 'arm' (the drawn "
        "arm's own, each off by a relative error of std nominal_error, as an identification would hand them over) "
        "or 'identified' (fitted to a simulated probe on the drawn arm, read by the sensor: probe.*)",
    )
    nominal_error: float = _f(
        0.0, "1", "[default]", "with nominal = 'arm': relative standard deviation of each nominal value's error"
    )
    c_method: str = _f(
        "adams",
        "-",
        "[default]",
        "the integrator of the continuous loop on the C fast path (--backend c), at simulation.rtol and atol: "
        "'adams' (Adams-Bashforth-Moulton PECE of variable step and order: on the designed study of 400 "
        "samples the Python path's verdicts, at 8.4 ms of C a sample against DP54's 19.9), 'dp54' "
        "(Dormand-Prince 5(4)) or 'dop853' (Dormand-Prince 8(5,3)); the sampled loop marches its RK4 "
        "substeps whatever this is",
    )


@dataclass(frozen=True)
class Probe:
    """The probe experiment and fit of ``flexarm identify`` (and ``montecarlo.nominal = 'identified'``).

    The arm rests in its hanging equilibrium; the probe v(t) = w(t) sum_k a_k sin(omega_k t +
    phi_k) (Schroeder phases phi_k = -pi k (k + 1) / n, the envelope w rising as
    min(1, t / ramp)^2) is held over periods of ``hold`` and the encoder (``sensor.*``) is
    read at the start of each. The fit is output error with a Gaussian prior on the log of
    each nominal value (the datasheet's values, std ``prior_std``), solved on growing
    horizons (the last 1/2^(stages-1), ..., 1/2, 1 of the record's length from its start),
    each started from the last, so that the flexible mode's phase error stays within the
    basin of the least-squares fit.
    """

    duration: float = _f(20.0, "s", "[design]", "length of the probe")
    hold: float = _f(0.01, "s", "[design]", "the probe's voltage is held, and y read, every hold seconds")
    frequencies: tuple[float, ...] = _f(
        (0.5, 0.7, 1.0), "rad/s", "[design]", "frequencies omega_k of the probe's sines (around the flexible mode)"
    )
    amplitudes: tuple[float, ...] = _f(
        (1.7, 2.7, 4.8),
        "V",
        "[design]",
        "amplitudes a_k, one per frequency (on Table 1's arm each moves the link by about 0.02 rad)",
    )
    ramp: float = _f(2.0, "s", "[design]", "rise time of the probe's envelope")
    prior_std: float = _f(
        0.1, "1", "[design]", "standard deviation of the prior on the log of each nominal value (the datasheet's)"
    )
    stages: int = _f(4, "1", "[design]", "growing horizons of the fit (the first covers 1/2^(stages-1) of the record)")
    noise_seed: int = _f(1, "1", "[design]", "seed of the sensor noise of a simulated probe (numpy's default_rng)")
    signs: str = _f(
        "known",
        "-",
        "[design]",
        "'known' (the actuator acts as designed, +1) or 'both' (fit either direction and keep the better: "
        "the probe decides a reversed actuator)",
    )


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
    "probe": Probe,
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
    probe: Probe = field(default_factory=Probe)

    def replace(self, overrides: dict[str, Any]) -> Settings:
        """Return a copy with ``{"section.key": value}`` overrides applied and validated.

        Parameters
        ----------
        overrides : dict
            ``{"section.key": value}`` (and optionally ``{"preset": name}``), as for
            :func:`~flexarm_sym.settings.overrides.apply_overrides`.

        Returns
        -------
        Settings
            The new settings (this object is frozen and stays as it is).

        Raises
        ------
        SettingsError
            For an unknown or invalid setting.
        """
        from .overrides import apply_overrides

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

    def with_nominal_model(self, values: dict[str, float]) -> Settings:
        """A copy whose nominal model takes ``values``, with the design constants that follow from it.

        ``controller.nominal_b`` and ``observer.input_gain``, where they equal the present
        nominal model's unit-chain input gain b = Kt K / (J1 J2 N L) (as the designed presets
        set them), become the new model's b; set otherwise, they are the user's and keep their
        magnitude, but take the new model's direction when ``values`` reverses the motor (Kt's
        sign): a chain gain of the other sign than the model's pushes the arm the wrong way.

        Parameters
        ----------
        values : dict
            ``{"J1": ..., "b_l": ...}``: nominal values by key (any subset of :data:`NOMINAL_SOURCE`).

        Returns
        -------
        Settings
            The copy, validated.
        """
        from ..formulas import unit_chain_input_gain

        changes: dict[str, Any] = {f"nominal.{key}": float(v) for key, v in values.items()}
        gain_keys = ("Kt", "K", "J1", "J2", "N", "L")
        before = unit_chain_input_gain(**{k: self.nominal_value(k) for k in gain_keys})
        after = unit_chain_input_gain(**{k: float(values.get(k, self.nominal_value(k))) for k in gain_keys})
        derived = {"controller.nominal_b": self.controller.nominal_b, "observer.input_gain": self.observer.input_gain}
        flip = math.copysign(1.0, after) != math.copysign(1.0, before)
        changes |= {
            key: after if math.isclose(value, before, rel_tol=1e-12) else -value if flip else value
            for key, value in derived.items()
        }
        return self.replace(changes)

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
