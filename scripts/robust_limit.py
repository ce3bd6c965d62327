"""How robust can a linear controller on the link encoder alone be? The deployable preset's limit.

The deployable preset tracks the nominal arm on the bench sensor but 2 of 200 arms drawn
within +-20 % (``scripts/montecarlo/deployable_spread0.2``). This study asks whether other
gains of the same structure, or one structural addition, would do better, on a linear
proxy of the loop that is fast enough to search:

* the arm linearised at the reference's offset (the Jacobian of the package's own
  ``plant`` Function at x1 = ``reference.offset``; gravity is the only nonlinearity), the
  dead zone as its mean slope (m_r + m_l) / 2 against the nominal inverse;
* the controller as ``controller.law = 'flatness'`` runs it, linearised: the observer (21)
  on the nominal model (``fuzzy.prior = 'nominal'``; the fuzzy corrections left out),
  u = u* - K (e) with e = (y - y_r, xh2 - s*2, ..., xh5 - s*5), and the flat feedforward
  (u*, s*) of the planned sinusoid (``reference.frequency``);
* per arm: the closed loop's eigenvalues, the steady error amplitude at the reference
  frequency, and the standard deviation of v caused by white sensor noise of
  ``sensor.noise_std`` sampled at ``controller.sample_period`` (the H2 norm from y-noise to v).

Part 1 checks the proxy against the committed Monte Carlo: for each of its 200 arms, the
proxy's stability against whether the nonlinear, sampled run kept the arm (RMS e < 1 rad).
Part 2 searches, with CMA-ES (the ``cmaes`` package that ``flexarm tune`` uses), the gains
of two structures for the largest share of drawn arms that the proxy says track:

* ``flatness``: the preset's structure, with any observer poles (|p| <= 40 rad/s) and any
  state-feedback poles (|p| <= 10 rad/s) placed on the nominal linearisation, complex pairs
  allowed (the preset's are five equal real poles each);
* ``flatness + internal model``: the same with an integrator and a resonator at the
  reference frequency on y - y_r (eight feedback poles), which makes the steady error zero
  for every arm the loop keeps stable (the internal-model principle).

Part 3 measures what bandwidth costs in noise. Part 4 asks what a measurement collocated
with the input would buy: a motor encoder on q2 beside the link's (the same sensor model),
with LQG gains (a Kalman observer on both channels, LQR feedback with the internal model;
CMA-ES over the weights), against the same LQG design on the link encoder alone. The study
also counts the drawn arms whose response at the reference frequency is turned by more than
90 degrees against the nominal's (their flexible mode on the other side of 1 rad/s).

An arm counts as tracked when the loop is stable with every pole left of -0.3 rad/s (the
start-up transient decays by e^-1.5 in the 5 s before the targets apply), the steady error
amplitude / sqrt 2 is <= the RMS target, and the noise in v is <= 50 V RMS (a sixth of the
steady |v| budget of 2 max |u*|). The result is a search, not a proof: it says what a
reasonable search found, and the proxy's agreement with the Monte Carlo says how far to
trust it.

Writes ``scripts/robust_limit.json`` and ``scripts/robust_limit.md``.
Usage: ``python scripts/robust_limit.py`` (about 10 minutes on two busy cores;
``--generations 5`` for a quick look).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.linalg as sl
import scipy.signal as ss
from cmaes import CMA

import flexarm_sym as fa
from flexarm_sym.design import gains_from_poles, input_gain_from_voltage
from flexarm_sym.model.plant import chain_scaling, plant
from flexarm_sym.simulation.montecarlo import draw

HERE = Path(__file__).resolve().parent
MC_STUDY = HERE / "montecarlo" / "deployable_spread0.2"
DECAY = 0.3  # rad/s: every closed-loop pole left of -DECAY (the transient decays by e^-1.5 in 5 s)
NOISE_V_RMS = 50.0  # V: the largest RMS of v caused by the sensor noise
OBSERVER_RADIUS, FEEDBACK_RADIUS = 40.0, 10.0  # rad/s: the largest pole magnitudes searched
TRADEOFF_BANDWIDTHS = (0.5, 1.0, 1.5, 2.0, 3.0)
C1 = np.array([1.0, 0.0, 0.0, 0.0, 0.0])


def linear_arm(s: fa.Settings, model: str) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``plant(model)`` at x = (offset, 0, offset, 0, 0), u = 0, in physical units."""
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")
    p = fa.parameter_vector(s)
    dx = plant(model)(x, u, p)
    jac = ca.Function("linear_arm", [x, u], [ca.jacobian(dx, x), ca.jacobian(dx, u)])
    x0 = [s.reference.offset, 0.0, s.reference.offset, 0.0, 0.0]
    A, B = jac(x0, 0.0)
    return np.array(A), np.array(B).ravel()


