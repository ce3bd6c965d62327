"""Why Dormand-Prince 5(4) needs so many evaluations on the bench's problem (issue 22).

The designed preset for 20 s, DP54 at the bench's setting (rtol 1e-6, atol 1e-8, h_max 1e-2,
the controller of ``flexarm_dp54_core.h``, replayed here in numpy on the compiled loop) and,
along its accepted steps, the eigenvalues of the loop's Jacobian: h |lambda|_max, the
stability function |R(h lambda)| of the method, where the rejections fall and which states
dominate the error estimate. Prints a Markdown summary; ``--json PATH`` writes the numbers.

    python benchmarks/dp54_diagnosis.py [--t-final 20] [--json out.json] [--save]

``--save`` writes ``results/<date>-<host>-dp54-diagnosis.json`` (docs/speed.md quotes it).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import casadi as ca
import numpy as np
from results_file import save

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import SLICES
from flexarm_sym.model.fastcall import Bound
from flexarm_sym.simulation.compiled import compile_functions

C = [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]
A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


def stability(z: np.ndarray) -> np.ndarray:
    """|R(z)| of DP5 (the 5th-order solution): R(z) = 1 + b^T z (I - z A)^-1 1."""
    a = np.zeros((7, 7))
    for i, row in enumerate(A):
        a[i, : len(row)] = row
    b = a[6]
    out = np.empty(z.shape, dtype=float)
    for idx, zz in np.ndenumerate(z):
        out[idx] = abs(1 + zz * b @ np.linalg.solve(np.eye(7) - zz * a, np.ones(7)))
    return out


def real_axis_bound() -> float:
    """Where DP5's stability region crosses the negative real axis."""
    x = np.linspace(-5, 0, 50001)
    inside = stability(x.astype(complex)) <= 1
    return float(-x[np.argmax(inside)])


def group_of(i: int) -> str:
    return next(name for name, sl in SLICES.items() if sl.start <= i < sl.stop)


def dp54(f, y0, t_final, rtol, atol, h_max):
    """DP54 as flexarm_dp54_core.h (the same controller), logging every attempt."""
    n = len(y0)
    t, h, y, facold, reject = 0.0, 1e-5, y0.copy(), 1e-4, False
    k = np.zeros((7, n))
    k[0] = f(t, y)
    nf, log = 1, []
    last = False
    while not last:
        if t + h >= t_final - 1e-12 * t_final:
            h, last = t_final - t, True
        for s in range(1, 7):
            ys = y + h * (np.asarray(A[s]) @ k[:s])
            k[s] = f(t + C[s] * h, ys)
            nf += 1
        yn = ys
        sk = atol + rtol * np.maximum(np.abs(y), np.abs(yn))
        e = h * (E @ k) / sk
        err = float(np.sqrt(np.mean(e * e)))
        fac11 = err ** (0.2 - 0.04 * 0.75)
        accepted = err <= 1.0
        log.append((t, h, err, accepted, int(np.argmax(np.abs(e))), y.copy()))
        if accepted:
            fac = fac11 / facold**0.04
            fac = max(1 / 10, min(1 / 0.2, fac / 0.9))
            hnew = min(h / fac, h_max)
            facold = max(err, 1e-4)
            if reject:
                hnew = min(hnew, h)
            reject = False
            t, y = t + h, yn.copy()
            k[0] = k[6]
        else:
            hnew = h / min(1 / 0.2, fac11 / 0.9)
            reject, last = True, False
        h = hnew
    return nf, log


def lsoda(m, f, jac, t_final: float, rtol: float = 1e-5) -> dict:
    """SciPy's LSODA (odeint, with the Jacobian) at the bench's setting for it: which of its two
    methods ran (Adams or BDF), from when, at what order and step."""
    from scipy.integrate import odeint

    grid = np.arange(int(round(t_final / 1e-3)) + 1) * 1e-3
    _, info = odeint(
        lambda x, t: f(t, x),
        np.asarray(m.initial_state, float),
        grid,
        Dfun=lambda x, t: jac(t, x),
        rtol=rtol,
        atol=rtol / 100,
        full_output=True,
    )
    mused, order = np.asarray(info["mused"]), np.asarray(info["nqu"])
    switches = np.nonzero(np.diff(mused))[0]
    return {
        "rtol": rtol,
        "evaluations": int(info["nfe"][-1]),
        "jacobians": int(info["nje"][-1]),
        "bdf_fraction_of_grid": float(np.mean(mused == 2)),
        "first_switch_t": float(grid[1:][switches[0]]) if len(switches) else None,
        "h_median": float(np.median(info["hu"])),
        "order_median": float(np.median(order)),
    }


