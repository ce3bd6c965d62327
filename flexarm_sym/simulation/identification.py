"""Identification: a probe experiment on the arm and a fit of the controller's nominal model.

The deployable controller tracks an arm it knows to about 0.5 % and loses most arms it
does not (``scripts/known_arm_study.md``). This module is how it comes to know its arm, as
on a bench:

1. :func:`probe_voltage` is the experiment: from rest in the hanging equilibrium, the sum
   of sines of ``probe.*`` (around the flexible mode, where the controller's reference
   lives) held every ``probe.hold`` seconds;
2. :func:`run_probe` simulates it on the true arm (``arm.*``, ``dead_zone.*``) read by the
   bench sensor (``sensor.*``), or a record comes from the bench (:func:`read_record`);
3. :func:`identify` fits the nominal values of
   :data:`~flexarm_sym.model.identification.IDENTIFIED` and the sensor's offset by output
   error (scipy's Levenberg-Marquardt on the sensitivities CasADi derives), with a
   Gaussian prior on each value's log around the configured nominal model, on growing
   horizons; and hands back settings whose nominal model is the fit.

Only the link angle is measured, so the record determines the arm's input-output map, not
each physical value: the prior keeps the rest where the datasheet put them, and the
standard errors say which values the probe did determine.
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from ..errors import SettingsError
from ..formulas import unit_chain_input_gain
from ..model.identification import IDENTIFIED, N_THETA, probe_prediction, rest_state
from ..model.parameters import parameter_names, parameter_vector
from ..model.sampled import plant_step, sensor
from ..settings import Settings
from ..settings.validation import MAX_PROBE_SAMPLES as MAX_SAMPLES
from .sampled import measurement_noise

RECORD_COLUMNS = ("t", "v", "y")  # s, V, rad
# With probe.signs = 'both', a direction whose fit costs this many times the other's is
# dropped (the wrong direction misses the 5-s horizon by ~1e3 times; the right ones of two
# records differ by their noise, a few per cent).
DECISIVE = 10.0
# A fit whose chain gain b has a standard error above this share of the prior's alone was
# hardly informed by the record (no motion, or a probe within the dead zone): it is refused
# rather than handed back as the prior (the default probe: 0.28 of the prior's; a reversed arm of
# tests/test_identification.py 0.64; a record of the arm at rest 1.0).
UNDETERMINED = 0.9
# A fit whose residual exceeds this many times the sensor's RMS does not explain its record
# (a right fit sits at 1.0: tests/test_identification.py).
MISFIT = 3.0
# Levenberg-Marquardt's evaluations per horizon: the right direction needs under 20 from the
# last horizon's fit, a wrong one can spend thousands before it is dropped.
MAX_EVALUATIONS = 200


@dataclass(frozen=True)
class ProbeRecord:
    """A probe's record: t_k = k h [s], the voltage v_k held over [t_k, t_k + h) [V], y_k read at t_k [rad]."""

    t: np.ndarray
    v: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found.

    ``values`` are the fitted nominal values (by key), ``prior`` the configured ones,
    ``relative_std`` each value's standard error from the Gauss-Newton covariance (of its
    log, so a relative error; ~``probe.prior_std`` means the record did not determine it),
    ``offset`` the sensor's offset [rad], ``residual_rms`` the RMS of measured minus fitted
    y [rad], ``noise_rms`` what the sensor alone would give, ``input_gain`` the chain's
    input gain b = Kt K / (J1 J2 N L) of the fit with ``input_gain_relative_std`` its
    standard error (the combination the controller divides by), ``sign`` the actuator's
    direction (+1 as designed, -1 reversed: Kt and Kb < 0 in ``values``) with
    ``sign_cost_ratio`` the other direction's cost over this one's on the horizon where it
    was dropped
    (None unless ``probe.signs = 'both'``), ``stages`` one entry per
    horizon, ``fitted`` the fit's y over the whole record [rad], and ``settings`` the input
    settings with the fit as their nominal model.
    """

    values: dict[str, float]
    prior: dict[str, float]
    relative_std: dict[str, float]
    offset: float
    residual_rms: float
    noise_rms: float
    input_gain: float
    input_gain_relative_std: float
    sign: float
    sign_cost_ratio: float | None
    stages: list[dict[str, Any]]
    fitted: np.ndarray
    settings: Settings

    @property
    def misfit(self) -> float:
        """The residual in units of the sensor's RMS (floored at 1e-9 rad, a sensor without noise or counts)."""
        return self.residual_rms / max(self.noise_rms, 1e-9)

    def to_dict(self) -> dict[str, Any]:
        """The result as plain data (identification.json).

        Returns
        -------
        dict
            Everything but ``fitted`` and ``settings``, with each value's relative change from its prior.
        """
        return {
            "values": self.values,
            "prior": self.prior,
            "relative_change": {k: abs(self.values[k] / self.prior[k]) - 1 for k in self.values},
            "relative_std": self.relative_std,
            "offset_rad": self.offset,
            "residual_rms_rad": self.residual_rms,
            "sensor_noise_rms_rad": self.noise_rms,
            "input_gain_b": self.input_gain,
            "input_gain_b_relative_std": self.input_gain_relative_std,
            "input_sign": self.sign,
            "sign_cost_ratio": self.sign_cost_ratio,
            "stages": self.stages,
        }