class Proxy:
    """The linearised flatness loop for the controller of settings ``s`` (its nominal model).

    ``measured``: the states the controller reads (0 = the link encoder, always first; 2 =
    a motor encoder on q2), each through a sensor like ``sensor.*`` (white noise of
    ``sensor.noise_std`` sampled at ``controller.sample_period``).
    """

    def __init__(self, s: fa.Settings, internal_model: bool, measured: tuple[int, ...] = (0,)):
        self.s, self.im = s, internal_model
        self.w = s.reference.frequency
        An, Bn = linear_arm(s, "nominal")
        self.T = np.array(chain_scaling()(fa.parameter_vector(s))).ravel()
        self.Ac = np.diag(self.T) @ An @ np.diag(1 / self.T)
        self.Bc = self.T * Bn
        assert measured[0] == 0, "the link encoder is the first channel"
        self.C = np.eye(5)[list(measured)]  # of the physical state
        self.Cc = self.C @ np.diag(1 / self.T)  # of the chain state
        # the flat feedforward of y_r = e^{jwt}: u* = 1 / G(jw), x* = (jw - A)^-1 B u*
        xs = np.linalg.solve(1j * self.w * np.eye(5) - An, Bn)
        self.u_star = 1 / (C1 @ xs)
        self.x_star = xs * self.u_star

    def gains(self, observer_poles, feedback_poles) -> tuple[np.ndarray, np.ndarray]:
        """Observer gains and feedback gains placed on the nominal linearisation."""
        L = ss.place_poles(self.Ac.T, C1[:, None], observer_poles).gain_matrix.T
        A, B = self._augmented()
        K = ss.place_poles(A, B[:, None], feedback_poles).gain_matrix.ravel()
        return L, K

    def _augmented(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the nominal chain with the internal model's states on y - y_r, if any."""
        if not self.im:
            return self.Ac, self.Bc
        A = np.block([[self.Ac, np.zeros((5, 3))], [np.outer([1.0, 0.0, 1.0], C1), self._resonator()]])
        return A, np.r_[self.Bc, 0.0, 0.0, 0.0]

    def lqg_gains(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Observer gains of a Kalman filter and feedback gains of an LQR, from log weights x.

        Kalman (the Riccati equation of the dual): process noise exp(x0) B B' (the model's
        errors act through the input) on the nominal chain, every measured channel's white
        noise of variance noise_std^2 Ts. LQR: weight exp(x1) on e1 (and, with the internal
        model, exp(x1 + x3) on the integrator and exp(x1 + x4) on the resonator's output),
        exp(x2) on u. A tiny identity keeps both Riccati equations well posed.
        """
        sigma, Ts = self.s.sensor.noise_std, self.s.controller.sample_period
        Qn = np.exp(x[0]) * np.outer(self.Bc, self.Bc) + 1e-10 * np.eye(5)
        Rn = sigma**2 * Ts * np.eye(len(self.C))
        L = sl.solve_continuous_are(self.Ac.T, self.Cc.T, Qn, Rn) @ self.Cc.T @ np.linalg.inv(Rn)
        A, B = self._augmented()
        q = np.zeros(len(B))
        q[0] = np.exp(x[1])
        if self.im:
            q[5], q[7] = np.exp(x[1] + x[3]), np.exp(x[1] + x[4])
        r_u = np.exp(x[2])
        Pc = sl.solve_continuous_are(A, B[:, None], np.diag(q) + 1e-9 * np.eye(len(B)), np.array([[r_u]]))
        return L, (B @ Pc) / r_u

    def response(self, arm: fa.Settings, model: str) -> complex:
        """y / u of ``arm``'s linearisation at the reference frequency (u after the dead zone's mean slope)."""
        A, B = linear_arm(arm, model)
        if model == "arm":
            B = B * 0.5 * (arm.dead_zone.m_r + arm.dead_zone.m_l) * arm.arm.input_gain_sign
        return complex(np.linalg.solve(1j * self.w * np.eye(5) - A, B)[0])

    def _resonator(self) -> np.ndarray:
        return np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -(self.w**2), 0.0]])

    def evaluate(self, arm: fa.Settings, L: np.ndarray, K: np.ndarray) -> dict:
        """Eigenvalues, steady error amplitude and the noise in v of the loop around ``arm``."""
        A, B = linear_arm(arm, "arm")
        B = B * 0.5 * (arm.dead_zone.m_r + arm.dead_zone.m_l) * arm.arm.input_gain_sign
        n_im = 3 if self.im else 0
        n = 10 + n_im
        # u = u* + K1 y_r + K2..5 s*2..5 - K1 y - K2..5 xh2..5 - K_eta eta
        u_z = np.zeros(n)
        u_z[:5] -= K[0] * C1
        u_z[6:10] -= K[1:5]
        u_z[10:] -= K[5:]
        M = np.zeros((n, n))
        M[:5, :5] = A
        M[:5] += np.outer(B, u_z)
        M[5:10, 5:10] = self.Ac - L @ self.Cc
        M[5:10, :5] += L @ self.C
        M[5:10] += np.outer(self.Bc, u_z)
        if self.im:
            M[10, :5] += C1
            M[12, :5] += C1
            M[10:13, 10:13] = self._resonator()
        lam = np.linalg.eigvals(M)
        out = {"max_real": float(lam.real.max())}
        if lam.real.max() >= 0:
            return out | {"error": float("inf"), "noise_v": float("inf")}
        # steady response to the feedforward of y_r = e^{jwt}
        s_star = self.T * self.x_star
        u_r = self.u_star + K[0] * 1.0 + K[1:5] @ s_star[1:]
        drive = np.zeros(n, complex)
        drive[:5] = B * u_r
        drive[5:10] = self.Bc * u_r
        if self.im:
            drive[10] = drive[12] = -1.0
        Z = np.linalg.solve(1j * self.w * np.eye(n) - M, drive)
        error = abs(C1 @ Z[:5] - 1.0)
        # white noise on each channel (std sigma, sampled at Ts: two-sided density sigma^2 Ts),
        # independent, enters where it is read: the observer's injection; the link's also in
        # e1 and the internal model
        sigma, Ts = self.s.sensor.noise_std, self.s.controller.sample_period
        variance = 0.0
        for channel in range(len(self.C)):
            g = np.zeros(n)
            g[5:10] = L[:, channel]
            if channel == 0:
                g[:5] = -B * K[0]
                g[5:10] -= self.Bc * K[0]
                if self.im:
                    g[10] = g[12] = 1.0
            W = sl.solve_continuous_lyapunov(M, -np.outer(g, g))
            variance += Ts * max(u_z @ W @ u_z, 0.0) + (K[0] ** 2 if channel == 0 else 0.0)
        noise_v = sigma * np.sqrt(variance)
        return out | {"error": float(error), "noise_v": float(noise_v)}


def tracks(m: dict, rms_target: float) -> bool:
    """The proxy's verdict: stable with margin DECAY, steady error and noise within bounds."""
    return m["max_real"] < -DECAY and m["error"] / np.sqrt(2) <= rms_target and m["noise_v"] <= NOISE_V_RMS


def missed(proxy: Proxy, arms: list, L: np.ndarray, K: np.ndarray, rms_target: float) -> float:
    """The searches' objective: a smooth penalty on the arms the gains miss or nearly miss (0 = all well inside).

    Each of :func:`tracks`' three conditions is a ratio that is 1 on its boundary (the
    slowest pole at -DECAY, the error at the target, the noise at its limit); an arm costs
    nothing while the worst ratio is below 1/2, up to 1/2 while it still tracks (so the
    search buys margin too, not only the share), and at most 1.5 (2 if unstable).
    """
    total = 0.0
    for arm in arms:
        m = proxy.evaluate(arm, L, K)
        if m["max_real"] >= 0:
            total += 2.0
            continue
        worst = max(
            2 + m["max_real"] / DECAY,  # 1 at -DECAY, 1/2 at -1.5 DECAY
            m["error"] / np.sqrt(2) / rms_target,
            m["noise_v"] / NOISE_V_RMS,
        )
        total += 0.0 if worst < 0.5 else min(worst - 0.5, 1.5)
    return total / len(arms)


def search_lqg(proxy: Proxy, arms: list, rms_target: float, generations: int, seed: int) -> dict:
    """CMA-ES over the log weights of :meth:`Proxy.lqg_gains`, the objective of :func:`search`."""

    def cost(x):
        try:
            return missed(proxy, arms, *proxy.lqg_gains(x), rms_target)
        except (ValueError, np.linalg.LinAlgError):
            return 10.0

    f, x = minimise(cost, np.array([10.0, 10.0, 0.0, 0.0, 0.0][: 5 if proxy.im else 3]), 3.0, generations, seed)
    return {"objective": f, "log_weights": [float(v) for v in x]}


def minimise(cost, x0: np.ndarray, sigma: float, generations: int, seed: int) -> tuple[float, np.ndarray]:
    """CMA-ES (16 a generation) from x0: the best (cost, x) it saw, x0 included."""
    opt = CMA(mean=x0, sigma=sigma, seed=seed, population_size=16)
    best = (cost(x0), x0)
    for _ in range(generations):
        told = []
        for _ in range(opt.population_size):
            x = opt.ask()
            f = cost(x)
            told.append((x, f))
            if f < best[0]:
                best = (f, x)
        opt.tell(told)
    return best


def poles(x: np.ndarray, n: int, radius: float) -> list[complex]:
    """n poles from x: pairs (log magnitude, logit damping) and a real one if n is odd."""
    out = []
    for k in range(n // 2):
        w = min(np.exp(x[2 * k]), radius)
        z = 1 / (1 + np.exp(-x[2 * k + 1]))
        out += [complex(-z * w, w * np.sqrt(1 - z * z)), complex(-z * w, -w * np.sqrt(1 - z * z))]
    if n % 2:
        out.append(-min(np.exp(x[n - 1]), radius))
    return out


def search(proxy: Proxy, arms: list, rms_target: float, generations: int, seed: int) -> dict:
    """CMA-ES over the pole patterns; the objective is a smooth count of missed arms."""
    n_fb = 8 if proxy.im else 5
    n_x = 2 * (n_fb // 2) + n_fb % 2

    def split(x):
        return poles(x[n_x:], 5, OBSERVER_RADIUS), poles(x[:n_x], n_fb, FEEDBACK_RADIUS)

    def cost(x):
        try:
            L, K = proxy.gains(*split(x))
        except (ValueError, np.linalg.LinAlgError):
            return 10.0
        return missed(proxy, arms, L, K, rms_target)

    x0 = []
    for k in range(n_fb // 2):
        x0 += [np.log(1.5 * (0.8 + 0.2 * k)), 0.3 + 0.4 * k]
    if n_fb % 2:
        x0 += [np.log(1.5)]
    x0 += [np.log(6.0), 0.5, np.log(6.0), 1.5, np.log(6.0)]
    f, x = minimise(cost, np.array(x0), 0.6, generations, seed)
    obs, fb = split(x)
    return {"objective": f, "observer_poles": obs, "feedback_poles": fb}


def share(proxy: Proxy, arms: list, L, K, rms_target: float) -> dict:
    """How many arms are stable and how many the proxy says track."""
    ms = [proxy.evaluate(a, L, K) for a in arms]
    return {
        "stable": sum(m["max_real"] < 0 for m in ms) / len(ms),
        "tracks": sum(tracks(m, rms_target) for m in ms) / len(ms),
        "median_noise_v": float(np.median([m["noise_v"] for m in ms if m["max_real"] < 0] or [np.inf])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--train", type=int, default=100, help="arms the search scores on")
    ap.add_argument("--test", type=int, default=200, help="held-out arms the result is counted on")
    args = ap.parse_args()
    base = fa.preset("deployable").replace({"montecarlo.n": 10_000, "montecarlo.spread": 0.2})
    rms_target = base.montecarlo.rms_target
    arms = [draw(base, i).settings for i in range(args.train + args.test)]
    train, test = arms[: args.train], arms[args.train :]

    # part 1: the proxy against the committed Monte Carlo (its samples are draws 0..199)
    plain = Proxy(base, internal_model=False)
    # the flatness law's gains: (k5, ..., k1) / nominal_b with prod (s + c_i) = s^5 + k1 s^4 + ...
    K_preset = np.array(gains_from_poles([-c for c in base.controller.c]))[::-1] / base.controller.nominal_b
    L_preset = np.array(gains_from_poles(base.observer.poles))[:, None]
    with open(MC_STUDY / "samples.csv", newline="") as f:
        kept = {int(r["index"]): float(r["rms_error"]) < 1.0 for r in csv.DictReader(f)}
    mc_base = base.replace({"montecarlo.n": len(kept)})
    table = {"stable_kept": 0, "stable_lost": 0, "unstable_kept": 0, "unstable_lost": 0}
    for i, was_kept in kept.items():
        m = plain.evaluate(draw(mc_base, i).settings, L_preset, K_preset)
        key = ("stable" if m["max_real"] < 0 else "unstable") + ("_kept" if was_kept else "_lost")
        table[key] += 1
    # what the drawn arms vary: the effective input gain b m against the nominal, and the
    # flexible mode (the fastest open-loop oscillation of the linearised arm)
    b_nominal = input_gain_from_voltage(base.arm, base.dead_zone)
    gain_ratio, mode, turned = [], [], []
    nominal_response = plain.response(base, "nominal")
    for a in test:
        gain_ratio.append(input_gain_from_voltage(a.arm, a.dead_zone) / b_nominal)
        mode.append(float(np.abs(np.linalg.eigvals(linear_arm(a, "arm")[0]).imag).max()))
        # the arm's response at the reference frequency against the nominal's: turned by more
        # than 90 degrees, the feedback that corrects the nominal's error pushes this arm's the
        # wrong way at that frequency
        turned.append(bool(abs(np.angle(plain.response(a, "arm") / nominal_response, deg=True)) > 90))
    results = {
        "arms": {
            "input_gain_ratio_p2.5_p97.5": [
                float(np.percentile(gain_ratio, 2.5)),
                float(np.percentile(gain_ratio, 97.5)),
            ],
            "flexible_mode_rad_s_min_max": [min(mode), max(mode)],
            "response_turned_share": sum(turned) / len(turned),
            "turned_with_mode_above_reference": int(
                sum(t and m > base.reference.frequency for t, m in zip(turned, mode))
            ),
            "nominal_mode_rad_s": float(np.abs(np.linalg.eigvals(linear_arm(base, "nominal")[0]).imag).max()),
            "preset_nominal_slowest_pole": plain.evaluate(base, L_preset, K_preset)["max_real"],
        },
        "validation": table | {"n": len(kept), "agree": (table["stable_kept"] + table["unstable_lost"]) / len(kept)},
        "preset": share(plain, test, L_preset, K_preset, rms_target),
    }
    # part 2: the searches
    for name, im in (("flatness", False), ("flatness_internal_model", True)):
        proxy = Proxy(base, internal_model=im)
        found = search(proxy, train, rms_target, args.generations, seed=1)
        L, K = proxy.gains(found["observer_poles"], found["feedback_poles"])
        results[name] = share(proxy, test, L, K, rms_target) | {
            "objective": found["objective"],
            "observer_poles": [[p.real, p.imag] for p in found["observer_poles"]],
            "feedback_poles": [[p.real, p.imag] for p in found["feedback_poles"]],
        }
    # part 4: a collocated measurement beside the link encoder, with LQG gains (Kalman observer
    # on every channel, LQR feedback with the internal model), against the link alone
    for name, measured in (("lqg_link", (0,)), ("lqg_link_motor", (0, 2))):
        proxy = Proxy(base, internal_model=True, measured=measured)
        found = search_lqg(proxy, train, rms_target, args.generations, seed=1)
        L, K = proxy.lqg_gains(np.array(found["log_weights"]))
        ms = [proxy.evaluate(a, L, K) for a in test]
        results[name] = (
            share(proxy, test, L, K, rms_target)
            | found
            | {
                "measured": list(measured),
                "misses": {
                    "unstable": sum(m["max_real"] >= 0 for m in ms) / len(ms),
                    "slow": sum(-DECAY <= m["max_real"] < 0 for m in ms) / len(ms),
                    "error": sum(m["max_real"] < 0 and m["error"] / np.sqrt(2) > rms_target for m in ms) / len(ms),
                    "noise": sum(m["max_real"] < 0 and m["noise_v"] > NOISE_V_RMS for m in ms) / len(ms),
                },
            }
        )
    # part 3: what bandwidth costs in noise: real poles spread over [w, 1.8 w] (feedback) and
    # [5 w, 9 w] (observer), with and without the internal model, counted without the noise limit
    results["tradeoff"] = []
    for w in TRADEOFF_BANDWIDTHS:
        for im in (False, True):
            proxy = Proxy(base, internal_model=im)
            n_fb = 8 if im else 5
            L, K = proxy.gains(list(-w * np.linspace(5, 9, 5)), list(-w * np.linspace(1, 1.8, n_fb)))
            ms = [proxy.evaluate(a, L, K) for a in test]
            stable = [m for m in ms if m["max_real"] < 0]
            results["tradeoff"].append(
                {
                    "bandwidth": w,
                    "internal_model": im,
                    "stable": len(stable) / len(ms),
                    "tracks_without_noise_limit": sum(
                        m["max_real"] < -DECAY and m["error"] / np.sqrt(2) <= rms_target for m in ms
                    )
                    / len(ms),
                    "median_noise_v": float(np.median([m["noise_v"] for m in stable])) if stable else float("inf"),
                }
            )
    results["tradeoff_best_tracks"] = max(t["tracks_without_noise_limit"] for t in results["tradeoff"])
    results["settings"] = {
        "decay": DECAY,
        "noise_v_rms": NOISE_V_RMS,
        "observer_radius": OBSERVER_RADIUS,
        "feedback_radius": FEEDBACK_RADIUS,
        "generations": args.generations,
        "train": args.train,
        "test": args.test,
    }
    (HERE / "robust_limit.json").write_text(json.dumps(results, indent=2) + "\n")
    (HERE / "robust_limit.md").write_text(report(results))
    print(report(results))


def report(r: dict) -> str:
    """The study's page."""
    v = r["validation"]

    def row(label, d):
        return f"| {label} | {d['stable']:.0%} | {d['tracks']:.0%} | {d['median_noise_v']:.3g} V |"

    def fmt(ps):
        return ", ".join(f"{a:.3g}{b:+.3g}j" if b else f"{a:.3g}" for a, b in ps)

    lines = [
        "# The deployable preset's limit: a linear proxy of the loop on the link encoder",
        "",
        "Written by `python scripts/robust_limit.py` (its docstring says what the proxy is).",
        "",
        f"The proxy against the committed Monte Carlo ({v['n']} arms within +-20 %, the bench sensor): "
        f"it calls {v['stable_kept']} arms stable that the nonlinear sampled run kept (RMS e < 1 rad), "
        f"{v['unstable_lost']} unstable that it lost, {v['unstable_kept']} unstable that it kept and "
        f"{v['stable_lost']} stable that it lost: it agrees on {v['agree']:.1%}.",
        "",
        f"The drawn arms: effective input gain b m {r['arms']['input_gain_ratio_p2.5_p97.5'][0]:.2f}-"
        f"{r['arms']['input_gain_ratio_p2.5_p97.5'][1]:.2f} x nominal (2.5-97.5 %), flexible mode "
        f"{r['arms']['flexible_mode_rad_s_min_max'][0]:.2f}-{r['arms']['flexible_mode_rad_s_min_max'][1]:.2f} rad/s. "
        f"At the reference frequency {100 * r['arms']['response_turned_share']:.1f} % of them respond "
        "turned by more than 90 degrees against the nominal arm; "
        f"{r['arms']['turned_with_mode_above_reference']} of these "
        f"{round(r['arms']['response_turned_share'] * r['settings']['test'])} "
        "have their flexible mode above the reference frequency, where the nominal's is at "
        f"{r['arms']['nominal_mode_rad_s']:.2f} rad/s. "
        "The preset's slowest closed-loop pole on the nominal arm "
        f"{r['arms']['preset_nominal_slowest_pole']:.2f} rad/s.",
        "",
        f"Share of {r['settings']['test']} held-out arms (+-20 %):",
        "",
        "| controller | stable | tracks (proxy) | median noise in v (stable arms) |",
        "|---|---|---|---|",
        row("deployable preset's gains", r["preset"]),
        row("flatness, gains searched", r["flatness"]),
        row("flatness + internal model, gains searched", r["flatness_internal_model"]),
        "",
        f"Tracks: every pole left of -{r['settings']['decay']} rad/s, the steady error at the reference "
        f"frequency within the RMS target, and at most {r['settings']['noise_v_rms']:.0f} V RMS of noise in v. "
        f"Searched: observer poles up to {r['settings']['observer_radius']:.0f} rad/s, feedback poles up to "
        f"{r['settings']['feedback_radius']:.0f} rad/s; CMA-ES, {r['settings']['generations']} generations of 16 on "
        f"{r['settings']['train']} other arms.",
        "",
        "What bandwidth costs: feedback poles spread over -w ... -1.8 w, observer poles over -5 w ... -9 w "
        "(real), counted without the noise limit:",
        "",
        "| w [rad/s] | internal model | stable | tracks (no noise limit) | median noise in v |",
        "|---|---|---|---|---|",
        *[
            f"| {t['bandwidth']:g} | {'yes' if t['internal_model'] else 'no'} | {t['stable']:.0%} | "
            f"{t['tracks_without_noise_limit']:.0%} | {t['median_noise_v']:.3g} V |"
            for t in r["tradeoff"]
        ],
        "",
        f"- flatness, best found: observer poles {fmt(r['flatness']['observer_poles'])}; "
        f"feedback poles {fmt(r['flatness']['feedback_poles'])}",
        f"- with internal model: observer poles {fmt(r['flatness_internal_model']['observer_poles'])}; "
        f"feedback poles {fmt(r['flatness_internal_model']['feedback_poles'])}",
        "",
        "A collocated measurement: a motor encoder on q2 beside the link's, with the same sensor "
        "(white noise of sensor.noise_std at the sample period), LQG gains (a Kalman observer on "
        "every channel, LQR feedback with the internal model; CMA-ES over the log weights, the "
        "same objective and arms), against the link encoder alone with the same design:",
        "",
        "| measured | stable | tracks (proxy) | median noise in v | unstable | stable but slower than -0.3/s | "
        "error over target | noise over limit |",
        "|---|---|---|---|---|---|---|---|",
        *[
            f"| {label} | {r[key]['stable']:.0%} | {r[key]['tracks']:.0%} | {r[key]['median_noise_v']:.3g} V | "
            f"{r[key]['misses']['unstable']:.0%} | {r[key]['misses']['slow']:.0%} | "
            f"{r[key]['misses']['error']:.0%} | {r[key]['misses']['noise']:.0%} |"
            for key, label in (("lqg_link", "link encoder"), ("lqg_link_motor", "link + motor encoder"))
        ],
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
