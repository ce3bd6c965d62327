"""The certificate against constructions with a known answer."""

import dataclasses
import json
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

import flexarm_sym as fa
from flexarm_sym.analysis.stability import (
    certificate,
    exact_gains_from_poles,
    hurwitz_minors,
    lyapunov_exact,
    lyapunov_numeric,
    rational,
    routh,
    sylvester,
    ultimate_bound,
)
from flexarm_sym.cli import main
from flexarm_sym.design import gains_from_poles
from flexarm_sym.model.closed_loop import N_STATES, SLICES
from flexarm_sym.model.observer import companion_matrix

small = st.fractions(min_value=-5, max_value=5, max_denominator=4)


@st.composite
def root_sets(draw):
    """Five roots with rational parts, conjugate pairs included, some on the imaginary axis."""
    roots = []
    while len(roots) < 5:
        if len(roots) <= 3 and draw(st.booleans()):
            re, im = draw(small), draw(st.fractions(min_value=0.25, max_value=5, max_denominator=4))
            if draw(st.integers(0, 4)) == 0:
                re = 0
            roots += [sp.Rational(re) + sp.I * sp.Rational(im), sp.Rational(re) - sp.I * sp.Rational(im)]
        else:
            r = draw(small)
            roots.append(sp.Rational(r))
    return roots


@settings(max_examples=60, deadline=None)
@given(root_sets())
# found by hypothesis: nsimplify had turned the table's rationals into radicals
@example([3 * sp.I, -3 * sp.I, sp.Rational(-13, 4), sp.Rational(-13, 4), sp.Rational(-1, 3)])
def test_routh_counts_right_half_plane_roots(roots):
    """Verdict and count from the table agree with roots known by construction (exact)."""
    coeffs = sp.Poly(sp.expand(sp.prod([sp.Symbol("s") - r for r in roots])), sp.Symbol("s")).all_coeffs()
    res = routh(coeffs)
    expected_rhp = sum(1 for r in roots if sp.re(r) > 0)
    on_axis = any(sp.re(r) == 0 for r in roots)
    assert res.hurwitz == (all(sp.re(r) < 0 for r in roots))
    if not on_axis:
        assert res.rhp_roots == expected_rhp
    # and the numerical eigenvalues agree where the margin is clear
    num = np.roots([float(c) for c in coeffs])
    if min(abs(num.real)) > 1e-6:
        assert res.hurwitz == bool(np.all(num.real < 0))


def test_paper_gains_are_not_hurwitz(paper):
    cert = certificate(paper)
    assert not cert["hurwitz"] and cert["rhp_roots"] == 2
    roots = np.array(cert["char_poly_roots"])
    rhp = roots[roots[:, 0] > 0]
    np.testing.assert_allclose(np.sort(rhp[:, 1]), [-0.4501, 0.4501], atol=1e-4)
    np.testing.assert_allclose(rhp[:, 0], 0.0039, atol=1e-4)
    assert not cert["P_positive_definite"] and "indefinite" in cert["message"]
    assert cert["routh_first_column"] == ["1", "10", "49/5", "-39/980", "174001/39000", "1/100"]


def test_hurwitz_minors_show_the_broken_inequality(paper):
    minors = [sp.Rational(m) for m in certificate(paper)["hurwitz_minors"]]
    assert minors[0] > 0 and minors[1] > 0 and minors[2] < 0
    symbolic = hurwitz_minors()
    k = sp.symbols("k1:6", real=True)
    assert sp.expand(symbolic[1] - (k[0] * k[1] - k[2])) == 0


def test_exact_gains_from_rational_poles():
    assert exact_gains_from_poles([-1, -2, "-1+2j", "-1-2j", sp.Rational(-1, 2)]) == [
        sp.Rational(11, 2),
        sp.Rational(31, 2),
        sp.Rational(51, 2),
        sp.Rational(39, 2),
        5,
    ]  # worked by hand
    assert list(map(float, exact_gains_from_poles([-1.5] * 5))) == pytest.approx(gains_from_poles([-1.5] * 5))


