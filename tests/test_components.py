"""Each building block against a closed form or an independent derivation."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import flexarm_sym as fa
from flexarm_sym.model.command_filter import command_filter
from flexarm_sym.model.dead_zone import dead_zone
from flexarm_sym.model.fuzzy import fuzzy_basis
from flexarm_sym.model.lagrange import casadi_to_sympy, euler_lagrange_plant
from flexarm_sym.model.nussbaum import nussbaum
from flexarm_sym.model.plant import chain_scaling, plant, pure_feedback


def test_plant_equals_the_euler_lagrange_derivation():
    x, u, params, dx = euler_lagrange_plant()
    psyms = [params[n.split(".")[1]] if n.startswith("arm.") else sp.Symbol(n) for n in fa.parameter_names()]
    casadi_dx = casadi_to_sympy(plant(), [list(x), [u], psyms])[0]
    for a, b in zip(casadi_dx, dx):
        assert sp.simplify(a - b) == 0


def test_pure_feedback_form_is_exact(paper, rng):
    """s' = T x' must equal (s2, f2 + s3, s4, f4 + s5, f5 + g u) for both scalings."""
    for s in (paper, fa.designed_settings()):
        p = fa.parameter_vector(s)
        T = np.asarray(chain_scaling()(p)).ravel()
        for _ in range(20):
            x, u = rng.normal(size=5), rng.normal()
            ds = T * np.asarray(plant()(x, u, p)).ravel()
            f2, f4, f5, g = (float(v) for v in pure_feedback()(x, p))
            sx = T * x
            np.testing.assert_allclose(ds, [sx[1], f2 + sx[2], sx[3], f4 + sx[4], f5 + g * u], rtol=1e-13, atol=1e-13)


def test_unit_chain_gain_of_table_1():
    assert fa.design.unit_chain_input_gain(fa.paper_settings().arm) == pytest.approx(8e-4, rel=1e-15)
    assert fa.design.premise_inductance(fa.paper_settings().arm) == pytest.approx(0.08, rel=1e-15)
    assert fa.design.unit_chain_input_gain(fa.consistent_settings().arm) == pytest.approx(1.0, rel=1e-15)


def test_dead_zone_values(paper):
    p = fa.parameter_vector(paper.replace({"dead_zone.m_r": 2.0, "dead_zone.m_l": 3.0, "dead_zone.b_l": -0.25}))
    dz = dead_zone()
    cases = {1.5: 2.0 * 1.0, 0.5: 0.0, 0.0: 0.0, -0.25: 0.0, -1.25: 3.0 * -1.0, 0.5000001: 2.0 * 1e-7}
    for v, u in cases.items():
        assert float(dz(v, p)) == pytest.approx(u, abs=1e-15)


def test_nussbaum_values():
    n = nussbaum()
    assert float(n(0)) == 1.0
    assert float(n(1)) == pytest.approx(0.0, abs=1e-15)
    assert float(n(2)) == pytest.approx(-np.exp(4), rel=1e-15)
    assert float(n(-2)) == float(n(2))  # even
    assert float(n(4)) == pytest.approx(np.exp(16), rel=1e-15)


@pytest.mark.parametrize("n_inputs", [3, 5, 6])
def test_fuzzy_basis_sums_to_one_and_stays_finite(n_inputs, paper, rng):
    p = fa.parameter_vector(paper)
    phi = fuzzy_basis(n_inputs)
    for scale in (0.1, 1, 10, 1e3, 1e300):
        for _ in range(20):
            out = np.asarray(phi(rng.normal(scale=scale, size=n_inputs), p)).ravel()
            assert np.all(np.isfinite(out)) and np.all(out >= 0)
            assert out.sum() == pytest.approx(1.0, abs=1e-14)
    out = np.asarray(phi([np.inf] * n_inputs, p)).ravel()
    assert np.all(np.isfinite(out)) and out[-1] == pytest.approx(1.0)


def test_fuzzy_basis_matches_the_papers_product_form(paper, rng):
    """Where the literal ratio of Gaussian products is representable, both agree."""
    p = fa.parameter_vector(paper)
    phi = fuzzy_basis(3)
    centres = np.array(paper.fuzzy.centres)
    for _ in range(50):
        z = rng.normal(size=3)
        mu = np.prod(np.exp(-((z[:, None] - centres[None, :]) ** 2) / 2), axis=0)
        np.testing.assert_allclose(np.asarray(phi(z, p)).ravel(), mu / mu.sum(), rtol=1e-12)


def test_command_filter_step_response(paper):
    """ab follows a unit step of alpha as the analytic underdamped second-order response."""
    p = fa.parameter_vector(paper.replace({"controller.omega_n": 50.0, "controller.varsigma": 0.3}))
    kappa = ca.SX.sym("kappa", 2)
    dk = command_filter()(kappa, 1.0, p)[0]
    ts = np.linspace(0.002, 0.3, 150)
    F = ca.integrator("F", "cvodes", {"x": kappa, "ode": dk}, 0, ts, {"abstol": 1e-12, "reltol": 1e-12})
    out = np.asarray(F(x0=[0, 0])["xf"])
    wn, z = 50.0, 0.3
    wd = wn * np.sqrt(1 - z**2)
    exact = 1 - np.exp(-z * wn * ts) * (np.cos(wd * ts) + z / np.sqrt(1 - z**2) * np.sin(wd * ts))
    exact_rate = wn / np.sqrt(1 - z**2) * np.exp(-z * wn * ts) * np.sin(wd * ts)
    # cvodes at 1e-12 tolerance: the error is set by the tolerance, not by the model.
    np.testing.assert_allclose(out[0], exact, atol=1e-9)
    np.testing.assert_allclose(wn * out[1], exact_rate, atol=1e-7)
