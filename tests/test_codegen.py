"""Generated C: reproducible, compiles clean, equal to the CasADi VM and to cvodes; the float
build, the plain controller API and its SIL run; validate-c as a gate."""

import ctypes
import dataclasses
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.codegen import c_build
from flexarm_sym.codegen.codegen import (
    CFLAGS,
    FLOAT_EXP_LIMIT,
    INPUT_RANGES,
    N_PLANT,
    P_FLAGS,
    check,
    exported_functions,
    generate,
    guard_exp_of_squares,
    hand_written_files,
    params_files,
)
from flexarm_sym.codegen.validate_c import (
    DEPLOYED_PRESET,
    DEPLOYED_PRESETS,
    SIL_PYTHON_TOLERANCE,
    TIER3_TOLERANCE,
    TIER3_TOLERANCES,
    TIER4_CONSTANT,
    TIER4_MIN_ORDER,
    _random_inputs,
    tier3_rollout,
    tier4_controller,
    validate,
)
from flexarm_sym.model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, state_names
from flexarm_sym.outputs import to_json

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
# the Makefile's sanitizer flags without -g (which triples the compile time of flexarm.c)
SANITIZE = ["-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


def test_generated_folder_is_up_to_date():
    """CI's staleness guard: regenerating gives the committed bytes (both builds, shared files)."""
    assert check(GENERATED) == []


def test_generation_is_deterministic(tmp_path):
    a, b = generate(tmp_path / "a"), generate(tmp_path / "b")
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes()
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert {
        "flexarm_sym_version",
        "casadi_version",
        "options",
        "cflags",
        "p_names",
        "state_names",
        "controller_state_names",
        "functions",
        "sha256",
    } <= set(manifest)
    assert len(manifest["state_names"]) == N_STATES and len(manifest["controller_state_names"]) == N_STATES - N_PLANT
    assert manifest["flexarm_sym_version"] == fa.__version__
    assert [f["name"] for f in manifest["functions"]] == [f.name() for f in exported_functions()]
    float_manifest = json.loads((tmp_path / "a" / "manifest_f.json").read_text())
    assert float_manifest["options"]["casadi_real"] == "float"
    assert all(f["name"].startswith("flexarm_f_") for f in float_manifest["functions"])
    # one exp(zeta^2) per evaluation of the loop: 1 in the RHS, 4 RK4 stages, + the output v
    # (the float controller step is the increment's Function: the same stages)
    assert float_manifest["exp_guard"]["guarded_nodes"]["flexarm_f_controller_step"] == 5
    f_step = next(f for f in float_manifest["functions"] if f["name"] == "flexarm_f_controller_step")
    assert [o[0] for o in f_step["outputs"]] == ["v", "dxc"]
    assert float_manifest["exp_guard"]["guarded_nodes"]["flexarm_f_rk4_step"] == 4


def test_codegen_real_float_writes_only_the_float_build(tmp_path, capsys):
    from flexarm_sym.cli import main

    assert main(["codegen", "--out", str(tmp_path), "--real", "float"]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    shared = {"flexarm_constants.h", "flexarm_params.h", "flexarm_params.mk", *params_files(), *hand_written_files()}
    assert {"flexarm_f.c", "flexarm_f.h", "manifest_f.json"} | shared == names
    assert main(["codegen", "--out", str(tmp_path), "--real", "float", "--check"]) == 0
    assert main(["codegen", "--out", str(tmp_path), "--check"]) == 1  # the double build is missing
    assert "flexarm.c" in capsys.readouterr().err


def test_params_files_come_from_the_presets():
    assert params_files() == [f"params_{name}.txt" for name in fa.settings.PRESETS]
    for name in fa.settings.PRESETS:
        values = [float(v) for v in (GENERATED / f"params_{name}.txt").read_text().split()]
        np.testing.assert_array_equal(values, fa.parameter_vector(fa.preset(name)))


def test_codegen_check_cli_names_stale_files(tmp_path, capsys):
    from flexarm_sym.cli import main

    generate(tmp_path)
    (tmp_path / "flexarm.h").write_text("stale")
    assert main(["codegen", "--out", str(tmp_path), "--check"]) == 1
    assert "flexarm.h" in capsys.readouterr().err


def _macros(path: Path) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (.+)$", path.read_text(), re.M))


def test_constants_header_matches_the_model():
    """The header's sizes and indices against the model's own names (not its SLICES)."""
    m = _macros(GENERATED / "flexarm_constants.h")
    names = state_names()
    assert int(m["FLEXARM_N_P"]) == len(fa.parameter_names()) and int(m["FLEXARM_N_STATES"]) == len(names)
    n_plant = names.index("xh1")  # the plant's states come first
    assert int(m["FLEXARM_N_CONTROLLER"]) == len(names) - int(m["FLEXARM_N_PLANT"]) == len(names) - n_plant
    assert (
        int(m["FLEXARM_X_ZETA"]) == names.index("zeta") and int(m["FLEXARM_XC_ZETA"]) == names.index("zeta") - n_plant
    )
    assert int(m["FLEXARM_X_KAPPA"]) == names.index("kappa1_1") and int(m["FLEXARM_X_W"]) == names.index("w1")
    for i, s in enumerate(SIGNAL_NAMES):
        assert int(m[f"FLEXARM_SIGNAL_{s.upper()}"]) == i
    assert int(m["FLEXARM_P_CONTROLLER_C_0"]) == fa.parameter_names().index("controller.c[0]")
    flags = [int(v) for v in m["FLEXARM_P_FLAGS"].strip("{}").split(",")]
    assert [fa.parameter_names()[i] for i in flags] == list(P_FLAGS)
    assert m["FLEXARM_PRESET_NAMES"] == ", ".join(f'"{n}"' for n in fa.settings.PRESETS)


@needs_gcc
@pytest.mark.parametrize("source", ["flexarm.c", "flexarm_f.c"])
def test_generated_code_compiles_at_O3_with_warnings_as_errors(source, tmp_path):
    """(-O2 is what validate-c compiles with, below.)"""
    flags = [f if f != "-O2" else "-O3" for f in CFLAGS]
    proc = subprocess.run(
        ["gcc", *flags, "-c", str(GENERATED / source), "-o", str(tmp_path / "f.o")], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr


HAND_WRITTEN_C = [
    "flexarm_controller.c",
    "flexarm_f_controller.c",
    "flexarm_sil.c",
    "test_controller.c",
    "fuzz_flexarm.c",
    "cost_flexarm.c",
    "main.c",
    "test_flexarm.c",
]


@needs_gcc
def test_hand_written_c_compiles_with_warnings_as_errors(tmp_path):
    objs = c_build.compile_objects(GENERATED, tmp_path, HAND_WRITTEN_C)
    objs += c_build.compile_objects(
        GENERATED, tmp_path / "no_float", ["flexarm_sil.c"], extra=("-DFLEXARM_SIL_NO_FLOAT",)
    )
    assert all(o.exists() for o in objs)


# --------------------------------------------------------------------------- validate-c


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    """One validate-c run on the committed code; its build folder serves the tests below."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    build = tmp_path_factory.mktemp("build")
    result = validate(GENERATED, build=build)
    return {
        "result": result,
        "build": build,
        "checks": {c["check"]: c for c in result["checks"]},
        "lib": build / "libflexarm.so",
        "sil": build / "flexarm_sil",
    }


def test_validate_c_passes_on_the_committed_code(validated):
    r = validated["result"]
    assert r["passed"] and r["n_failed"] == 0, [c for c in r["checks"] if c["passed"] is False]
    na = [c["check"] for c in r["checks"] if c["passed"] is None]
    assert na == ["tier3_rollout[paper]"]
    names = [c["check"] for c in r["checks"]]
    for name in DEPLOYED_PRESETS:  # the controller-level checks run on the robust preset too
        for check_name in ("tier4_controller", "sil_vs_python", "float_vs_double", "sil_sample_period"):
            assert f"{check_name}[{name}]" in names
    assert r.flexarm_sym_version == fa.__version__
    assert r.settings_sha256 == {name: fa.settings.settings_hash(fa.preset(name)) for name in fa.settings.PRESETS}
    reason = validated["checks"]["tier3_rollout[paper]"]["reason"]
    # the reason is computed: zeta'(0) of the paper's loop and the compiled first steps
    assert "zeta'(0) = 4.98e+12" in reason and "finite at dt = none" in reason


def test_validate_c_exit_status_and_report(validated, monkeypatch, capsys):
    from flexarm_sym import cli
    from flexarm_sym.codegen import validate_c

    result = validated["result"]
    monkeypatch.setattr(validate_c, "validate", lambda src, **kw: result)
    assert cli.main(["validate-c"]) == 0
    out = capsys.readouterr().out
    assert "N/A  tier3_rollout[paper]" in out and "PASSED" in out and "FAIL " not in out
    checks = json.loads(to_json(result.checks))
    checks[-1]["passed"] = False
    broken = dataclasses.replace(result, checks=checks, passed=False)
    monkeypatch.setattr(validate_c, "validate", lambda src, **kw: broken)
    assert cli.main(["validate-c", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["passed"] is False


def test_tier1_and_tier2_on_the_committed_code(validated):
    c = validated["checks"]
    assert c["manifest"]["passed"] and c["manifest"]["differ"] == []  # the committed C is what its manifests say
    assert c["tier1_sizes"]["casadi_real_size"] == 8 and c["tier1_sizes"]["casadi_int_size"] == 8
    functions = c["tier2_functions"]["functions"]
    assert set(functions) == {f.name() for f in exported_functions()}
    assert all(r["bit_identical"] for r in functions.values()), functions


def test_tier3_rollout_matches_cvodes(validated):
    """The gate is set from the measured error with a margin (TIER3_TOLERANCE, module comment):
    designed and robust 4.9e-9 / 5.2e-9 rad at 6.25e-5 s against 1e-6; consistent 2.7e-5 against 1e-4."""
    checks = validated["checks"]
    for name in ("designed", "robust", "consistent"):
        r = checks[f"tier3_rollout[{name}]"]
        assert r["passed"] and r["tolerance"] == TIER3_TOLERANCES.get(name, TIER3_TOLERANCE), r
        assert r["max_abs_error"] <= r["tolerance"]
    # the margin is what the comment says: two orders of magnitude, not four
    assert 50 * checks["tier3_rollout[designed]"]["max_abs_error"] <= TIER3_TOLERANCE
    assert 1000 * checks["tier3_rollout[designed]"]["max_abs_error"] > TIER3_TOLERANCE


def test_tier3_fails_when_the_smallest_step_cannot_follow_the_loop(validated):
    """RK4 at 5e-4 s on the consistent preset is 0.07 rad off cvodes within 2 s: the check says so."""
    r = tier3_rollout(validated["lib"], "consistent", t_end=2.0, dts=(5e-4,))
    assert r["passed"] is False and r["max_abs_error"] > TIER3_TOLERANCE


@pytest.mark.parametrize("name", DEPLOYED_PRESETS)
def test_tier4_sampled_controller_is_first_order_with_a_bounded_constant(validated, name):
    """Measured on both presets: 1.21e-3 ... 2.46e-4 rad at 5e-4 ... 6.25e-5 s (order 0.77,
    max |dy| / dt = 3.9 rad/s against the gate's 10)."""
    r = validated["checks"][f"tier4_controller[{name}]"]
    errs = [row["max_abs_error"] for row in r["table"]]
    assert r["passed"] and r["order"] >= TIER4_MIN_ORDER and len(errs) >= 3, r
    assert all(row["max_abs_error"] <= TIER4_CONSTANT * row["dt"] for row in r["table"])
    assert errs == sorted(errs, reverse=True)


def test_tier4_fails_on_a_controller_that_is_not_the_loops(validated, tmp_path):
    """The API run with gains c 1.5 times the loop's: the difference does not shrink with dt
    (order near 0, max |dy| / dt far above the constant), and the check says so."""
    r = tier4_controller(
        validated["lib"],
        validated["sil"],
        tmp_path,
        t_end=2.0,
        dts=(1e-3, 5e-4, 2.5e-4),
        controller_overrides={"controller.c": [3.0, 3.0, 3.0, 3.0, 3.0]},
    )
    assert r["passed"] is False and (r["order"] < TIER4_MIN_ORDER or r["error_constant"] > TIER4_CONSTANT), r


@pytest.mark.parametrize("name", DEPLOYED_PRESETS)
def test_c_sil_equals_the_python_sampled_simulation(validated, name):
    """The C SIL and flexarm_sym.simulate run the same Functions (sensor, controller step, plant
    substeps) on the same noise: measured bit for bit; the gate is SIL_PYTHON_TOLERANCE (1e-9 rad,
    what an FMA in either compiler could make of one rounding)."""
    r = validated["checks"][f"sil_vs_python[{name}]"]
    assert r["passed"] and r["max_abs_dy"] <= SIL_PYTHON_TOLERANCE and r["samples"] == 5000, r
    assert r["substeps"] == r["sil_substeps"]


def test_c_sil_equals_simulate_with_an_encoder_an_offset_and_noise(validated, tmp_path):
    """The same comparison through fa.simulate itself (not march) on a setting with every part of
    the sensor: 2^20 counts, 1e-4 rad offset, 1e-7 rad noise, Ts = 1 ms, plant substeps of 2.5e-4 s."""
    from flexarm_sym.codegen.validate_c import sil_vs_python

    s = fa.preset("designed").replace(
        {
            "controller.sample_period": 1e-3,
            "sensor.resolution": 2 * math.pi / 2**20,
            "sensor.y_bias": 1e-4,
            "sensor.noise_std": 1e-7,
            "sensor.noise_seed": 5,
        }
    )
    r = sil_vs_python(validated["sil"], tmp_path, "sensor", settings=s, t_final=2.0)
    assert r["passed"] and r["max_abs_dy"] <= SIL_PYTHON_TOLERANCE, r
    sim = fa.simulate(s.replace({"simulation.t_final": 2.0, "simulation.dt_out": 1e-3}))
    trace = c_build.read_trace(tmp_path / "silpy_sensor.csv")
    n = min(len(trace["y"]), sim.n_grid)
    assert n == 2000
    assert np.abs(trace["y"][:n] - sim.X[:n, 0]).max() <= SIL_PYTHON_TOLERANCE


def test_plain_api_around_the_plant_equals_the_generated_functions_called_from_python(validated, tmp_path):
    """The SIL program (flexarm_ctrl_* around flexarm_plant_step, plant step = Ts, exact y) against
    the generated controller start, controller and plant steps called one by one through
    casadi.external."""
    lib, dt, n = validated["lib"], 5e-4, 400
    p = fa.parameter_vector(fa.preset(DEPLOYED_PRESET))
    ctrl, plant = ca.external("flexarm_controller_step", str(lib)), ca.external("flexarm_plant_step", str(lib))
    ref = ca.external("flexarm_reference", str(lib))
    X0 = np.asarray(ca.external("flexarm_initial_state", str(lib))(p)).ravel()
    start = ca.external("flexarm_controller_initial_state", str(lib))
    x = X0[:N_PLANT].copy()
    xc, ys = np.asarray(start(x[0], p)).ravel(), []
    for k in range(n):
        ys.append(x[0])
        yr, yrd = (float(v) for v in ref(k * dt, p))
        v, xc_next = ctrl(k * dt, x[0], yr, yrd, xc, p, dt)
        x, xc = np.asarray(plant(k * dt, x, v, p, dt)).ravel(), np.asarray(xc_next).ravel()
    params = c_build.write_params(tmp_path / "p.txt", p)
    c_build.run_sil(validated["sil"], params, n * dt, dt, plant_dt=dt, trace=tmp_path / "t.csv")
    np.testing.assert_array_equal(c_build.read_trace(tmp_path / "t.csv")["y"], ys)


@pytest.mark.parametrize("name", DEPLOYED_PRESETS)
def test_float_build_follows_the_double_build(validated, name):
    """Tracking within 10 % and the voltage: the compensated state sum brings RMS |v_f - v_d| from
    1434 V to ~44 V, within twice what float-rounded inputs alone cost the double build (~36 V)."""
    r = validated["checks"][f"float_vs_double[{name}]"]
    assert r["passed"] and r["rms_relative_difference"] <= 0.1, r
    assert r["double"]["targets_met"] and r["float"]["targets_met"]
    assert r["rms_v_difference"] <= 2 * r["rms_v_difference_float_inputs"]
    assert r["rms_v_difference"] <= 0.25 * r["max_abs_v_double"]  # 18 %; 580 % before the fix


@pytest.mark.parametrize("name", DEPLOYED_PRESETS)
def test_sil_largest_sample_period(validated, name):
    r = validated["checks"][f"sil_sample_period[{name}]"]
    assert r["passed"] and r["largest_Ts"] is not None
    met = [row["Ts"] for row in r["rows"] if row["targets_met"]]
    missed = [row["Ts"] for row in r["rows"] if not row["targets_met"]]
    assert max(met) == r["largest_Ts"] and min(missed) > r["largest_Ts"]
    # five bisections of the bracket (1e-3, 2e-3) s: within 1e-3 / 32 of the first miss
    assert min(missed) - r["largest_Ts"] <= 1e-3 / 2**5 + 1e-12
    # the design finding the README states: a 16-bit encoder misses the targets at every Ts
    enc = {e["bits"]: e for e in r["encoders"]}
    assert enc[16]["largest_Ts"] is None and enc[20]["largest_Ts"] is not None


def test_sil_at_a_short_sample_period_reproduces_the_continuous_loop(validated, tmp_path):
    """Independent of the C: cvodes on the Python model. The sampled loop's statistics differ
    by O(Ts^2) (measured 0.5 % at 1.25e-4 s, 0.12 % at 6.25e-5 s); ask for 0.5 %."""
    from flexarm_sym.simulation.summary import summarise

    s = summarise(fa.simulate(fa.preset(DEPLOYED_PRESET)))
    params = c_build.write_params(tmp_path / "p.txt", fa.parameter_vector(fa.preset(DEPLOYED_PRESET)))
    out = c_build.run_sil(validated["sil"], params, 20.0, 6.25e-5)
    assert out["rms_error_after_5s"] == pytest.approx(s["rms_error_after_5s"], rel=5e-3)
    assert out["max_abs_error_after_5s"] == pytest.approx(s["max_abs_error_after_5s"], rel=5e-3)


def _copy_generated(dst: Path) -> Path:
    shutil.copytree(GENERATED, dst)
    return dst


def test_validate_c_exits_1_on_a_changed_constant(tmp_path, capsys):
    """pi in the controller step's Nussbaum gain, one ulp up: tier 2 names the function."""
    from flexarm_sym.cli import main

    src = _copy_generated(tmp_path / "src")
    text = (src / "flexarm.c").read_text()
    start = text.index("/* flexarm_controller_step:")
    old = "=3.1415926535897931e+00;"
    at = text.index(old, start)
    (src / "flexarm.c").write_text(text[:at] + "=3.1415926535897936e+00;" + text[at + len(old) :])
    assert main(["validate-c", "--src", str(src), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    checks = {c["check"]: c for c in result["checks"]}
    assert (
        checks["manifest"]["passed"] is False and "flexarm.c differ from the manifest" in checks["manifest"]["reason"]
    )
    assert checks["tier1_sizes"]["passed"] and checks["tier2_functions"]["passed"] is False
    assert not checks["tier2_functions"]["functions"]["flexarm_controller_step"]["bit_identical"]
    assert checks["tier2_functions"]["functions"]["flexarm_closed_loop"]["bit_identical"]
    assert "not run: tier2_functions failed" in checks["tier4_controller[designed]"]["reason"]


def test_validate_c_exits_1_on_a_float_library_loaded_as_double(tmp_path, capsys):
    from flexarm_sym.cli import main

    src = _copy_generated(tmp_path / "src")
    (src / "flexarm.c").write_text((GENERATED / "flexarm_f.c").read_text().replace("flexarm_f_", "flexarm_"))
    assert main(["validate-c", "--src", str(src), "--json"]) == 1
    checks = {c["check"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    assert checks["tier1_sizes"]["passed"] is False and checks["tier1_sizes"]["casadi_real_size"] == 4
    assert checks["manifest"]["passed"] is False and checks["manifest"]["differ"] == ["flexarm.c"]
    assert all(c["passed"] is None for name, c in checks.items() if name not in ("manifest", "tier1_sizes"))


def test_validate_c_without_gcc_is_one_line_and_status_2(tmp_path, monkeypatch, capsys):
    from flexarm_sym.cli import main

    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main(["validate-c", "--src", str(GENERATED)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler 'gcc'" in err[0]


# --------------------------------------------------------------------------- float build and its guard


def test_guard_replays_the_graph_exactly_and_clamps_only_exp_of_squares(rng):
    for fn in exported_functions():
        if not fn.is_a("SXFunction"):
            continue
        same, n = guard_exp_of_squares(fn, 1e300, "same")  # the clamp is present but never active
        for args in _random_inputs(fn, rng, 50):
            for u, w in zip(fn.call(args), same.call(args)):
                u, w = np.asarray(u), np.asarray(w)
                assert ((u == w) | (np.isnan(u) & np.isnan(w))).all(), fn.name()
    signals = next(f for f in exported_functions() if f.name() == "flexarm_signals")
    guarded, n = guard_exp_of_squares(signals, FLOAT_EXP_LIMIT, "g")
    assert n == 1
    X, p = np.zeros(N_STATES), fa.parameter_vector(fa.preset("designed"))
    i_n = SIGNAL_NAMES.index("N")
    for zeta in (3.0, math.sqrt(FLOAT_EXP_LIMIT), 10.0, 20.0):
        X[SLICES["zeta"].start] = zeta
        exact = math.exp(zeta**2) * math.cos(math.pi * zeta / 2)
        clamped = math.exp(min(zeta**2, FLOAT_EXP_LIMIT)) * math.cos(math.pi * zeta / 2)
        assert float(signals(0, X, p)[i_n]) == pytest.approx(exact, rel=1e-12)
        assert float(guarded(0, X, p)[i_n]) == pytest.approx(clamped, rel=1e-12)


def _call(lib: ctypes.CDLL, name: str, args: list, real: type) -> list[np.ndarray]:
    """Call a generated function (CasADi's arg/res/iw/w convention) of a library of ``real``."""
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, name + "_work")(*map(ctypes.byref, sizes))
    n_arg, n_res, n_iw, n_w = (max(1, s.value) for s in sizes)
    sparsity = getattr(lib, name + "_sparsity_out")
    sparsity.restype = ctypes.POINTER(ctypes.c_longlong)
    ins = [np.ascontiguousarray(np.atleast_1d(a), dtype=real) for a in args]
    outs = []
    for i in range(getattr(lib, name + "_n_out")()):
        sp = sparsity(i)
        outs.append(np.zeros(sp[0] * sp[1], dtype=real))
    arg = (ctypes.c_void_p * n_arg)(*[a.ctypes.data for a in ins])
    res = (ctypes.c_void_p * n_res)(*[o.ctypes.data for o in outs])
    iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w, dtype=real)
    assert getattr(lib, name)(arg, res, iw.ctypes.data_as(ctypes.c_void_p), w.ctypes.data_as(ctypes.c_void_p), 0) == 0
    return outs


def test_float_guard_keeps_exp_of_zeta_squared_finite_at_the_boundary(validated):
    """The compiled float build's N(zeta) at, below and above |zeta| = sqrt(88)."""
    lib = ctypes.CDLL(
        str(c_build.link([validated["build"] / "flexarm_f.o"], validated["build"] / "libflexarm_f.so", shared=True))
    )
    assert lib.flexarm_f_casadi_real_size() == 4
    p = fa.parameter_vector(fa.preset("designed"))
    bound = math.sqrt(FLOAT_EXP_LIMIT)
    i_n = SIGNAL_NAMES.index("N")
    for zeta in (bound * (1 - 1e-4), bound, bound * (1 + 1e-4), 10.0, 26.6, 1e3, -bound * (1 + 1e-4)):
        X = np.zeros(N_STATES)
        X[SLICES["zeta"].start] = zeta
        z = float(np.float32(zeta))
        n = float(_call(lib, "flexarm_f_signals", [0.0, X, p], np.float32)[i_n][0])
        expected = math.exp(min(z * z, FLOAT_EXP_LIMIT)) * math.cos(math.pi * z / 2)
        assert math.isfinite(n)
        # float rounding of zeta^2 ~ 88 (6e-8 relative) moves exp by ~5e-6; cos near a zero more
        assert n == pytest.approx(expected, rel=1e-4), zeta
    assert math.exp(89.0) > float(np.finfo(np.float32).max)  # what the guard prevents: exp(89) overflows a float


# --------------------------------------------------------------------------- what the controller knows


def _deps(manifest: str) -> dict[str, list[str]]:
    m = json.loads((GENERATED / manifest).read_text())
    return {f["name"]: f["p_dependencies"] for f in m["functions"]}


FORBIDDEN = ("arm.", "dead_zone.", "sensor.", "initial.x[")


def test_manifest_lists_the_p_dependencies_and_the_controller_api_reads_no_plant_sensor_or_true_start():
    """Everything flexarm_controller.h calls (manifest.json's controller_api), in both builds."""
    deps = _deps("manifest.json")
    api = json.loads((GENERATED / "manifest.json").read_text())["controller_api"]
    assert api == ["controller_step", "controller_initial_state"]
    for build, prefix in (("manifest.json", "flexarm_"), ("manifest_f.json", "flexarm_f_")):
        for fn in api:
            read = _deps(build)[prefix + fn]
            assert not [n for n in read if n.startswith(FORBIDDEN)], (build, fn)
    ctrl = deps["flexarm_controller_step"]
    # the nominal dead zone (the observer's u_obs) and the nominal arm (the sign identifier's predictors)
    assert [n for n in ctrl if n.startswith("nominal.")] == [
        n for n in fa.parameter_names() if n.startswith("nominal.")
    ]
    init = deps["flexarm_controller_initial_state"]
    assert "nominal.K" in init and "initial.xhat[1]" in init
    assert {n.split(".")[0] for n in deps["flexarm_plant_step"]} == {"arm", "dead_zone"}
    assert {n.split(".")[0] for n in deps["flexarm_sensor"]} == {"sensor"}
    assert _deps("manifest_f.json")["flexarm_f_controller_step"] == ctrl


def test_controller_api_functions_read_no_plant_entry_by_their_jacobian():
    """Independent of the manifest: the Jacobian sparsity of the exported Functions themselves."""
    names = fa.parameter_names()
    for fn in exported_functions() + exported_functions("float"):
        if not fn.name().endswith(("_controller_step", "_controller_initial_state")):
            continue
        ip = fn.index_in("p")
        read = set()
        for o in range(fn.n_out()):
            read |= {names[j] for j in set(fn.jac_sparsity(o, ip).get_col())}
        assert read and not [n for n in read if n.startswith(FORBIDDEN)], fn.name()


def test_p_dependencies_agree_with_perturbing_p(rng):
    """Independent of the Jacobian's sparsity: perturbing an entry the list leaves out changes
    no output bit; perturbing a listed continuous entry of the controller or plant step
    changes some output at some of the points (the reference's join entries act only for
    t < join_time, which random points rarely hit, so only the first half is asked of it)."""
    names = fa.parameter_names()
    deps = _deps("manifest.json")
    for fn in exported_functions():
        if fn.name() not in (
            "flexarm_controller_step",
            "flexarm_plant_step",
            "flexarm_reference",
            "flexarm_controller_initial_state",
        ):
            continue
        listed = set(deps[fn.name()])
        points = _random_inputs(fn, rng, 30)
        ip = fn.index_in("p")
        for j, name in enumerate(names):
            changed = False
            for args in points:
                bumped = [np.array(a, dtype=float, copy=True) for a in args]
                bumped[ip][j] = bumped[ip][j] * 1.3 + 0.1
                a, b = fn.call(args), fn.call(bumped)
                changed |= any(not np.array_equal(np.asarray(u), np.asarray(w), equal_nan=True) for u, w in zip(a, b))
            # an entry at inf in every point (an option that is off: nussbaum_cap, rate_scale,
            # v_max unlimited) stays inf when bumped, so it cannot show a change
            off = all(not np.isfinite(args[ip][j]) for args in points)
            if name not in listed:
                assert not changed, (fn.name(), name)
            elif name not in P_FLAGS and not off and fn.name() in ("flexarm_controller_step", "flexarm_plant_step"):
                assert changed, (fn.name(), name)


# --------------------------------------------------------------------------- C programs


def test_designed_run_stays_inside_the_documented_ranges():
    r = fa.simulate(fa.preset("designed"))
    X, s = r.X, r.signals
    zi = SLICES["zeta"].start
    xc = np.delete(X[:, N_PLANT:], zi - N_PLANT, axis=1)
    assert np.abs(xc).max() <= INPUT_RANGES["state"] / 2  # measured 3.5
    assert np.abs(X[:, zi]).max() <= INPUT_RANGES["zeta"]
    x = X[:, SLICES["x"]]
    assert np.abs(x[:, 1:4]).max() <= INPUT_RANGES["state"] and np.abs(x[:, 4]).max() <= INPUT_RANGES["current"]
    assert max(np.abs(x[:, 0]).max(), np.abs(s["y_r"]).max()) <= INPUT_RANGES["y"]
    assert np.abs(s["y_r_dot"]).max() <= INPUT_RANGES["y_r_dot"]
    assert INPUT_RANGES["dt_min"] <= 2.5e-4 <= INPUT_RANGES["dt_max"]


def _make_copy(tmp_path):
    for name in GENERATED.iterdir():
        if name.is_file():
            shutil.copy(name, tmp_path / name.name)
    return tmp_path


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("gcc") is None, reason="make/gcc missing")
def test_make_test_runs_the_example_the_api_test_and_the_sil(tmp_path):
    work = _make_copy(tmp_path)
    proc = subprocess.run(["make", "-s", "-j2", "test"], cwd=work, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (work / "libflexarm.a").exists() and (work / "libflexarm_f.a").exists()
    last = (work / "run.csv").read_text().strip().splitlines()[-1].split(",")
    assert float(last[0]) == pytest.approx(20.0) and abs(float(last[1]) - float(last[2])) < 0.05
    assert re.search(r"^(\d+) checks passed, 0 failed, 0 heap calls$", proc.stdout, re.M)
    sil = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [s["resolution"] for s in sil] == [0, 2 * math.pi / 2**20] and all(s["targets_met"] for s in sil)


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    """Both generated builds compiled once with ASan + UBSan, for the C tests below."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    build = tmp_path_factory.mktemp("sanitized")
    c_build.compile_objects(GENERATED, build, ["flexarm.c", "flexarm_f.c"], extra=SANITIZE)
    return build


def _sanitized_exe(sanitized: Path, sources: list[str], objects: list[str], name: str) -> Path:
    objs = c_build.compile_objects(GENERATED, sanitized / name, sources, extra=SANITIZE)
    return c_build.link([*objs, *(sanitized / o for o in objects)], sanitized / name / name, extra=SANITIZE)


def _clean(proc) -> bool:
    return "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr


@needs_gcc
@pytest.mark.parametrize("name", DEPLOYED_PRESETS)
def test_fuzz_controller_and_rk4_step_under_sanitizers(sanitized, name):
    """1e5 seeded random and extreme inputs: no crash, no sanitizer report, every output of an
    in-range case finite in both builds (the header's figures: 0 of 30110, designed and robust)."""
    exe = _sanitized_exe(sanitized, ["fuzz_flexarm.c"], ["flexarm.o", "flexarm_f.o"], "fuzz")
    proc = subprocess.run(
        [str(exe), str(GENERATED / f"params_{name}.txt"), "100000", "1"], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0 and _clean(proc), proc.stderr[-2000:]
    r = json.loads(proc.stdout)
    for fn in ("controller_step", "rk4_step", "f_controller_step"):
        assert r[fn]["nonfinite_in_range"] == 0 and r[fn]["in_range"] > 29000 and r[fn]["extreme"] > 19000
    assert r["controller_step"]["nonfinite_extreme"] > 0  # the extreme cases do reach non-finite outputs
    header = (GENERATED / "flexarm_controller.h").read_text()
    assert f"0 non-finite in {r['controller_step']['in_range']}" in header
    assert f"0 in {r['rk4_step']['in_range']} RK4 cases" in header


@needs_gcc
def test_fuzz_reports_non_finite_outputs(sanitized):
    """The same driver on the paper's p (its closed loop overflows within a step) exits 1."""
    exe = _sanitized_exe(sanitized, ["fuzz_flexarm.c"], ["flexarm.o", "flexarm_f.o"], "fuzz")
    proc = subprocess.run(
        [str(exe), str(GENERATED / "params_paper.txt"), "2000", "1"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 1 and _clean(proc)
    # the closed loop's RK4 step: its stages recompute v from zeta (the sampled controller step,
    # which holds v over its stages, stays finite on these cases: 0 of 597)
    assert json.loads(proc.stdout)["rk4_step"]["nonfinite_in_range"] > 0


@needs_gcc
def test_step_functions_survive_extreme_states_under_sanitizers(sanitized):
    """NaN, +-inf, +-1e300 and 0 in X, xc and p through every step function: no sanitizer report."""
    exe = _sanitized_exe(sanitized, ["test_flexarm.c"], ["flexarm.o"], "extreme")
    proc = subprocess.run([str(exe), str(GENERATED / "params_paper.txt")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and _clean(proc), proc.stderr[-1500:]
    assert proc.stdout.strip() == "168 calls"  # 7 extremes x 3 modes x 8 functions


@needs_gcc
def test_example_survives_extreme_parameters_under_sanitizers(sanitized, tmp_path):
    exe = _sanitized_exe(sanitized, ["main.c"], ["flexarm.o"], "example")
    base = (GENERATED / "params_designed.txt").read_text().split()
    for i, bad in enumerate(["nan", "inf", "-inf", "1e300", "-1e300", "0"]):
        values = list(base)
        for j in range(i, len(values), 7):
            values[j] = bad
        path = tmp_path / f"p{i}.txt"
        path.write_text("\n".join(values) + "\n")
        proc = subprocess.run([str(exe), str(path), "0.002", "2.5e-4"], capture_output=True, text=True, timeout=120)
        assert proc.returncode in (0, 3) and _clean(proc), (bad, proc.returncode, proc.stderr[-1500:])


@pytest.mark.skipif(shutil.which("valgrind") is None or shutil.which("gcc") is None, reason="valgrind/gcc missing")
def test_example_is_clean_under_valgrind(validated):
    build = validated["build"]
    obj = c_build.compile_objects(GENERATED, build / "example", ["main.c"])
    exe = c_build.link([*obj, build / "flexarm.o"], build / "example" / "flexarm_main")
    proc = subprocess.run(
        [
            "valgrind",
            "--error-exitcode=99",
            "--leak-check=full",
            str(exe),
            str(GENERATED / "params_designed.txt"),
            "0.01",
            "2.5e-4",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


def _api_test(validated, tmp_path, edits=()) -> subprocess.CompletedProcess:
    """test_controller.c against the plain API, with flexarm_controller_impl.h edited by ``edits``."""
    src = _make_copy(tmp_path)
    impl = src / "flexarm_controller_impl.h"
    for old, new in edits:
        assert old in impl.read_text()
        impl.write_text(impl.read_text().replace(old, new))
    build = validated["build"]
    objs = c_build.compile_objects(
        src, tmp_path / "b", ["test_controller.c", "flexarm_controller.c", "flexarm_f_controller.c"]
    )
    exe = c_build.link(
        [*objs, build / "flexarm.o", build / "flexarm_f.o"],
        tmp_path / "test_controller",
        extra=["-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free"],
    )
    return subprocess.run([str(exe), str(src / "params_designed.txt")], capture_output=True, text=True, timeout=300)


def test_plain_api_c_test(validated, tmp_path):
    proc = _api_test(validated, tmp_path)
    assert proc.returncode == 0 and re.match(r"\d+ checks passed, 0 failed, 0 heap calls", proc.stdout), proc.stderr


@pytest.mark.parametrize(
    "edits, message",
    [
        (
            [
                ("#include <string.h>", "#include <string.h>\n#include <stdlib.h>"),
                ("  ctx->k += 1;", "  ctx->k += 1;\n  { void* volatile q = malloc(1); free(q); }"),
            ],
            "no heap call",
        ),
        ([("  for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) ctx->xc[i] = ctx->xc_next[i];\n", "")], "bit for bit"),
        ([("  ctx->k += 1;", "")], "t advances"),
    ],
)
def test_plain_api_c_test_fails_on_a_broken_api(validated, tmp_path, edits, message):
    proc = _api_test(validated, tmp_path, edits)
    assert proc.returncode == 1 and message in proc.stderr, (proc.stdout, proc.stderr)


def test_no_writable_global_state_in_the_libraries(validated):
    """No .data or .bss symbol in the generated builds or the plain API (two contexts share nothing)."""
    build = validated["build"]
    for obj in ("flexarm.o", "flexarm_f.o", "flexarm_controller.o", "flexarm_f_controller.o"):
        out = subprocess.run(["nm", str(build / obj)], capture_output=True, text=True, check=True).stdout
        writable = [
            line
            for line in out.splitlines()
            if len(line.split()) >= 2 and line.split()[-2] in {"D", "d", "B", "b", "C", "G", "g", "S", "s"}
        ]
        assert writable == [], (obj, writable)


# --------------------------------------------------------------------------- size and cost


def test_footprint_on_a_known_call_graph(tmp_path):
    """.text and stack of a three-function program, against nm and -fstack-usage directly."""
    from flexarm_sym.codegen.c_cost import call_graph, footprint, symbol_sizes
    from flexarm_sym.errors import CodegenError

    (tmp_path / "g.c").write_text(
        "double leaf(double x) { volatile double a[16]; int i; for (i = 0; i < 16; ++i) a[i] = x * i; return a[3]; }\n"
        "double mid(double x) { volatile double b[8]; b[0] = x; return leaf(b[0]) + 1; }\n"
        "double top(double x) { return mid(x) + leaf(x); }\n"
        "int rec(int n) { return n > 0 ? rec(n - 1) + 1 : 0; }\n"
    )
    obj = c_build.compile_objects(
        tmp_path, tmp_path, ["g.c"], cflags=["-O0", "-fstack-usage", "-fcallgraph-info=su", "-ffunction-sections"]
    )[0]
    frames, calls = call_graph([obj.with_suffix(".ci")])
    sizes = symbol_sizes([obj])
    su = {
        line.split("\t")[0].rsplit(":", 1)[-1]: int(line.split("\t")[1])
        for line in obj.with_suffix(".su").read_text().splitlines()
    }
    f = footprint("top", frames, calls, sizes)
    assert f["functions"] == ["leaf", "mid", "top"] and f["bounded"]
    assert f["text_bytes"] == sizes["top"] + sizes["mid"] + sizes["leaf"]
    assert f["stack_bytes"] == su["top"] + su["mid"] + su["leaf"]
    with pytest.raises(CodegenError, match="recursion"):
        footprint("rec", frames, calls, sizes)


def test_cost_program_runs(validated):
    build = validated["build"]
    obj = c_build.compile_objects(GENERATED, build / "cost", ["cost_flexarm.c", "flexarm_controller.c"])
    exe = c_build.link([*obj, build / "flexarm.o"], build / "cost" / "cost_flexarm")
    proc = subprocess.run(
        [str(exe), str(GENERATED / "params_designed.txt"), "200"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["n"] == 200 and all(r[k] > 0 for k in ("ctrl_step_ns", "closed_loop_ns", "rk4_step_ns"))


# --------------------------------------------------------------------------- a folder for the user's settings


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    """`flexarm codegen --set ... --name myarm --specialize` into an empty folder (no compiler needed)."""
    from flexarm_sym.cli import main

    out = tmp_path_factory.mktemp("user") / "gen"
    args = ["codegen", "--out", str(out), "--set", "preset=designed", "--set", "arm.J1=40", "--name", "myarm"]
    assert main([*args, "--specialize"]) == 0
    return out, fa.preset("designed").replace({"arm.J1": 40.0})


def test_codegen_for_the_users_settings_writes_their_p_and_the_hand_written_c(user_folder):
    out, s = user_folder
    names = {p.name for p in out.iterdir()}
    assert {"params_myarm.txt", "settings_myarm.toml", "flexarm_params.h", "CMakeLists.txt", "README.txt"} <= names
    assert set(hand_written_files()) <= names and not [n for n in names if n.startswith("params_designed")]
    values = [float(v) for v in (out / "params_myarm.txt").read_text().split()]
    np.testing.assert_array_equal(values, fa.parameter_vector(s))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["params"] == [
        {
            "name": "myarm",
            "file": "params_myarm.txt",
            "header": "flexarm_params.h",
            "array": "flexarm_p_myarm",
            "settings_sha256": fa.settings.settings_hash(s),
            "settings": "settings_myarm.toml",
        }
    ]
    assert fa.settings.settings_hash(
        fa.settings.load_settings(out / "settings_myarm.toml")
    ) == fa.settings.settings_hash(s)
    assert "PARAMS = params_myarm.txt" in (out / "flexarm_params.mk").read_text()
    for name in hand_written_files():  # copied as shipped
        assert (out / name).read_bytes() == (GENERATED / name).read_bytes()


def test_codegen_check_reads_the_folders_own_settings(user_folder, capsys):
    from flexarm_sym.cli import main

    out, _ = user_folder
    assert main(["codegen", "--out", str(out), "--check"]) == 0
    assert "up to date" in capsys.readouterr().out


@needs_gcc
def test_params_header_holds_the_same_numbers_as_the_txt(user_folder, tmp_path):
    """flexarm_params.h compiled and printed with %.17g: the p file's numbers, bit for bit."""
    out, s = user_folder
    (tmp_path / "print.c").write_text(
        '#include <stdio.h>\n#include "flexarm_params.h"\n'
        'int main(void) { int i; for (i = 0; i < FLEXARM_N_P; ++i) printf("%.17g\\n", flexarm_p_myarm[i]); '
        "return 0; }\n"
    )
    exe = tmp_path / "print"
    proc = subprocess.run(
        ["gcc", *CFLAGS, "-I", str(out), str(tmp_path / "print.c"), "-o", str(exe)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    printed = [float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()]
    np.testing.assert_array_equal(printed, fa.parameter_vector(s))


def test_specialized_functions_equal_the_generic_ones(user_folder, rng):
    """In the VM, independent of the C: the folded step and start against the generic Functions with
    p at random states (1e-12 relative; measured 0), the identifier's 12 states dropped, none other."""
    from flexarm_sym.codegen.specialize import specialized_functions
    from flexarm_sym.model.closed_loop import controller_functions
    from flexarm_sym.model.sampled import controller_step

    _, s = user_folder
    (step, init, _), kept = specialized_functions(s)
    p = fa.parameter_vector(s)
    names = state_names()[N_PLANT:]
    dropped = [names[j] for j in range(len(names)) if j not in kept]
    identifier = state_names()[SLICES["x_plus"].start : SLICES["evidence"].stop]
    assert len(kept) == 37 and dropped == identifier and len(identifier) == 12, dropped
    generic_step, generic_init = controller_step(), controller_functions()["controller_initial_state"]
    for args in _random_inputs(generic_step, rng, 50):
        t, y, yr, yrd, xc, _, dt = args
        xc = np.asarray(xc, float)
        vg, xg = (np.asarray(o).ravel() for o in generic_step(t, y, yr, yrd, xc, p, dt))
        vs, xs = (np.asarray(o).ravel() for o in step(t, y, yr, yrd, xc[kept], dt))
        np.testing.assert_allclose(vs, vg, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xs, xg[kept], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        np.asarray(init(0.03)).ravel(), np.asarray(generic_init(0.03, p)).ravel()[kept], rtol=1e-12
    )
    assert step.n_instructions() < 0.7 * controller_step().n_instructions()


def test_validate_c_checks_the_compiled_specialized_build_against_the_generic(user_folder, validated, tmp_path):
    """The generic flexarm.c does not depend on p, so the committed library serves the user's folder:
    compiled spec against compiled generic at 200 samples of the setting's loop (measured bit for bit)."""
    from flexarm_sym.codegen.validate_c import SPEC_RTOL, specialized_vs_generic

    out, s = user_folder
    assert (out / "flexarm.c").read_bytes() == (GENERATED / "flexarm.c").read_bytes()
    r = specialized_vs_generic(out, tmp_path, validated["lib"], s, "myarm")
    assert r["passed"] and r["max_rel_difference"] <= SPEC_RTOL and r["dropped_states"] == 12, r
    other = specialized_vs_generic(out, tmp_path, validated["lib"], s.replace({"arm.J1": 41.0}), "other")
    assert other["passed"] is False and "other settings" in other["reason"]


def test_c_fast_path_follows_cvodes(user_folder, tmp_path):
    """The specialised closed loop rolled out by the adaptive Dormand-Prince 5(4) of flexarm_dp54.h
    against cvodes at rtol 1e-10: within 1e-6 rad over 20 s (measured 2.7e-8 rad on this arm, 4.7e-7 on
    the designed one) with far fewer RHS evaluations than RK4's 160 000 for the same accuracy."""
    from flexarm_sym.codegen.validate_c import DP_TOLERANCE, spec_rollout

    out, s = user_folder
    r = spec_rollout(out, tmp_path, s, "myarm")
    assert r["passed"] and r["max_abs_error"] <= DP_TOLERANCE and r["rc"] == 0, r
    assert r["n_rhs"] < 100_000 and r["n_accept"] > 1000


def test_the_specialised_dop853_rollout_follows_cvodes(user_folder, tmp_path):
    """The same rollout by Dormand-Prince 8(5,3) (flexarm_dop853.h, the loop flexarm_rk_rollout.h
    shares with flexarm_dp54.c) at the bench's setting for it, rtol 1e-4: within 1e-6 rad of
    cvodes at rtol 1e-10, with fewer evaluations than DP54 at rtol 1e-6."""
    from flexarm_sym.codegen.validate_c import DP_TOLERANCE, spec_rollout

    out, s = user_folder
    r8 = spec_rollout(out, tmp_path, s, "myarm", method="dop853", rtol=1e-4)
    r5 = spec_rollout(out, tmp_path, s, "myarm")
    assert r8["check"].startswith("spec_rollout_dop853") and r8["rc"] == 0, r8
    assert r8["passed"] and r8["max_abs_error"] <= DP_TOLERANCE, r8
    assert r8["n_rhs"] < r5["n_rhs"], (r8, r5)


def test_the_specialised_adams_rollout_follows_cvodes(user_folder, tmp_path):
    """The same rollout by the Adams-Bashforth-Moulton PECE method (flexarm_adams.h, the same loop)
    one rung tighter than the bench's setting for the designed arm (rtol 1e-6; at 1e-5 this arm's
    error is 1.09e-6 rad): within 1e-6 rad of cvodes at rtol 1e-10, with fewer evaluations than
    DOP853 at rtol 1e-4."""
    from flexarm_sym.codegen.validate_c import DP_TOLERANCE, spec_rollout

    out, s = user_folder
    ra = spec_rollout(out, tmp_path, s, "myarm", method="adams", rtol=1e-6)
    r8 = spec_rollout(out, tmp_path, s, "myarm", method="dop853", rtol=1e-4)
    assert ra["check"].startswith("spec_rollout_adams") and ra["rc"] == 0, ra
    assert ra["passed"] and ra["max_abs_error"] <= DP_TOLERANCE, ra
    assert ra["n_rhs"] < r8["n_rhs"], (ra, r8)


def test_the_gate_rolls_out_every_monte_carlo_method_at_the_monte_carlo_tolerances(user_folder, tmp_path):
    """validate's spec_rollouts: one check per montecarlo.c_method (dp54, adams, dop853), each at
    simulation.rtol and atol's defaults (what `flexarm montecarlo --backend c` runs them at) against
    cvodes at rtol 1e-10: within DP_TOLERANCE = 1e-6 rad (measured on this arm: see the check's
    max_abs_error; on designed 4.7e-7 dp54, 4.9e-8 adams, 6.0e-8 dop853 rad), named apart."""
    from flexarm_sym.codegen.validate_c import DP_ATOL, DP_RTOL, DP_TOLERANCE, SPEC_METHODS, spec_rollouts
    from flexarm_sym.errors import CodegenError
    from flexarm_sym.settings.schema import Simulation
    from flexarm_sym.simulation.c_backend import METHODS

    assert set(SPEC_METHODS) == set(METHODS)  # every integrator the Monte Carlo can pick is gated
    assert (DP_RTOL, DP_ATOL) == (Simulation().rtol, Simulation().atol)
    out, s = user_folder
    checks = spec_rollouts(out, tmp_path, s, "myarm")
    names = [c["check"] for c in checks]
    assert names == ["spec_rollout[myarm]", "spec_rollout_adams[myarm]", "spec_rollout_dop853[myarm]"]
    for c in checks:
        assert c["passed"] and c["rc"] == 0 and c["max_abs_error"] <= DP_TOLERANCE, c
        assert f"rtol {DP_RTOL:g}, atol {DP_ATOL:g}" in c["criterion"], c
    dp54, adams, _ = checks
    assert adams["n_rhs"] < dp54["n_rhs"] / 3, (adams, dp54)  # the point of Adams: 9 407 against 62 353 on designed
    with pytest.raises(CodegenError, match="'rk4' is not one of"):
        spec_rollouts(out, tmp_path, s, "myarm", methods=("rk4",))


def test_sil_vs_python_is_not_applicable_where_the_loop_has_no_trajectory(validated, tmp_path):
    """The paper's loop becomes non-finite within its first samples: the check says so (N/A with both
    stops), instead of passing on two samples."""
    from flexarm_sym.codegen.validate_c import sil_vs_python

    r = sil_vs_python(validated["sil"], tmp_path, "paper")
    assert r["passed"] is None and "no trajectory to follow" in r["reason"] and r["samples"] < 10, r