def probe_voltage(s: Settings) -> tuple[np.ndarray, np.ndarray]:
    """The probe: v(t_k) = w(t_k) sum_j a_j sin(omega_j t_k + phi_j) at t_k = k h.

    Schroeder's phases phi_j = -pi j (j + 1) / n keep the sum's peak near its RMS; the
    envelope w(t) = min(1, t / ramp)^2 starts it without a step.

    Parameters
    ----------
    s : Settings
        ``probe.*``.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        t [s] and v [V], ``round(duration / hold)`` samples.
    """
    pr = s.probe
    n = int(round(pr.duration / pr.hold))
    t = np.arange(n) * pr.hold
    w, a = np.asarray(pr.frequencies), np.asarray(pr.amplitudes)
    j = np.arange(len(w))
    phase = -np.pi * j * (j + 1) / len(w)
    envelope = np.minimum(1.0, t / pr.ramp) ** 2 if pr.ramp > 0 else np.ones(n)
    return t, envelope * (a[:, None] * np.sin(w[:, None] * t[None, :] + phase[:, None])).sum(axis=0)


def run_probe(s: Settings, noise_seed: int | None = None) -> ProbeRecord:
    """The probe simulated on the true arm and read by the sensor.

    The arm (``arm.*``, ``dead_zone.*``) starts at rest in its hanging equilibrium and moves
    under each v_k for h by RK4 substeps of at most ``simulation.fixed_step``
    (:func:`~flexarm_sym.model.sampled.plant_step`); y_k is
    :func:`~flexarm_sym.model.sampled.sensor` of x1(t_k) with ``sensor.noise_std`` white
    noise from ``default_rng(noise_seed)``.

    Parameters
    ----------
    s : Settings
        The arm, the sensor and ``probe.*``.
    noise_seed : int, optional
        Default ``probe.noise_seed``.

    Returns
    -------
    ProbeRecord
        The record.

    Raises
    ------
    SettingsError
        If the simulated arm leaves the finite range (the probe's amplitudes far too large).
    """
    t, v = probe_voltage(s)
    n, h = len(t), s.probe.hold
    substeps = max(1, math.ceil(h / s.simulation.fixed_step - 1e-9))
    p = parameter_vector(s)
    x, vk = ca.SX.sym("x", 5), ca.SX.sym("v")
    xn = x
    step = plant_step()
    for _ in range(substeps):
        xn = step(0, xn, vk, p, h / substeps)
    period = ca.Function("probe_period", [x, vk], [xn])
    x0 = np.array(rest_state(s.arm.N), dtype=float)
    states = np.array(period.mapaccum(n - 1)(x0, v[:-1]))
    x1 = np.concatenate([[x0[0]], states[0]])
    noise = measurement_noise(s, n, s.probe.noise_seed if noise_seed is None else noise_seed)
    y = np.array(sensor().map(n)(x1, noise, p)).ravel()
    if not np.all(np.isfinite(y)):
        raise SettingsError("probe.amplitudes: the simulated probe left the finite range; lower the amplitudes")
    return ProbeRecord(t=t, v=v, y=y)


def sensor_noise_rms(s: Settings) -> float:
    """The RMS the sensor adds to y: sqrt(noise_std^2 + resolution^2 / 12) (white noise, then counts).

    Parameters
    ----------
    s : Settings
        ``sensor.*``.

    Returns
    -------
    float
        The RMS [rad].
    """
    return math.sqrt(s.sensor.noise_std**2 + s.sensor.resolution**2 / 12)


