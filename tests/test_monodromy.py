"""The sampled loop's transition matrix over a reference period (analysis/monodromy.py): its
Jacobians against finite differences of the same map, and its verdict against the nonlinear
runs of the committed Monte Carlo."""

import csv
from pathlib import Path

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.analysis.monodromy import monodromy, period_jacobians
from flexarm_sym.errors import SettingsError
from flexarm_sym.model.model import build_model
from flexarm_sym.model.sampled import sampled_period
from flexarm_sym.simulation.montecarlo import draw
from flexarm_sym.simulation.sampled import plant_substeps

ROOT = Path(__file__).resolve().parents[1]


def test_jacobian_product_matches_finite_differences_of_the_map():
    """prod J_k over 20 samples against central differences of 20 steps of the same map: the
    map is smooth away from the dead zone's kinks (v stays clear of them here), so the two agree
    to the differences' truncation and rounding, 1e-5 relative for h = 1e-6 on states of order 1."""
    s = fa.preset("deployable").replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0})
    k0, n = 10_000, 20
    J, X = period_jacobians(s, k0, n)
    product = np.eye(J.shape[1])
    for Jk in J:
        product = Jk @ product
    model = build_model(s)
    step = sampled_period(plant_substeps(s), s.controller.law)
    ts = s.controller.sample_period

    def march(x):
        for k in range(k0, k0 + n):
            x = np.asarray(step(x, k * ts, 0.0, model.p, ts)[0]).ravel()
        return x

    h = 1e-6
    for i in (0, 1, 3, 5, 7):  # link angle and speed, motor speed, observer states
        e = np.zeros(J.shape[1])
        e[i] = h
        fd = (march(X[0] + e) - march(X[0] - e)) / (2 * h)
        assert np.allclose(product[:, i], fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max()), i


def test_deployable_periodic_response_is_locally_stable():
    m = monodromy(fa.preset("deployable"))
    # rho = 0.097 per 6.28 s: a contraction rate of -0.37 /s, the loop's slowest pole
    # (-0.43 rad/s in scripts/robust_limit.md's linear proxy)
    assert m["spectral_radius"] < 0.5
    assert -0.5 < m["rate_per_s"] < -0.2
    assert abs(m["period_s"] - m["reference_period_s"]) < fa.preset("deployable").controller.sample_period
    assert "zeta" in m["held_states"] and "x1" not in m["held_states"]


def test_an_arm_the_monte_carlo_lost_has_a_multiplier_outside_the_unit_circle():
    """Sample 1 of scripts/montecarlo/deployable_spread0.2 is lost by the nonlinear sampled run;
    the certificate of its loop says why: a growing mode."""
    study = ROOT / "scripts" / "montecarlo" / "deployable_spread0.2" / "samples.csv"
    with study.open(newline="") as f:
        row = next(r for r in csv.DictReader(f) if r["index"] == "1")
    assert float(row["rms_error"]) > 10.0
    base = fa.preset("deployable").replace({"montecarlo.n": 200})
    m = monodromy(draw(base, 1).settings, t0=5.0)
    assert m["spectral_radius"] > 1.5 and m["rate_per_s"] > 0


def test_a_continuous_controller_is_refused_by_name():
    with pytest.raises(SettingsError, match="controller.sample_period"):
        monodromy(fa.preset("designed"))
