"""The benchmark's contenders and one quick run of it (its timings are printed, never asserted)."""

import json

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import SLICES
from flexarm_sym.simulation import compiled

numba_loop = pytest.importorskip("flexarm_sym.report.bench_numba")

VARIANTS = {
    "paper": ("paper", {}),
    "consistent": ("consistent", {}),
    "designed": ("designed", {}),
    "robust": ("robust", {}),
    "robust_reversed": ("robust", {"arm.input_gain_sign": -1.0, "nominal.L": 80.0}),
    # the Nussbaum design options, off in every preset
    "nussbaum_options": (
        "designed",
        {
            "controller.nussbaum_cap": 2.0,
            "controller.nussbaum_rate_scale": 10.0,
            "controller.nussbaum_evidence": "z5",
            "controller.nussbaum_gain": 3.0,
        },
    ),
    # the branches the presets leave out: the exponential transition, u_obs = v, the nominal observer
    # direction, no limit compensation, a controller's model off the true arm, a reversed actuator
    "variant": (
        "designed",
        {
            "reference.join_time": 0.0,
            "reference.transition_rate": 3.0,
            "observer.input": "v",
            "observer.input_direction": "nominal",
            "controller.limit_compensation": False,
            "nominal.L": 80.0,
            "nominal.b_r": 0.7,
            "arm.input_gain_sign": -1.0,
            "observer.scaling": "none",
        },
    ),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_numba_loop_is_the_law(name, rng):
    """The hand-written numba loop against Model.closed_loop at 300 random states and times, to
    1e-12 of max(1, |dX_i|): two implementations of the same arithmetic (measured <= 1.5e-14)."""
    base, overrides = VARIANTS[name]
    s = fa.preset(base).replace(overrides)
    m = fa.build_model(s)
    q = numba_loop.parameters(s)
    dX = np.empty(m.n_states)
    for _ in range(300):
        X = rng.standard_normal(m.n_states) * rng.choice([0.01, 1.0, 100.0])
        X[SLICES["zeta"].start] = rng.uniform(-2, 2)  # zeta: exp(zeta^2) stays representable
        t = rng.uniform(0, 6) if rng.uniform() < 0.5 else rng.uniform(6, 20)  # in and after the join
        ref = np.asarray(m.closed_loop(t, X, m.p)).ravel()
        numba_loop.closed_loop(t, X, q, dX)
        assert np.all(np.abs(dX - ref) <= 1e-12 * np.maximum(1.0, np.abs(ref))), (t, np.argmax(np.abs(dX - ref)))


def test_numba_rk4_is_the_generated_rollout():
    """numba's RK4 and the project's RK4 (simulation.integrator = 'rk') over 1 s of the designed
    preset at 5e-4 s: the same steps of the same law, to 1e-10 rad (rounding only)."""
    s = fa.designed_settings()
    m = fa.build_model(s)
    y, _ = numba_loop.rk4_rollout(m.initial_state, numba_loop.parameters(s), 5e-4, 2000, 2)
    r = fa.simulate(s.replace({"simulation.integrator": "rk", "simulation.fixed_step": 5e-4}), model=m, t_final=1.0)
    np.testing.assert_allclose(y, r.X[:, 0], rtol=0, atol=1e-10)


@pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
def test_batch_rollout_is_the_single_rollout():
    """Four Monte Carlo samples on two threads, each against its own RK4 run of simulate."""
    from flexarm_sym.simulation.batch import batch_inputs, batch_rollout

    s = fa.designed_settings().with_nominal_pinned()
    samples = [s.replace({"arm.J1": s.arm.J1 * f, "arm.L": s.arm.L / f}) for f in (0.95, 1.0, 1.03, 1.05)]
    P, X0 = batch_inputs(samples)
    out = batch_rollout(P, X0, t_final=0.5, dt=5e-4, dt_out=1e-3, threads=2)
    assert out.y.shape == (4, 501) and out.finite.all() and out.threads == 2
    for i, sample in enumerate(samples):
        m = fa.build_model(sample)
        np.testing.assert_array_equal(X0[i], m.initial_state)
        r = fa.simulate(
            sample.replace({"simulation.integrator": "rk", "simulation.fixed_step": 5e-4}), model=m, t_final=0.5
        )
        np.testing.assert_allclose(out.y[i], r.X[:, 0], rtol=0, atol=1e-10)


BENCH_KEYS = {
    "contenders",
    "speedup_vs_scipy",
    "speedup_vs_python_control",
    "speedup_vs_numba",
    "speedup_compiled_vs_vm",
    "throughput_runs_per_s",
    "controller_step_ns",
    "rhs_ns",
    "machine",
    "ratio_to_limit",
    "limit_evaluations",
    "limit_ns_per_evaluation",
    "simulate_over_c",
    "fast_rhs_ns",
    "flexarm_sym_version",
    "settings_sha256",
}
ROW_KEYS = {
    "name",
    "seconds",
    "max_abs_dy",
    "evaluations",
    "jacobian_evaluations",
    "ns_per_evaluation",
    "outside_rhs_s",
}


def test_mirror_constants_and_chain_scaling_are_the_packages():
    """The numba mirror types the law again on purpose (an independent check), so its constants are
    pinned here instead of imported: N_RULES and _SUM_GUARD (model.fuzzy), JOIN_DEGREE
    (model.reference), and its chain scaling T against plant.chain_scaling (to 1e-15 relative:
    the same three products and quotients) for every variant, the unit-chain and the paper's."""
    from flexarm_sym.model import fuzzy, reference
    from flexarm_sym.model.plant import chain_scaling

    assert numba_loop.N_RULES == fuzzy.N_RULES
    assert numba_loop._SUM_GUARD == fuzzy._SUM_GUARD
    assert numba_loop.JOIN_DEGREE == reference.JOIN_DEGREE
    for base, overrides in VARIANTS.values():
        s = fa.preset(base).replace(overrides)
        q = numba_loop.parameters(s)
        T = q[numba_loop.OFFSET["T"] : numba_loop.OFFSET["T"] + 5]
        np.testing.assert_allclose(T, np.asarray(chain_scaling()(fa.parameter_vector(s))).ravel(), rtol=1e-15)


def _entry(name, evaluations_by_config):
    from flexarm_sym.report.bench import Entry

    e = Entry(name, 1.0, 0.0, min(evaluations_by_config.values()), "x")
    e.timed = [{"config": c, "seconds": 1.0, "evaluations": n} for c, n in evaluations_by_config.items()]
    return e


def test_the_limit_is_the_fewest_evaluations_times_the_cheapest_evaluation():
    """independent_limit on made-up entries: the fewest evaluations of any setting within the
    accuracy of any ladder (here a contender's second ladder, not its fastest), times the
    cheapest evaluation of the costs given, whoever they belong to."""
    from flexarm_sym.report.bench import independent_limit

    entries = [
        _entry("rk4", {"dt=5e-4": 160_000}),
        _entry("cvodes", {"rk": 40_000, "cvodes rtol=1e-5": 7_000}),
        _entry("lsoda", {"rtol=1e-5": 7_673}),
    ]
    lim = independent_limit(entries, {"C": 314.0, "numba": 212.5})
    assert lim["limit_evaluations"] == 7_000 and lim["limit_evaluations_by"] == "cvodes: cvodes rtol=1e-5"
    assert lim["limit_ns_per_evaluation"] == 212.5 and lim["limit_ns_by"] == "numba"
    assert lim["limit_s"] == pytest.approx(7_000 * 212.5e-9, rel=1e-15)
    assert independent_limit([], {"C": 1.0})["limit_s"] is None


@pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
def test_quick_bench_prints_every_key(capsys):
    from flexarm_sym.cli import main

    assert main(["bench", "--quick", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert BENCH_KEYS <= set(report)
    by = {c["name"]: c for c in report["contenders"]}
    assert list(by) == [
        "scipy LSODA (compiled RHS and Jacobian)",
        "scipy RK45 (compiled RHS)",
        "python-control nlsys",
        "numba RK4",
        "simulate (VM)",
        "simulate (compiled)",
        "C rollout (flexarm_rollout)",
        "C fast path (DP54, flexarm_mc)",
        "C fast path (DOP853, flexarm_mc)",
        "C fast path (Adams, flexarm_mc)",
        "C Monte Carlo run (Adams, flexarm_mc: y, signals, limits, metrics on the grid)",
        "limit (fewest evaluations x cheapest evaluation)",
    ]
    # SciPy and python-control call the compiled RHS, LSODA with the Jacobian (counted), RK45 without
    assert "rhs: compiled, jac: compiled" in by["scipy LSODA (compiled RHS and Jacobian)"]["config"]
    assert "rhs: compiled" in by["scipy RK45 (compiled RHS)"]["config"]
    assert by["scipy LSODA (compiled RHS and Jacobian)"]["jacobian_evaluations"] > 0
    assert by["scipy RK45 (compiled RHS)"]["jacobian_evaluations"] == 0
    timed = [c for c in report["contenders"] if not c["name"].startswith("limit")]
    for c in timed:
        assert ROW_KEYS <= set(c), c["name"]
        assert c["max_abs_dy"] <= 1e-6 and c["seconds"] > 0 and c["evaluations"] > 0, c
        assert len(c["times"]) == 3 and c["ns_per_evaluation"] > 0 and c["outside_rhs_s"] is not None
        # RK4 evaluates the RHS 4 times per step: 1000 output intervals of 1 s at dt_out / k
        if c["name"] in ("numba RK4", "C rollout (flexarm_rollout)"):
            assert c["evaluations"] % 4000 == 0 and c["jacobian_evaluations"] == 0
    # the limit's arithmetic: fewest evaluations of any setting within the accuracy x the cheapest RHS
    fewest = min(t["evaluations"] for c in timed for t in c["timed"])
    assert report["limit_evaluations"] == fewest
    assert report["limit_ns_per_evaluation"] == min(report["rhs_ns"], report["numba_rhs_ns"], report["fast_rhs_ns"])
    limit_s = report["limit_evaluations"] * report["limit_ns_per_evaluation"] * 1e-9
    assert report["limit_s"] == pytest.approx(limit_s, rel=1e-12)
    assert by["limit (fewest evaluations x cheapest evaluation)"]["seconds"] == report["limit_s"]
    # the ratios are the C fast path's: the fastest C contender (DP54, DOP853, Adams, or the RK4 rollout)
    c_names = (
        "C rollout (flexarm_rollout)",
        "C fast path (DP54, flexarm_mc)",
        "C fast path (DOP853, flexarm_mc)",
        "C fast path (Adams, flexarm_mc)",
    )
    fast = min(c_names, key=lambda n: by[n]["seconds"])
    assert report["c_fast_path"] == fast
    # and its batch is by the same integrator, at the same setting, when it is flexarm_mc's
    method = {"C fast path (DP54": "dp54", "C fast path (DOP853": "dop853", "C fast path (Adams": "adams"}
    expected = next((m for prefix, m in method.items() if fast.startswith(prefix)), "dp54")
    assert report["fast_throughput"]["method"] == expected
    c_s = by[fast]["seconds"]
    assert report["speedup_vs_numba"] == pytest.approx(by["numba RK4"]["seconds"] / c_s, rel=1e-12)
    assert report["throughput_runs_per_s"] == max(
        report["throughput"]["runs_per_s"], report["fast_throughput"]["runs_per_s"]
    )
    assert report["ratio_to_limit"] == pytest.approx(c_s / limit_s, rel=1e-12)
    cvodes = [t["seconds"] for t in by["simulate (compiled)"]["timed"] if t["config"].startswith("cvodes")]
    assert report["simulate_over_c"] == pytest.approx(cvodes[0] / c_s, rel=1e-12)
    # the Monte Carlo's run is the Adams row's y (the same bits, so the same setting) with more work
    mc_run = by["C Monte Carlo run (Adams, flexarm_mc: y, signals, limits, metrics on the grid)"]
    adams = by["C fast path (Adams, flexarm_mc)"]
    assert mc_run["config"] == adams["config"] and mc_run["max_abs_dy"] == adams["max_abs_dy"]
    assert mc_run["evaluations"] == adams["evaluations"] and report["monte_carlo_run_s"] == mc_run["seconds"]
    scipy_s = by[report["speedup_vs_scipy_method"]]["seconds"]
    assert report["monte_carlo_run_speedup_vs_scipy"] == pytest.approx(scipy_s / mc_run["seconds"], rel=1e-12)
    for key in BENCH_KEYS - {"contenders", "machine", "flexarm_sym_version", "settings_sha256"}:
        assert report[key] > 0, key
    assert report["flexarm_sym_version"] == fa.__version__
    assert report["settings_sha256"] == fa.settings.settings_hash(fa.designed_settings())