def test_exact_and_numeric_lyapunov_agree(rng):
    for _ in range(5):
        poles = -rng.integers(1, 6, size=5)
        k = [rational(v) for v in exact_gains_from_poles(poles)]
        A = sp.Matrix(companion_matrix(k))
        P_exact = lyapunov_exact(A, sp.eye(5))
        assert sp.simplify(A.T * P_exact + P_exact * A + sp.eye(5)) == sp.zeros(5, 5)
        P, residual = lyapunov_numeric(np.array(A.tolist(), float), np.eye(5))
        assert residual <= 1e-9 * np.abs(P).max()
        np.testing.assert_allclose(P, np.array(P_exact.tolist(), float), rtol=1e-8, atol=1e-10)


def test_textbook_lyapunov_case():
    """A = [[0, 1], [-2, -3]], Q = I gives P = [[5/4, 1/4], [1/4, 1/4]] (Ogata, Modern Control Eng.)."""
    A = sp.Matrix([[0, 1], [-2, -3]])
    P = lyapunov_exact(A, sp.eye(2))
    assert P == sp.Matrix([[sp.Rational(5, 4), sp.Rational(1, 4)], [sp.Rational(1, 4), sp.Rational(1, 4)]])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-6, 6), min_size=5, max_size=5))
def test_positive_definite_iff_hurwitz(kint):
    k = [sp.Integer(v) for v in kint]
    A = sp.Matrix(companion_matrix(k))
    P = lyapunov_exact(A, sp.eye(5))
    hurwitz = routh([1] + k).hurwitz
    if P is None:
        assert not hurwitz
        return
    assert all(m > 0 for m in sylvester(P)) == hurwitz


def test_no_bound_with_q_identity_and_a_feasible_variant_of_the_designed_preset():
    """Q = I breaks lambda_min(Q) > 3. With poles at -1.5 and sigma = 2500 (search_feasible's
    answer) q > 3 gives C > 0, and the bound sqrt(2 D / C) holds along the simulated run."""
    cert = certificate(fa.designed_settings())
    assert cert["C"] is None and "no bound" in cert["message"] and "lambda_min(Q) > 3" in cert["failing_premises"]
    s = fa.designed_settings().replace(
        {
            "observer.poles": [-1.5] * 5,
            "controller.sigma": [2500.0] * 3,
            "simulation.integrator": "rk",
            "controller.v_max": math.inf,
            "controller.limit_compensation": False,
        }
    )
    cert = certificate(s, optimise_q=True)
    assert cert["C"] > 0 and cert["q"] > 3 and all(p["holds"] for p in cert["premises"].values())
    r = fa.simulate(s)
    assert r.success
    b = ultimate_bound(cert, r)
    assert b["bound"] is not None and b["observed_max_abs_z1_second_half"] <= b["bound"]


ISSUE_POLES = (-1.3, -2.7, complex(-0.9, 0.35), complex(-0.9, -0.35), -5.1)


def _fraction_gains(poles) -> list[Fraction]:
    """k1..k5 of prod(s - pole) with Python's Fraction (independent of sympy): real poles
    as (s - r), each conjugate pair as s^2 - 2 Re s + |pole|^2, from the decimals printed."""
    poly = [Fraction(1)]
    factors = []
    for p in poles:
        z = complex(p)
        if z.imag < 0:
            continue
        re, im = Fraction(repr(z.real)), Fraction(repr(z.imag))
        factors.append([Fraction(1), -re] if im == 0 else [Fraction(1), -2 * re, re * re + im * im])
    for f in factors:
        out = [Fraction(0)] * (len(poly) + len(f) - 1)
        for i, a in enumerate(poly):
            for j, b in enumerate(f):
                out[i + j] += a * b
        poly = out
    return poly[1:]


