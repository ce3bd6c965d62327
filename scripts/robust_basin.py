"""Why no sign search rescues the designed loop at 3 kV (issue 13): the timing argument.

Two measurements on the designed preset (v_max = 3 kV, limit compensation, cvodes):

1. **How soon y can tell the signs apart.** The same loop is run with the actuator as
   designed and reversed; the first time |y(+1) - y(-1)| exceeds 1e-4, 1e-3 and 1e-2 rad is
   the earliest any sign search driven by the measurement could know, and the reversed
   run's armature current x5 at that time is how far the wrong-signed start-up has pushed
   the arm by then.
2. **How far the loop recovers from.** The designed loop (actuator as designed) started from
   x(0) = (0.03, 0.01, 0, 0, i0) with the controller told that state (initial.xhat = x(0),
   the most generous case), for i0 bisected to the largest armature current from which it
   still meets the targets (RMS e <= 0.02 rad and max |e| <= 0.05 rad over [5, 20] s).

3. **Whether a gentler start exists.** Without the limit, the start-up peak max |v| of the
   designed structure over a grid of gains (c, observer poles, omega_n), with the RMS error
   each gives: a loop that started within 3 kV unclipped would give a sign search time.

If the current at the time the signs become distinguishable exceeds that basin, and no
gains that track start gently, a sign search that waits for evidence in y switches too late
for the loop it switches to.
Writes ``scripts/robust_basin.md``.

    python scripts/robust_basin.py [--out scripts/robust_basin.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import SLICES

RMS_TARGET, MAX_TARGET = 0.02, 0.05
GENTLE_GRID = {"c": (0.5, 1.0, 2.0), "poles": (-5.0, -10.0, -20.0), "omega_n": (30.0, 60.0)}
THRESHOLDS = (1e-4, 1e-3, 1e-2)
STEP_BUDGET = 3e5


def late_error(r) -> tuple[float, float]:
    """RMS and max of e = y - (sin t - 1) over [5 s, the end] on the output grid (nan if none)."""
    n = r.n_grid
    late = r.t[:n] >= 5
    e = (r.signals["y"] - (np.sin(r.t) - 1))[:n][late]
    return (float(np.sqrt(np.mean(e**2))), float(np.abs(e).max())) if e.size else (float("nan"), float("nan"))


def tracks(i0: float) -> tuple[bool, str]:
    x0 = [0.03, 0.01, 0.0, 0.0, i0]
    s = fa.designed_settings().replace({"initial.x": x0, "initial.xhat": x0, "simulation.max_steps": STEP_BUDGET})
    r = fa.simulate(s)
    rms, mx = late_error(r)
    if r.status != "ok" or np.isnan(rms):
        return False, r.status
    return rms <= RMS_TARGET and mx <= MAX_TARGET, f"RMS {rms:.3g}, max {mx:.3g} rad"


def basin(inside: float, outside: float, tol: float = 0.05) -> tuple[float, float, list[str]]:
    """Bisect between an armature current the loop recovers from and one it does not."""
    log = []
    for i0 in (inside, outside):
        ok, how = tracks(i0)
        log.append(f"| {i0:.3g} | {'tracks' if ok else 'fails'} | {how} |")
        if ok != (i0 == inside):
            raise SystemExit(
                f"robust_basin: the bracket [{inside}, {outside}] A does not hold a tracking and a failing start"
            )
    while abs(outside - inside) > tol:
        mid = 0.5 * (inside + outside)
        ok, how = tracks(mid)
        log.append(f"| {mid:.3g} | {'tracks' if ok else 'fails'} | {how} |")
        inside, outside = (mid, outside) if ok else (inside, mid)
    return inside, outside, log


def unclipped_start(c: float, pole: float, omega_n: float) -> tuple[str, float, float]:
    """Status, RMS e over [5, 20] s and max |v| of the designed structure without its limit."""
    s = fa.designed_settings().replace(
        {
            "controller.c": [c] * 5,
            "observer.poles": [pole] * 5,
            "controller.omega_n": omega_n,
            "controller.v_max": float("inf"),
            "simulation.max_steps": STEP_BUDGET,
        }
    )
    r = fa.simulate(s)
    return r.status, late_error(r)[0], float(np.abs(r.signals["v"][: r.n_grid]).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".md")))
    args = ap.parse_args()

    runs = {sign: fa.simulate(fa.designed_settings().replace({"arm.input_gain_sign": sign})) for sign in (1.0, -1.0)}
    n = min(r.n_grid for r in runs.values())
    t = runs[1.0].t[:n]
    gap = np.abs(runs[1.0].signals["y"][:n] - runs[-1.0].signals["y"][:n])
    error = np.abs(runs[1.0].signals["y"][:n] - runs[1.0].signals["y_r"][:n])
    x5 = runs[-1.0].X[:n, 4]
    xh1 = SLICES["xh"].start
    innovation = np.max([np.abs(r.signals["y"][:n] - r.X[:n, xh1]) for r in runs.values()], axis=0)
    up = basin(0.0, 10.0)
    down = basin(0.0, -10.0)
    in_basin = lambda i: down[0] <= i <= up[0]  # noqa: E731

    lines = [
        "# Why no sign search rescues the designed loop at 3 kV",
        "",
        "Written by `python scripts/robust_basin.py` "
        "(designed preset, v_max = 3 kV, limit compensation, cvodes, 20 s).",
        "",
        "## How soon y tells the actuator's sign",
        "",
        "| abs(y(+1) - y(-1)) exceeds [rad] | at t [s] | abs(e) of the normal run then [rad] "
        "| reversed run's armature current x5 then [A] | inside the basin below |",
        "|---|---|---|---|---|",
    ]
    first_inside = None
    for eps in THRESHOLDS:
        if not (gap > eps).any():
            lines.append(f"| {eps:g} | never | - | - | - |")
            continue
        k = int(np.argmax(gap > eps))
        inside = in_basin(x5[k])
        if inside:
            first_inside = (eps, t[k], error[k], x5[k])
            k_first = k
        lines.append(f"| {eps:g} | {t[k]:.3f} | {error[k]:.3g} | {x5[k]:.3g} | {'yes' if inside else 'no'} |")
    lines += [
        "",
        "## How far the designed loop recovers from",
        "",
        "x(0) = (0.03, 0.01, 0, 0, i0), the controller told x(0); bisection on i0 either way:",
        "",
        "| i0 [A] | outcome | over [5, 20] s |",
        "|---|---|---|",
        *up[2],
        *down[2][1:],
        "",
        f"**The designed loop recovers from armature currents in [{down[0]:.2f}, {up[0]:.2f}] A "
        f"and not from {down[1]:.2f} or {up[1]:.2f} A**, even knowing the state.",
    ]
    if first_inside is None:
        lines.append("By the time y tells the signs apart at all, the reversed run is outside that basin.")
    else:
        eps, tk, ek, ik = first_inside
        lines.append(
            f"The reversed run is still inside it when y differs by {eps:g} rad (t = {tk:.3f} s, x5 = {ik:.3g} A), "
            "and outside by the next threshold: a sign search driven by the measurement would have to decide "
            f"on a {eps:g}-rad difference in y within {tk:.2f} s, {eps / ek:.0%} of the tracking error the "
            "normal run has then. That needs a prediction of y accurate to better than that; the paper's "
            "evidence for N (r5 a) is no such test, and the observer's innovation abs(y - xh1) stays below "
            f"{innovation[: k_first + 1].max():.2g} rad in both runs up to then (its high gains pull xh1 onto y)."
        )
    gentle = [
        (c, pole, wn, *unclipped_start(c, pole, wn))
        for c in GENTLE_GRID["c"]
        for pole in GENTLE_GRID["poles"]
        for wn in GENTLE_GRID["omega_n"]
    ]
    lines += [
        "",
        "## Whether a gentler start exists",
        "",
        "The designed structure without its voltage limit (actuator as designed), over a grid of gains:",
        "",
        "| c (all five) | observer poles (all five) [1/s] | omega_n [rad/s] | status | RMS e over [5, 20] s [rad] "
        "| start-up peak max abs(v) [V] |",
        "|---|---|---|---|---|---|",
        *[f"| {c:g} | {pole:g} | {wn:g} | {st} | {rms:.3g} | {vmax:.3g} |" for c, pole, wn, st, rms, vmax in gentle],
        "",
    ]
    meeting = [g for g in gentle if g[3] == "ok" and g[4] <= RMS_TARGET]
    if meeting:
        lines.append(
            f"The gains that meet RMS e <= {RMS_TARGET} rad need at least {min(g[5] for g in meeting):.3g} V "
            f"unclipped at the start; the gentlest start on the grid ({min(g[5] for g in gentle):.3g} V) "
            f"tracks to {min(gentle, key=lambda g: g[5])[4]:.3g} rad RMS."
        )
    else:
        lines.append(f"No gains on the grid meet RMS e <= {RMS_TARGET} rad.")
    lines.append("")
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