def sweep(s, rtols=(1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)) -> list[dict]:
    """Both C pairs (montecarlo --backend c's library) over a tolerance sweep, against the bench's
    reference (cvodes at rtol 1e-12): evaluations, steps, rejections and max |dy| on the grid."""
    from flexarm_sym.simulation import c_backend
    from flexarm_sym.simulation.simulation import simulate

    ref = simulate(s.replace({"simulation.rtol": 1e-12, "simulation.atol": 1e-14}))
    y_ref = ref.X[: ref.n_grid, 0]
    rows = []
    at = [(tk, int(np.argmin(np.abs(ref.t[: ref.n_grid] - tk)))) for tk in (0.2, 0.5, 1.0, 2.0, 5.0)]
    for method in c_backend.METHODS:
        lib = c_backend.library(s, method=method)
        for rtol in rtols:
            y, o = c_backend.trajectory(s, lib, rtol, rtol / 100)
            rows.append(
                {
                    "method": method,
                    "rtol": rtol,
                    "evaluations": int(o[c_backend.N_RHS]),
                    "steps": int(o[c_backend.N_STEPS]),
                    "rejected": int(o[c_backend.N_REJECT]),
                    "max_abs_dy": float(np.max(np.abs(y - y_ref))),
                    "t_of_max_dy": float(ref.t[int(np.argmax(np.abs(y - y_ref)))]),
                    # where the error is made: |dy| at these times (the loop's transient amplifies it)
                    "abs_dy_at": {f"{tk:g}": float(abs(y[k] - y_ref[k])) for tk, k in at},
                }
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--json", default=None)
    ap.add_argument("--save", action="store_true", help="write results/<date>-<host>-dp54-diagnosis.json")
    a = ap.parse_args()
    s = fa.designed_settings()
    m = fa.build_model(s)
    t_s, X_s, p_s = ca.SX.sym("t"), ca.SX.sym("X", m.n_states), ca.SX.sym("p", len(m.p))
    jac = ca.Function("diag_jac", [t_s, X_s, p_s], [ca.jacobian(m.closed_loop(t_s, X_s, p_s), X_s)])
    fns = compile_functions("flexarm_dp54_diag", [m.closed_loop, jac])
    f_fn, j_fn = (m.closed_loop, jac) if fns is None else fns
    fb, jb = Bound(f_fn, {2: m.p}), Bound(j_fn, {2: m.p})

    def f(t, x):
        return np.array(fb(t, x)[0])

    start = time.perf_counter()
    nf, log = dp54(f, np.asarray(m.initial_state, float), a.t_final, a.rtol, a.rtol / 100, 1e-2)
    wall = time.perf_counter() - start
    acc = [r for r in log if r[3]]
    rej = [r for r in log if not r[3]]
    h = np.array([r[1] for r in acc])
    t_acc = np.array([r[0] for r in acc])
    # the eigenvalues along the accepted steps (every 10th)
    stride = max(1, len(acc) // 2000)
    lam_max, lam_min_re, hz, rmax, stiff_group = [], [], [], [], []
    for r in acc[::stride]:
        J = np.array(jb(r[0], r[5])[0]).T
        lam = np.linalg.eigvals(J)
        i = int(np.argmax(np.abs(lam)))
        lam_max.append(abs(lam[i]))
        lam_min_re.append(float(lam.real.min()))
        hz.append(r[1] * abs(lam[i]))
        rmax.append(float(stability(np.array([r[1] * lam[i]], dtype=complex))[0]))  # the fastest mode's
        # the state group the dominant eigenvector lives in
        w, v = np.linalg.eig(J)
        stiff_group.append(group_of(int(np.argmax(np.abs(v[:, int(np.argmax(np.abs(w)))])))))
    hz, rmax = np.array(hz), np.array(rmax)
    mid = acc[len(acc) // 2]
    lam_mid = np.linalg.eigvals(np.array(jb(mid[0], mid[5])[0]).T)
    top = lam_mid[np.argsort(-np.abs(lam_mid))][:10]
    bound = real_axis_bound()
    groups_err = {}
    for r in log:
        g = group_of(r[4])
        groups_err.setdefault(g, [0, 0])
        groups_err[g][0 if r[3] else 1] += 1
    steps_per_s = np.histogram(t_acc, bins=np.arange(0, a.t_final + 1e-9, 1.0))[0]
    rej_per_s = np.histogram([r[0] for r in rej], bins=np.arange(0, a.t_final + 1e-9, 1.0))[0]
    # the kinks: the dead zone (|v| = b) and the voltage clamp (|v_cmd| = v_max) crossed within a step
    d, vmax = s.dead_zone, s.controller.v_max
    sig = m.signals.name_out()
    iv, ivc = sig.index("v"), sig.index("v_cmd")
    v_end = np.array([[float(m.signals(r[0], r[5], m.p)[iv]), float(m.signals(r[0], r[5], m.p)[ivc])] for r in acc])
    side = np.c_[np.sign(v_end[:, 0] - d.b_r), np.sign(v_end[:, 0] - d.b_l), np.sign(np.abs(v_end[:, 1]) - vmax)]
    crossing = np.nonzero((np.diff(side, axis=0) != 0).any(axis=1))[0]
    t_cross = t_acc[crossing]  # a kink lies in the accepted step starting there
    near = [bool(((t_cross >= r[0] - 1e-12) & (t_cross <= r[0] + r[1])).any()) for r in rej]
    kink_steps = set(crossing.tolist())
    h_kink = [h[i] for i in kink_steps]
    res = {
        "setting": f"designed preset, t_final {a.t_final:g} s, DP54 rtol {a.rtol:g} atol {a.rtol / 100:g}, h_max 1e-2",
        "evaluations": nf,
        "accepted": len(acc),
        "rejected": len(rej),
        "h_median": float(np.median(h)),
        "h_p10": float(np.percentile(h, 10)),
        "h_p90": float(np.percentile(h, 90)),
        "h_first_second_median": float(np.median(h[t_acc < 1.0])) if (t_acc < 1.0).any() else None,
        "h_after_5s_median": float(np.median(h[t_acc > 5.0])) if (t_acc > 5.0).any() else None,
        "abs_lambda_max_median": float(np.median(lam_max)),
        "abs_lambda_max_max": float(np.max(lam_max)),
        "min_real_lambda_median": float(np.median(lam_min_re)),
        "h_abs_lambda_median": float(np.median(hz)),
        "h_abs_lambda_p10": float(np.percentile(hz, 10)),
        "h_abs_lambda_p90": float(np.percentile(hz, 90)),
        "dp5_real_axis_bound": bound,
        "largest_eigenvalues_mid_run": {"t": mid[0], "re_im": [[float(z.real), float(z.imag)] for z in top]},
        "abs_R_of_fastest_mode_median": float(np.median(rmax)),
        "dominant_eigenvector_group": {g: stiff_group.count(g) for g in sorted(set(stiff_group))},
        "largest_error_component_group_accepted_rejected": groups_err,
        "accepted_per_second_of_t": steps_per_s.tolist(),
        "rejected_per_second_of_t": rej_per_s.tolist(),
        "kink_crossings": len(t_cross),
        "rejections_at_a_kink": int(sum(near)),
        "h_median_of_kink_steps": float(np.median(h_kink)) if h_kink else None,
        "first_rejection_times": [round(r[0], 4) for r in rej[:15]],
        "rejected_fraction_of_evaluations": 6 * len(rej) / nf,
        "python_wall_s": wall,
    }
    for key, value in res.items():
        print(f"- {key}: {value}")
    res["lsoda"] = lsoda(m, f, lambda t, x: np.array(jb(t, x)[0]).T, a.t_final)
    print(f"  lsoda: {res['lsoda']}")
    res["sweep"] = sweep(s.replace({"simulation.t_final": a.t_final}))
    for row in res["sweep"]:
        print(f"  {row}")
    res["command"] = "python benchmarks/dp54_diagnosis.py" + (f" --t-final {a.t_final:g}" if a.t_final != 20 else "")
    res["load_average"] = list(os.getloadavg())
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {a.json}")
    if a.save:
        save(res, "dp54-diagnosis")


if __name__ == "__main__":
    main()