def identify(s: Settings, record: ProbeRecord) -> Identification:
    """Fit the nominal model to a probe's record.

    Minimises sum_k ((y_k - yhat_k(theta)) / sigma)^2 + sum_j (theta_j / prior_std)^2 with
    yhat of :func:`~flexarm_sym.model.identification.probe_prediction` (value_j = prior_j
    exp(theta_j), the prior being ``s``'s nominal model) and sigma the sensor's RMS
    (:func:`sensor_noise_rms`, at least 1e-9 rad); on the first 1/2^(stages-1), ..., 1/2, 1
    of the record in turn, each fit started from the last. With ``probe.signs = 'both'``
    the fit is made in either direction of the actuator and the one with the lower cost
    is kept.

    Parameters
    ----------
    s : Settings
        The prior (the nominal model), the sensor and ``probe.*``.
    record : ProbeRecord
        The probe's record, at ``probe.hold``.

    Returns
    -------
    Identification
        The fit, and ``s`` with it as the nominal model.

    Raises
    ------
    SettingsError
        If the record does not fit the probe's settings.
    """
    pr = s.probe
    n = len(record.y)
    if not 10 <= n <= MAX_SAMPLES or len(record.v) != n:
        raise SettingsError(f"the probe record has {n} rows: it needs 10 to {MAX_SAMPLES}, each with t, v and y")
    if not (np.all(np.isfinite(record.v)) and np.all(np.isfinite(record.y))):
        raise SettingsError("the probe record: every v and y must be finite")
    prior = {key: s.nominal_value(key) for key in IDENTIFIED}
    # the prior's direction is Kt's sign (a reversed motor, Kt and Kb < 0); the fit scales magnitudes
    design_sign = 1.0 if prior["Kt"] > 0 else -1.0
    p = parameter_vector(s)
    index = {name: i for i, name in enumerate(parameter_names())}
    for key in ("Kt", "Kb"):
        p[index[f"nominal.{key}"]] = abs(prior[key])
    sigma = max(sensor_noise_rms(s), 1e-9)
    start = np.zeros(N_THETA)
    start[-1] = record.y[0] - rest_state(s.nominal_value("N"))[0]
    if abs(start[-1]) > 2 * math.pi:
        raise SettingsError(
            f"the probe record: y starts at {record.y[0]:.6g}, {start[-1]:.3g} rad from the hanging rest q1 = -pi/2 "
            "the probe starts from: y must be the link angle in rad (not degrees or counts), read from rest"
        )
    signs = [design_sign] if pr.signs == "known" else [design_sign, -design_sign]
    # Both directions are fitted horizon by horizon, and one is dropped once its cost is
    # DECISIVE times the other's: early in the probe the arm has hardly moved (y grows like
    # t^5 from rest) and either fits; by the second horizon the wrong one misses by far.
    alive: dict[float, tuple[np.ndarray, list[dict[str, Any]], Any, Any]] = {
        sign: (start, [], None, None) for sign in signs
    }
    dropped: list[float] = []
    for k in range(pr.stages):
        m = max(10, math.ceil(n / 2 ** (pr.stages - 1 - k)))
        for sign, (theta, stages, _, _) in alive.items():
            try:
                theta, stage, evaluate, jac = _fit_horizon(record, m, theta, sign, p, sigma, pr)
            except (ValueError, np.linalg.LinAlgError):  # scipy refuses non-finite residuals
                theta = np.full(N_THETA, np.nan)
            if not (
                np.all(np.isfinite(theta))
                and np.all(np.isfinite(jac))
                and math.isfinite(stage["cost"])
                and math.isfinite(stage["residual_rms_rad"])
            ):
                raise SettingsError(
                    "the probe record: the fit of the nominal model left the finite range on its first "
                    f"{m * pr.hold:g} s (the arm moved far beyond what the model can follow): check that v is in V "
                    "and y in rad, "
                    "or lower probe.amplitudes"
                )
            alive[sign] = (theta, [*stages, stage], evaluate, jac)
        least = min(entry[1][-1]["cost"] for entry in alive.values())
        dropped += [entry[1][-1]["cost"] / least for entry in alive.values() if entry[1][-1]["cost"] > DECISIVE * least]
        alive = {sg: entry for sg, entry in alive.items() if entry[1][-1]["cost"] <= DECISIVE * least}
    if len(alive) > 1:
        costs = sorted(entry[1][-1]["cost"] for entry in alive.values())
        raise SettingsError(
            f"probe.signs = 'both': the record does not decide the actuator's direction (the two fits' costs "
            f"{costs[0]:.4g} and {costs[1]:.4g} are within {DECISIVE:g} times): the probe hardly moves the arm "
            "beyond the sensor's noise; raise probe.amplitudes or probe.duration, or set probe.signs = 'known'"
        )
    sign = min(alive, key=lambda sg: alive[sg][1][-1]["cost"])
    theta, stages, evaluate, jac = alive[sign]
    # (J'J)^-1 as V S^-2 V' from J's SVD: positive semi-definite by construction (pinv(J'J) squares
    # J's condition and can give a variance < 0, then a NaN standard error); the prior's rows make
    # J of full column rank
    _, singular, vt = np.linalg.svd(jac, full_matrices=False)
    covariance = (vt.T / singular**2) @ vt
    values = {key: prior[key] * float(np.exp(theta[j])) for j, key in enumerate(IDENTIFIED)}
    values |= {key: abs(values[key]) * sign for key in ("Kt", "Kb")}
    std = {key: float(np.sqrt(covariance[j, j])) for j, key in enumerate(IDENTIFIED)}
    # log |b| = log |Kt| + log K - log J1 - log J2 - log N - log L, N known
    direction = np.array(
        [{"Kt": 1.0, "K": 1.0, "J1": -1.0, "J2": -1.0, "L": -1.0}.get(k, 0.0) for k in IDENTIFIED] + [0]
    )
    gain_std = float(np.sqrt(direction @ covariance @ direction))
    prior_gain_std = float(np.sqrt(direction @ direction)) * pr.prior_std  # what the prior alone gives
    if gain_std > UNDETERMINED * prior_gain_std:
        misfit = stages[-1]["residual_rms_rad"] / sigma  # sigma >= 1e-9 rad: a sensor without noise or counts
        why = (
            f"the fit misses y by {misfit:.3g} times the sensor's RMS: is the actuator reversed? set probe.signs = "
            "'both'; or the record is not of this arm"
            if misfit > MISFIT
            else "the arm hardly moved, or the probe stays in the dead zone: raise probe.amplitudes or probe.duration"
        )
        raise SettingsError(
            f"the probe record does not determine the nominal model: its chain gain b is known to +-"
            f"{100 * gain_std:.3g} %, the prior alone to +-{100 * prior_gain_std:.3g} % ({why})"
        )
    gain = unit_chain_input_gain(**{k: values.get(k, s.nominal_value(k)) for k in ("Kt", "K", "J1", "J2", "N", "L")})
    return Identification(
        values=values,
        prior=prior,
        relative_std=std,
        offset=float(theta[-1]),
        residual_rms=stages[-1]["residual_rms_rad"],
        noise_rms=sensor_noise_rms(s),
        input_gain=gain,
        input_gain_relative_std=gain_std,
        sign=sign,
        sign_cost_ratio=dropped[0] if dropped else None,
        stages=stages,
        fitted=evaluate(theta)[0],
        settings=s.with_nominal_model(values),
    )


