"""Validation: one small validator per section, each raising a one-line SettingsError.

:func:`validate` runs the validators in a fixed order (the first bad setting is the one
reported); each names the setting, the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import fields
from typing import Any

from ..errors import DesignError, SettingsError
from ..formulas import gains_from_poles
from .coercion import _coerce
from .schema import _NOMINAL_POSITIVE, NOMINAL_SOURCE, SECTIONS, Settings, Simulation

# The sign identifier's ranges: (scale / e)^2 must stay representable for errors up to
# simulation.state_limit, and an evidence time outside these is no start-up decision.
IDENTIFICATION_RANGES = {
    "identification_scale": (1e-9, 1.0, "rad"),
    "identification_evidence": (1e-6, 10.0, "s"),
}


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


def _check_types(s: Settings, sections: Iterable[str] = SECTIONS) -> None:
    """Each section of the right class, each field of the right type and length: what TOML
    loading checks, also for settings built directly as dataclasses."""
    if not isinstance(s, Settings):
        raise SettingsError(f"settings: must be a flexarm_sym.Settings, got {type(s).__name__}")
    for section in sections:
        cls = SECTIONS[section]
        obj = getattr(s, section)
        if not isinstance(obj, cls):
            raise SettingsError(
                f"settings.{section}: must be a flexarm_sym.settings.{cls.__name__}, got {type(obj).__name__}"
            )
        for f in fields(cls):
            _coerce(section, f.name, getattr(obj, f.name))


def _check_preset(s: Settings) -> None:
    from .presets import PRESETS

    _check(isinstance(s.preset, str) and s.preset in PRESETS, "preset", s.preset, f"one of {', '.join(PRESETS)}")


def _check_arm(s: Settings) -> None:
    a = s.arm
    for key in ("J1", "J2", "K", "N", "Kt", "R", "L"):
        v = getattr(a, key)
        _check(math.isfinite(v) and v > 0, f"arm.{key}", v, "a finite number > 0")
    for key in ("F1", "F2", "m", "g", "d", "Kb"):
        v = getattr(a, key)
        _check(math.isfinite(v) and v >= 0, f"arm.{key}", v, "a finite number >= 0")
    _check(a.input_gain_sign in (1.0, -1.0), "arm.input_gain_sign", a.input_gain_sign, "+1 or -1")


def _check_dead_zone(s: Settings) -> None:
    dz = s.dead_zone
    _check(dz.b_r > 0 and math.isfinite(dz.b_r), "dead_zone.b_r", dz.b_r, "> 0 (b_l < 0 < b_r)")
    _check(dz.b_l < 0 and math.isfinite(dz.b_l), "dead_zone.b_l", dz.b_l, "< 0 (b_l < 0 < b_r)")
    _check(dz.m_r > 0 and math.isfinite(dz.m_r), "dead_zone.m_r", dz.m_r, "a finite number > 0")
    _check(dz.m_l > 0 and math.isfinite(dz.m_l), "dead_zone.m_l", dz.m_l, "a finite number > 0")


def _check_nominal(s: Settings) -> None:
    for key in NOMINAL_SOURCE:
        v = getattr(s.nominal, key)
        if v is None:
            continue
        unset = f"or unset for {NOMINAL_SOURCE[key]}.{key}"
        if key == "b_l":
            _check(math.isfinite(v) and v < 0, "nominal.b_l", v, f"< 0 (b_l < 0 < b_r), {unset}")
        elif key == "Kt":
            _check(
                math.isfinite(v) and v != 0, "nominal.Kt", v, f"finite and non-zero (< 0: a reversed motor), {unset}"
            )
        elif key == "Kb":
            kt = s.nominal_value("Kt")
            _check(
                math.isfinite(v) and v * kt >= 0,
                "nominal.Kb",
                v,
                f"finite, with the sign of nominal.Kt = {kt!r} (a reversed motor turns both), {unset}",
            )
        elif key in _NOMINAL_POSITIVE:
            _check(math.isfinite(v) and v > 0, f"nominal.{key}", v, f"a finite number > 0, {unset}")
        else:
            _check(math.isfinite(v) and v >= 0, f"nominal.{key}", v, f"a finite number >= 0, {unset}")


def _check_observer_poles(poles: tuple[complex, ...]) -> None:
    for i, v in enumerate(poles):
        _check(math.isfinite(v.real) and math.isfinite(v.imag), f"observer.poles[{i}]", v, "finite")
        # poles are placed to design a Hurwitz observer; a non-Hurwitz one is studied through observer.k
        _check(
            v.real < 0,
            f"observer.poles[{i}]",
            v,
            "in the open left half-plane (real part < 0); to study a non-Hurwitz observer give observer.k",
        )
    try:
        gains = gains_from_poles(poles)
    except DesignError as exc:
        raise SettingsError(str(exc)) from None
    _check(
        all(math.isfinite(g) for g in gains),
        "observer.poles",
        poles,
        "poles whose placed gains k1..k5 are finite (|pole|^5 below 1.8e308)",
    )


def _check_observer(s: Settings) -> None:
    o = s.observer
    if o.k is None and o.poles is None:
        raise SettingsError("observer: neither k nor poles is given: give observer.k = [k1..k5] or observer.poles")
    if o.k is not None and o.poles is not None:
        raise SettingsError("observer.k and observer.poles are both given: give one (gains, or poles to place)")
    if o.k is not None:
        for i, v in enumerate(o.k):
            _check(math.isfinite(v), f"observer.k[{i}]", v, "finite")
    if o.poles is not None:
        _check_observer_poles(o.poles)
    _check(
        math.isfinite(o.input_gain) and o.input_gain != 0, "observer.input_gain", o.input_gain, "finite and non-zero"
    )


def _check_controller(s: Settings) -> None:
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
    _check(
        math.isfinite(c.nominal_b) and c.nominal_b != 0,
        "controller.nominal_b",
        c.nominal_b,
        "finite and non-zero (< 0 for a motor known to be reversed)",
    )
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


def _check_fuzzy(s: Settings) -> None:
    for i, v in enumerate(s.fuzzy.centres):
        _check(math.isfinite(v), f"fuzzy.centres[{i}]", v, "finite")
    _check(math.isfinite(s.fuzzy.width) and s.fuzzy.width > 0, "fuzzy.width", s.fuzzy.width, "a finite number > 0")


def _check_filter(s: Settings) -> None:
    _check(math.isfinite(s.filter.tau) and s.filter.tau > 0, "filter.tau", s.filter.tau, "a finite number > 0")


def _check_reference(s: Settings) -> None:
    ref = s.reference
    for key in ("amplitude", "frequency", "phase", "offset"):
        v = getattr(ref, key)
        _check(math.isfinite(v), f"reference.{key}", v, "finite")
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
        math.isfinite(ref.transition_rate) and ref.transition_rate >= 0,
        "reference.transition_rate",
        ref.transition_rate,
        "a finite number >= 0 (0 = the paper's reference)",
    )


def _check_initial(s: Settings) -> None:
    for key in ("x", "xhat"):
        for i, v in enumerate(getattr(s.initial, key)):
            _check(math.isfinite(v), f"initial.{key}[{i}]", v, "finite")


def _check_simulation(s: Settings) -> None:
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


def _check_sensor(s: Settings) -> None:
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


def _check_montecarlo(s: Settings) -> None:
    mc = s.montecarlo
    _check(1 <= mc.n <= 10**7, "montecarlo.n", mc.n, "a whole number in [1, 1e7]")
    _check(0 <= mc.spread < 1, "montecarlo.spread", mc.spread, "in [0, 1) (a relative half-width)")
    _check(0 <= mc.seed < 2**63, "montecarlo.seed", mc.seed, "a whole number in [0, 2^63)")
    _check(0 <= mc.sign_flip_share <= 1, "montecarlo.sign_flip_share", mc.sign_flip_share, "in [0, 1]")
    _check(0 <= mc.nominal_error <= 0.5, "montecarlo.nominal_error", mc.nominal_error, "in [0, 0.5] (a relative std)")
    _check(
        mc.nominal_error == 0 or mc.nominal == "arm",
        "montecarlo.nominal_error",
        mc.nominal_error,
        "0 unless montecarlo.nominal = 'arm' (the pinned model has no error to draw)",
    )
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


#: The most samples a probe (probe.duration / probe.hold) or a bench record may have: the fit
#: marches the state and its sensitivity (85 numbers) per sample and keeps a Jacobian row of
#: each (~14 kB a sample in all, measured: 0.85 GB at 60000), so 1.4 GB at most.
MAX_PROBE_SAMPLES = 100_000


def _check_gain_direction(s: Settings) -> None:
    """controller.nominal_b with the nominal model's direction (nominal.Kt's sign: < 0 a reversed motor)."""
    kt = s.nominal_value("Kt")
    _check(
        math.copysign(1.0, s.controller.nominal_b) == math.copysign(1.0, kt),
        "controller.nominal_b",
        s.controller.nominal_b,
        f"of the sign of nominal.Kt = {kt!r} (the controller divides by the chain gain of its nominal model; "
        "a reversed motor is nominal.Kt, nominal.Kb and controller.nominal_b all < 0)",
    )


def _check_probe(s: Settings) -> None:
    pr = s.probe
    _check(math.isfinite(pr.hold) and 1e-4 <= pr.hold <= 1.0, "probe.hold", pr.hold, "in [1e-4, 1] [s]")
    _check(
        math.isfinite(pr.duration) and 10 * pr.hold <= pr.duration <= 600,
        "probe.duration",
        pr.duration,
        f"in [10 probe.hold, 600] [s] (probe.hold = {pr.hold!r})",
    )
    _check(
        round(pr.duration / pr.hold) <= MAX_PROBE_SAMPLES,
        "probe.duration",
        pr.duration,
        f"at most {MAX_PROBE_SAMPLES} probe.hold = {MAX_PROBE_SAMPLES * pr.hold:g} s [s] (each sample costs the fit "
        "~14 kB of memory; raise probe.hold or shorten the probe)",
    )
    _check(
        len(pr.amplitudes) == len(pr.frequencies),
        "probe.amplitudes",
        list(pr.amplitudes),
        f"one per probe.frequencies ({len(pr.frequencies)})",
    )
    for i, w in enumerate(pr.frequencies):
        limit = math.pi / pr.hold
        _check(
            math.isfinite(w) and 0 < w < limit,
            f"probe.frequencies[{i}]",
            w,
            f"in (0, pi / probe.hold = {limit:.4g}) [rad/s]",
        )
    for i, a in enumerate(pr.amplitudes):
        _check(math.isfinite(a) and a >= 0, f"probe.amplitudes[{i}]", a, "a finite amplitude >= 0 [V]")
    _check(any(a > 0 for a in pr.amplitudes), "probe.amplitudes", list(pr.amplitudes), "at least one > 0 [V]")
    _check(math.isfinite(pr.ramp) and 0 <= pr.ramp < pr.duration, "probe.ramp", pr.ramp, "in [0, probe.duration) [s]")
    _check(math.isfinite(pr.prior_std) and 0 < pr.prior_std <= 2, "probe.prior_std", pr.prior_std, "in (0, 2]")
    _check(1 <= pr.stages <= 10, "probe.stages", pr.stages, "a whole number in [1, 10]")
    _check(0 <= pr.noise_seed < 2**63, "probe.noise_seed", pr.noise_seed, "a whole number in [0, 2^63)")


def _check_stability(s: Settings) -> None:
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


#: The validators, in the order they run (the first setting that fails is the one reported),
#: each with the sections it reads: to change one rule, edit its section's validator. The
#: sections let :func:`revalidate` run only the validators a change can fail.
VALIDATORS: tuple[tuple[tuple[str, ...], Callable[[Settings], None]], ...] = (
    (("preset",), _check_preset),
    (("arm",), _check_arm),
    (("dead_zone",), _check_dead_zone),
    (("nominal",), _check_nominal),
    (("observer",), _check_observer),
    (("controller",), _check_controller),
    (("fuzzy",), _check_fuzzy),
    (("filter",), _check_filter),
    (("reference",), _check_reference),
    (("initial",), _check_initial),
    (("simulation",), _check_simulation),
    (("sensor",), _check_sensor),
    (("controller", "sensor", "simulation"), check_sampling),
    (("arm", "nominal", "controller"), _check_gain_direction),
    (("montecarlo",), _check_montecarlo),
    (("stability",), _check_stability),
    (("probe",), _check_probe),
)

_VALIDATED = "_validated"  # set on a Settings (frozen: it stays valid) once it passed every validator


def is_validated(s: Any) -> bool:
    """Whether ``s`` is a Settings that passed :func:`validate` (then nothing checks it again).

    A Settings is frozen all the way down, so one that passed stays valid; a copy made by
    ``dataclasses.replace`` is a new object and is checked again.

    Parameters
    ----------
    s : object
        Anything.

    Returns
    -------
    bool
        True for a validated Settings.
    """
    return isinstance(s, Settings) and s.__dict__.get(_VALIDATED, False) is True


def _run(s: Settings, sections: Iterable[str]) -> Settings:
    wanted = set(sections)
    _check_types(s, [k for k in SECTIONS if k in wanted])
    for reads, check in VALIDATORS:
        if wanted.intersection(reads):
            check(s)
    object.__setattr__(s, _VALIDATED, True)
    return s


def validate(s: Settings) -> Settings:
    """Check every setting's type and range, once: a Settings that passed is not checked again.

    The types first (for settings built directly as dataclasses), then :data:`VALIDATORS`
    in order, one per section.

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
    if is_validated(s):
        return s
    return _run(s, ["preset", *SECTIONS])


def revalidate(s: Settings, base: Settings, changed: Iterable[str]) -> Settings:
    """Validate ``s``, a copy of ``base`` with only the sections ``changed``, by the validators that read them.

    When ``base`` is validated, every validator that reads none of the changed sections
    would pass again; the others run in :data:`VALIDATORS`' order, so the error raised is
    the one :func:`validate` would raise. Otherwise this is :func:`validate`.

    Parameters
    ----------
    s : Settings
        The new settings.
    base : Settings
        The settings ``s`` was made from.
    changed : iterable of str
        The sections (or ``"preset"``) in which ``s`` differs from ``base``.

    Returns
    -------
    Settings
        ``s`` itself, when valid.

    Raises
    ------
    SettingsError
        As :func:`validate`.
    """
    if not is_validated(base):
        return validate(s)
    return _run(s, changed)