def _check_exact(cert, poles, q):
    """Every exact number of the certificate is a fraction p/q (Fraction parses it; a radical
    such as 2**(19/41) does not), the gains are those of the Fraction expansion, and the
    parsed P solves A^T P + P A = -q I exactly; the minors are P's, to float rounding."""
    strings = (
        cert["observer_gains_exact"]
        + cert["hurwitz_minors"]
        + cert["sylvester_minors"]
        + [v for row in cert["P_exact"] for v in row]
    )
    assert all("**" not in v and "sqrt" not in v for v in strings)
    gains = [Fraction(v) for v in cert["observer_gains_exact"]]
    assert gains == _fraction_gains(poles)
    A = sp.Matrix(companion_matrix([sp.Rational(g.numerator, g.denominator) for g in gains]))
    P = sp.Matrix([[sp.Rational(v) for v in row] for row in cert["P_exact"]])
    assert A.T * P + P * A + rational(q) * sp.eye(5) == sp.zeros(5, 5)
    minors = [Fraction(v) for v in cert["sylvester_minors"]]
    Pf = np.array(cert["P"])
    np.testing.assert_allclose([float(m) for m in minors], [np.linalg.det(Pf[:m, :m]) for m in range(1, 6)], rtol=1e-7)


def test_decimal_poles_give_exact_rational_P_and_minors():
    """The issue's poles with q = 3.07: nsimplify printed P[0][2] as -75*2**(19/41)*3**(358/451)...;
    now P, its minors and the gains are sympy Rationals and print as fractions."""
    s = fa.designed_settings().replace({"observer.poles": list(ISSUE_POLES), "stability.q": 3.07})
    cert = certificate(s)
    _check_exact(cert, ISSUE_POLES, 3.07)
    k = exact_gains_from_poles(ISSUE_POLES)
    A = sp.Matrix(companion_matrix(k))
    P = lyapunov_exact(A, rational(3.07) * sp.eye(5))
    assert all(isinstance(v, sp.Rational) for v in k + list(P) + sylvester(P))
    assert cert["P_positive_definite"] and all(Fraction(m) > 0 for m in cert["sylvester_minors"])


decimal = st.integers(1, 60).map(lambda n: -n / 10)  # -0.1 .. -6.0, as the floats they print as


@st.composite
def hurwitz_decimal_poles(draw):
    """Five stable poles with decimal parts, a conjugate pair or two included."""
    poles = []
    while len(poles) < 5:
        if len(poles) <= 3 and draw(st.booleans()):
            re, im = draw(decimal), draw(st.integers(1, 99)) / 100
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(draw(decimal))
    return poles


@settings(max_examples=25, deadline=None)
@given(
    hurwitz_decimal_poles(),
    st.integers(301, 900).map(lambda n: n / 100),
    st.floats(1.0, 1e4).map(lambda v: float(f"{v:.3g}")),
)
@example(list(ISSUE_POLES), 3.07, 2500.0)
def test_exact_certificate_over_random_decimal_poles(poles, q, sigma):
    """Exact P, minors and gains for random decimal poles (conjugate pairs included); the
    exact sigma premise (sigma - 1/2) I - P^2 > 0 agrees with sigma > 1/2 + ||P||^2 in
    floats wherever the margin is clear."""
    s = fa.designed_settings().replace({"observer.poles": poles, "stability.q": q, "controller.sigma": [sigma] * 3})
    cert = certificate(s)
    _check_exact(cert, poles, q)
    assert cert["premises"]["A Hurwitz"]["holds"] and cert["premises"]["P > 0"]["holds"]
    need = 0.5 + cert["norm_P"] ** 2
    if abs(sigma - need) > 1e-6 * need:
        assert cert["premises"]["sigma2 > 1/2 + ||P||^2"]["holds"] == (sigma > need)
    assert (cert["C"] is not None) == cert["premises_hold"]
    if cert["C"] is not None:
        assert cert["C"] > 0 and cert["C_terms"]["observer"] == pytest.approx((q - 3) / cert["lambda_max_P"])