def _fit_horizon(
    record: ProbeRecord, m: int, theta: np.ndarray, sign: float, p: np.ndarray, sigma: float, pr: Any
) -> tuple[np.ndarray, dict[str, Any], Any, np.ndarray]:
    """One Levenberg-Marquardt fit on the first m samples: (theta, the stage's entry, the model, its Jacobian)."""
    predict = probe_prediction(m)
    v, y = record.v[:m], record.y[:m]
    prior_rows = np.hstack([np.eye(N_THETA - 1), np.zeros((N_THETA - 1, 1))]) / pr.prior_std
    last: dict[str, Any] = {}

    def evaluate(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # least_squares asks for the residuals and then the Jacobian at the same theta: one march gives both
        if last.get("theta") is None or not np.array_equal(last["theta"], th):
            yhat, dy = predict(th, v, sign, p, pr.hold)
            last.update(theta=th.copy(), yhat=np.array(yhat).ravel(), dy=np.array(dy))
        return last["yhat"], last["dy"]

    def residuals(th: np.ndarray) -> np.ndarray:
        return np.concatenate([(evaluate(th)[0] - y) / sigma, th[:-1] / pr.prior_std])

    def jacobian(th: np.ndarray) -> np.ndarray:
        return np.vstack([evaluate(th)[1] / sigma, prior_rows])

    # a record far beyond the model overflows; the caller refuses the non-finite fit, one line and no warnings
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        fit = least_squares(
            residuals, theta, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=MAX_EVALUATIONS
        )
        rms = float(np.sqrt(np.mean(fit.fun[:m] ** 2)) * sigma)
    stage = {"horizon_s": m * pr.hold, "residual_rms_rad": rms, "cost": float(fit.cost), "evaluations": int(fit.nfev)}
    return fit.x, stage, evaluate, fit.jac


def identified_nominal(s: Settings, noise_seed: int | None = None) -> Settings:
    """``s`` with its nominal model identified by a simulated probe on its own arm.

    Parameters
    ----------
    s : Settings
        The arm, the sensor, the prior (nominal model) and ``probe.*``.
    noise_seed : int, optional
        The probe's sensor noise (default ``probe.noise_seed``).

    Returns
    -------
    Settings
        :attr:`Identification.settings` of :func:`identify` on :func:`run_probe`.
    """
    return identify(s, run_probe(s, noise_seed)).settings


def write_record(record: ProbeRecord, path: Path) -> Path:
    """Write a record as CSV with the header t,v,y (s, V, rad), 17 significant digits.

    Parameters
    ----------
    record : ProbeRecord
        The record.
    path : Path
        Where.

    Returns
    -------
    Path
        ``path``.
    """
    from ..outputs import write_text

    lines = [",".join(RECORD_COLUMNS)]
    lines += [f"{t:.17g},{v:.17g},{y:.17g}" for t, v, y in zip(record.t, record.v, record.y)]
    return write_text(path, "\n".join(lines) + "\n")


def read_record(path: str | Path, hold: float) -> ProbeRecord:
    """Read a bench record: CSV with columns t, v, y (s, V, rad), t_k = k ``probe.hold``.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    hold : float
        ``probe.hold`` [s], which the times must follow.

    Returns
    -------
    ProbeRecord
        The record.

    Raises
    ------
    SettingsError
        For a missing or malformed file, one line naming what is wrong.
    """
    path = Path(path)
    name = f"--record {str(path)!r}"
    rows: list[list[float]] = []
    try:
        # utf-8-sig: a spreadsheet's byte-order mark is not part of the header
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None or [c.strip().lower() for c in header] != list(RECORD_COLUMNS):
                found = ",".join(header or [])[:40]
                raise SettingsError(f"{name}: the first line must be the header t,v,y, not {found!r}")
            for r in reader:
                if not any(c.strip() for c in r):
                    continue  # blank lines
                if len(r) != len(RECORD_COLUMNS):
                    raise SettingsError(
                        f"{name}: line {reader.line_num} has {len(r)} fields; every row must be three numbers t,v,y"
                    )
                try:
                    rows.append([float(c) for c in r])
                except ValueError:
                    raise SettingsError(
                        f"{name}: line {reader.line_num} is not three numbers ({','.join(r)[:40]!r}); every row "
                        "must be three numbers t,v,y"
                    ) from None
                if len(rows) > MAX_SAMPLES:
                    raise SettingsError(f"{name}: more than {MAX_SAMPLES} rows; fit at most {MAX_SAMPLES} samples")
    except OSError as exc:
        raise SettingsError(f"{name}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SettingsError(f"{name}: not a text CSV file (UTF-8)") from None
    except csv.Error as exc:
        raise SettingsError(f"{name}: not a CSV file t,v,y ({exc})") from None
    data = np.array(rows, dtype=float).reshape(-1, len(RECORD_COLUMNS))
    if data.shape[0] < 10:
        raise SettingsError(f"{name}: needs at least 10 rows of three numbers t,v,y, has {data.shape[0]}")
    if not np.all(np.isfinite(data)):
        k, j = np.argwhere(~np.isfinite(data))[0]
        raise SettingsError(
            f"{name}: every value must be finite ({RECORD_COLUMNS[j]} of data row {k + 1} is {data[k, j]})"
        )
    t = data[:, 0]
    expected = np.arange(len(t)) * hold
    off = np.abs(t - expected) > 1e-6 * max(hold, 1e-9) + 1e-9
    if np.any(off):
        k = int(np.argmax(off))
        raise SettingsError(
            f"{name}: the times must be k probe.hold = k {hold:g} s from 0 (data row {k + 1} has t = {t[k]:.9g}, "
            f"not {expected[k]:.9g}; set probe.hold to the record's period, and t = 0 at its first row)"
        )
    return ProbeRecord(t=t, v=data[:, 1], y=data[:, 2])


__all__ = [
    "Identification",
    "ProbeRecord",
    "RECORD_COLUMNS",
    "identified_nominal",
    "identify",
    "probe_voltage",
    "read_record",
    "run_probe",
    "sensor_noise_rms",
    "write_record",
]