def test_no_C_and_no_bound_on_failing_premises(capsys):
    """The paper's (non-Hurwitz) gains with sigma = 1e12 and q = 4: every inequality of C
    holds in floats (the old code printed C = +1.16e-4 and a bound), but A is not Hurwitz and
    P is indefinite, so there is no C, no observer term and no bound."""
    over = ["--set", "controller.sigma=[1e12, 1e12, 1e12]", "--set", "stability.q=4"]
    assert main(["stability", "--json", *over]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["C"] is None and data["C_binding"] is None and data["C_terms"]["observer"] is None
    assert data["premises_hold"] is False and data["failing_premises"] == ["A Hurwitz", "P > 0"]
    assert "A Hurwitz" in data["message"] and "P > 0" in data["message"]
    assert data["premises"]["lambda_min(Q) > 3"]["holds"] and data["premises"]["sigma5 > 1/2 + ||P||^2"]["holds"]
    s = fa.paper_settings().replace({"controller.sigma": [1e12] * 3, "stability.q": 4.0})
    r = fa.simulate(s, t_final=0.002)
    b = ultimate_bound(certificate(s), r)
    assert b["bound"] is None and b["D"] is None and "A Hurwitz" in b["reason"] and "P > 0" in b["reason"]
    assert main(["stability", *over]) == 0
    out = capsys.readouterr().out
    assert "not computed: A Hurwitz, P > 0 fail" in out and "observer: -" in out


def test_stability_and_audit_json(capsys):
    assert main(["stability", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "observer_gains",
        "char_poly_roots",
        "hurwitz",
        "rhp_roots",
        "routh_first_column",
        "hurwitz_minors",
        "stability_margin",
        "P",
        "P_exact",
        "P_positive_definite",
        "lyapunov_residual",
        "lambda_min_P",
        "lambda_max_P",
        "norm_P",
        "Q",
        "C_terms",
        "C",
        "D",
        "bound",
        "premises",
        "message",
    ):
        assert key in data
    assert data["hurwitz"] is False and all("holds" in v for v in data["premises"].values())
    cert = certificate(fa.paper_settings())
    assert list(data) == list(cert.to_dict()) and cert["C"] is cert.C and cert["premises"] is cert.premises
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.C = 1.0
    with pytest.raises(KeyError):
        cert["no such key"]
    assert main(["audit", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) >= 9 and all(list(r) == ["claim", "paper", "computed", "verdict"] for r in rows)
    verdicts = [r["verdict"] for r in rows]
    assert verdicts[:3] == ["fails", "fails", "fails"] and verdicts.count("fixed") == 3 and "missing" in verdicts


def test_a_general_q_matrix(tmp_path):
    Q = np.diag([4.0, 5.0, 6.0, 7.0, 8.0])
    Q[0, 1] = Q[1, 0] = 1.0
    s = fa.designed_settings().replace({"stability.Q": Q.tolist(), "stability.q": 2.0})
    cert = certificate(s)
    A = np.array(companion_matrix(cert["observer_gains"]))
    P = np.array(cert["P"])
    assert np.abs(A.T @ P + P @ A + 2.0 * Q).max() <= 1e-9 * np.abs(P).max()
    assert cert["premises"]["lambda_min(Q) > 3"]["holds"]
    path = tmp_path / "q.toml"
    fa.save_settings(s, path)
    assert fa.load_settings(path) == s
    with pytest.raises(fa.SettingsError, match="stability.Q.*symmetric"):
        s.replace({"stability.Q": [[1, 2, 0, 0, 0]] + np.eye(5)[1:].tolist()})
    with pytest.raises(fa.SettingsError, match="stability.Q.*positive definite"):
        s.replace({"stability.Q": (-np.eye(5)).tolist()})


def _identity_residuals(damping=None):
    """r' - (A_r r + d + e5 q), w' - (A_w w + f), e' - (A e + m) and their scales, symbolically."""
    import casadi as ca

    from flexarm_sym.analysis.stability import LAW_DAMPING, driving_terms
    from flexarm_sym.model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions
    from flexarm_sym.model.parameters import SymbolicParameters
    from flexarm_sym.model.plant import chain_scaling

    f = build_functions(False)
    t, X, p = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", len(fa.parameter_names()))
    dX = f["closed_loop"](t, X, p)
    sig = dict(zip(SIGNAL_NAMES, f["signals"](t, X, p)))
    P = SymbolicParameters(p)
    c, k = ca.vertcat(*P.vector("controller.c")), P.vector("observer.k")
    damping = ca.DM(LAW_DAMPING if damping is None else damping)
    d, q, fw, m = driving_terms()(t, X, p)
    r, w = sig["r"], X[SLICES["w"]]
    e = chain_scaling()(p) * X[SLICES["x"]] - X[SLICES["xh"]]
    shift_up = lambda v: ca.vertcat(v[1:], 0)  # noqa: E731  (v_{i+1})
    shift_down = lambda v: ca.vertcat(0, v[:-1])  # noqa: E731  (v_{i-1})
    model_r = -(c + damping) * r + shift_up(r) - shift_down(r) + d + ca.vertcat(0, 0, 0, 0, q)
    model_w = -c * w + shift_up(w) + fw
    model_e = (
        ca.vertcat(e[1] - k[0] * e[0], e[2] - k[1] * e[0], e[3] - k[2] * e[0], e[4] - k[3] * e[0], -k[4] * e[0]) + m
    )
    rates = [ca.jtimes(v, X, dX) + ca.jacobian(v, t) for v in (r, w, e)]
    out = [rate - model for rate, model in zip(rates, (model_r, model_w, model_e))]
    scale = [ca.fabs(rate) + ca.fabs(model) for rate, model in zip(rates, (model_r, model_w, model_e))]
    return ca.Function("identities", [t, X, p], [ca.vertcat(*out), ca.vertcat(*scale)])


@pytest.mark.parametrize(
    "name,overrides",
    [
        ("designed", {}),
        ("designed", {"controller.v_max": 1.0, "arm.input_gain_sign": -1.0}),  # clipped, limit compensation on
        ("paper", {}),
        ("designed", {"observer.input": "v", "observer.input_direction": "nominal"}),
    ],
)
def test_compensated_errors_obey_the_linear_system(name, overrides, rng):
    """tighter_bound's derivation: r' = A_r r + d + e5 q, w' = A_w w + f, e' = A e + m hold
    identically in the observer loop (1000 random states, 1e-9 relative), with A_r from
    error_system's LAW_DAMPING; a wrong damping (step 3's 1/2 read as 1) breaks it."""
    s = fa.preset(name).replace(overrides)
    p = fa.parameter_vector(s)
    n = 1000
    X = rng.normal(size=(N_STATES, n))
    X[SLICES["zeta"].start] = rng.uniform(-2, 2, n)  # zeta: keep exp(zeta^2) in a sane range
    t = rng.uniform(0, 20, n)
    args = (t[None, :], X, np.repeat(p[:, None], n, 1))
    out, scale = (np.asarray(a) for a in _identity_residuals().map(n)(*args))
    assert np.all(np.abs(out) <= 1e-9 * scale + 1e-300), np.max(np.abs(out) / scale)
    out, scale = (np.asarray(a) for a in _identity_residuals([0.5, 1.0, 1.0, 1.0, 1.5]).map(n)(*args))
    assert np.mean(np.abs(out[2]) > 1e-9 * scale[2]) > 0.95


def test_l1_norms_of_known_kernels():
    """int |e^{-a tau}| = 1/a; a lightly damped oscillator's |impulse response| against
    scipy's quad over its half-periods (independent). Upper bounds: within 1e-6 for the
    exponential, 1e-4 for the oscillator (measured 4e-5: the Taylor remainder, h^2 |f''| / 24)."""
    from scipy.integrate import quad

    from flexarm_sym.analysis.kernels import l1_norm_upper

    got = l1_norm_upper(np.array([1.0]), np.array([[-2.0]]), np.array([[1.0]]), 20.0, 2000)[0]
    assert 0.5 <= got <= 0.5 * (1 + 1e-6)
    zeta, w = 0.1, 3.0
    A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    wd = w * np.sqrt(1 - zeta**2)
    h = lambda tau: np.exp(-zeta * w * tau) * np.sin(wd * tau) / wd  # noqa: E731
    exact = sum(
        quad(lambda tau: abs(h(tau)), j * np.pi / wd, (j + 1) * np.pi / wd, epsabs=1e-14)[0] for j in range(200)
    )
    got = l1_norm_upper(np.array([1.0, 0.0]), A, np.array([[0.0], [1.0]]), 40.0 / (zeta * w), 20000)[0]
    assert exact <= got <= exact * (1 + 1e-4)


def test_tighter_bound_along_a_cvodes_run():
    """The sigma = 2500 variant of the designed preset (poles -1.5, no voltage limit; cvodes):
    every premise holds and Theorem 1's bound exists (4.5e5 rad, measured); the peak-to-peak
    bound (0.311 rad measured) and its two weaker variants (0.69 and 0.77 rad) sit between
    the observed max |z1| over [10, 20] s (0.240 rad) and Theorem 1's, and the bound with its
    decaying term is above |z1(t)| at every output time of the window."""
    from flexarm_sym.analysis.stability import tighter_bound

    s = fa.designed_settings().replace(
        {
            "observer.poles": [-1.5] * 5,
            "controller.sigma": [2500.0] * 3,
            "controller.v_max": math.inf,
            "controller.limit_compensation": False,
        }
    )
    assert s.simulation.integrator == "cvodes"
    cert = certificate(s, optimise_q=True)
    assert cert["premises_hold"]
    r = fa.simulate(s)
    assert r.success
    theorem = ultimate_bound(cert, r)["bound"]
    tb = tighter_bound(r)
    observed = tb["observed_max_abs_z1"]
    assert observed <= tb["bound"] < 2 * observed and tb["pointwise_holds"]
    for key in ("bound", "bound_quadratic", "bound_from_model_error"):
        assert observed <= tb[key] < 1e-3 * theorem, key
    assert observed == pytest.approx(np.abs(r.signals["y"] - r.signals["y_r"])[r.t >= 10.0].max())


def test_stability_tighter_flag(capsys):
    """--tighter on the designed preset (Theorem 1 gives no bound there): 0.0351 rad against an
    observed 0.0206 rad (measured); on the paper's diverging loop no bound and the reason."""
    assert main(["stability", "--set", "preset=designed", "--tighter", "--json"]) == 0
    tb = json.loads(capsys.readouterr().out)["tighter_bound"]
    assert tb["observed_max_abs_z1"] <= tb["bound"] < 2 * tb["observed_max_abs_z1"] and tb["pointwise_holds"]
    assert main(["stability", "--tighter"]) == 0
    assert "no peak-to-peak bound: no bound from a run that did not reach its end" in capsys.readouterr().out


# The issue's loop that Theorem 1 proves: the designed preset with poles at -1.5, sigma = 2500,
# no voltage limit and no limit compensation (C = 1.35e-3 with --q-opt, every premise holding).
PROVED_LOOP = {
    "observer.poles": [-1.5] * 5,
    "controller.sigma": [2500.0] * 3,
    "controller.v_max": math.inf,
    "controller.limit_compensation": False,
}


def _with_field(s, section: str, name: str, value: float):
    """``s`` with ``<section>.<name> = value`` alone, past validation (an encoder without a sampled
    controller is refused by the settings, but the premise reads the resolution by itself)."""
    return dataclasses.replace(s, **{section: dataclasses.replace(getattr(s, section), **{name: value})})


DEPARTURES = {
    "no voltage limit": {"controller.v_max": 3000.0},
    "no limit compensation": {"controller.limit_compensation": True},
    "N(zeta) uncapped": {"controller.nussbaum_cap": 2.0},
    "zeta' not rate-limited": {"controller.nussbaum_rate_scale": 10.0},
    "evidence r5": {"controller.nussbaum_evidence": "z5"},
    "direction by N(zeta)": {"controller.direction": "identified"},
    "exact measurement": {"sensor.noise_std": 1e-6},
    "continuous-time controller": ("controller", "sample_period", 1e-3),
    "exact measurement (quantised)": ("sensor", "resolution", 2 * math.pi / 2**20),
    "backstepping law": {"controller.law": "flatness"},
    "fuzzy systems carry all of f_k": {"fuzzy.prior": "nominal"},
}


def test_the_proved_loop_has_C_and_every_premise_named(capsys):
    """The issue's command: C = 1.35e-3 (docs/stability.md), every premise holding, each of
    PREMISE_NAMES reported, the structural ones last."""
    from flexarm_sym.analysis.stability import PREMISE_NAMES, STRUCTURAL_PREMISES

    over = ["preset=designed", "observer.poles=[-1.5,-1.5,-1.5,-1.5,-1.5]", "controller.sigma=[2500.0,2500.0,2500.0]"]
    over += ["controller.v_max=inf", "controller.limit_compensation=false"]
    assert main(["stability", "--json", *(a for o in over for a in ("--set", o)), "--q-opt"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["premises_hold"] and data["failing_premises"] == [] and list(data["premises"]) == list(PREMISE_NAMES)
    assert data["C"] == pytest.approx(1.35e-3, rel=5e-3)  # the 3 digits docs/stability.md gives
    assert set(STRUCTURAL_PREMISES) <= set(data["premises"]) and len(STRUCTURAL_PREMISES) == 10


@pytest.mark.parametrize("name", list(DEPARTURES))
def test_each_departure_from_the_proved_loop_fails_by_name(name):
    """Adding any one structural departure to the proved loop: exactly that premise fails,
    C (and its binding term) is None, the message names it, and --bound refuses."""
    s = fa.designed_settings().replace(PROVED_LOOP)
    change = DEPARTURES[name]
    s = _with_field(s, *change) if isinstance(change, tuple) else s.replace(change)
    cert = certificate(s, optimise_q=True)
    premise = name.split(" (")[0]
    assert cert.failing_premises == [premise] and not cert.premises[premise]["holds"]
    assert cert.C is None and cert.C_binding is None and not cert.premises_hold
    assert f"no C and no bound: failing premise: {premise}" in cert.message
    # the gain premises are untouched: the same q and observer term as the proved loop
    assert cert.C_terms["observer"] == pytest.approx(1.35e-3, rel=5e-3)


def test_a_departure_at_its_default_value_is_no_departure():
    """Each structural setting at its default ("as in the paper") passes: a sample period and a
    resolution of 0, v_max and the Nussbaum cap and rate scale inf, evidence r5."""
    s = fa.designed_settings().replace(PROVED_LOOP)
    s = _with_field(_with_field(s, "controller", "sample_period", 0.0), "sensor", "resolution", 0.0)
    s = s.replace({"controller.nussbaum_cap": math.inf, "controller.nussbaum_rate_scale": math.inf})
    assert certificate(s, optimise_q=True).premises_hold
    assert fa.Settings().controller.nussbaum_evidence == "r5" and math.isinf(fa.Settings().controller.v_max)


@pytest.mark.parametrize(
    "over",
    [{"sensor.y_bias": 1e-3}, {"nominal.L": 0.11, "nominal.b_r": 0.6}],
    ids=["sensor bias", "nominal model off the arm"],
)
def test_bias_and_nominal_mismatch_are_covered_not_premises(over):
    """A constant sensor bias and a nominal model off the arm keep C (docs/stability.md, "Sensor
    bias and nominal model": the bias is the proved loop for the shifted arm x1 + y_bias, the
    mismatch lands in f2, f4, f5, which eq. (24)'s eps covers); C is the proved loop's, since
    neither enters the gains."""
    base = certificate(fa.designed_settings().replace(PROVED_LOOP), optimise_q=True)
    cert = certificate(fa.designed_settings().replace(PROVED_LOOP | over), optimise_q=True)
    assert cert.premises_hold and cert.C == base.C


def test_the_search_does_not_promise_gains_for_a_loop_outside_the_theorem():
    """search_feasible finds C > 0 for sigma = 2500 (poles near -1.5) in the proved loop; with the
    designed preset's 3-kV limit the same gains are no longer 'feasible', and the limit is named."""
    from flexarm_sym.analysis.stability import search_feasible

    s = fa.designed_settings().replace(PROVED_LOOP)
    ok = search_feasible(s)
    assert ok["feasible"] and ok["failing_premises"] == [] and ok["best"]["C"] > 0
    limited = search_feasible(s.replace({"controller.v_max": 3000.0}))
    assert not limited["feasible"] and limited["failing_premises"] == ["no voltage limit"]
    assert limited["rows"] == ok["rows"]  # what the gains would give the proved loop, unchanged
