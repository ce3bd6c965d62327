"""Generated C: reproducible, compiles clean, equal to the CasADi VM, and to cvodes."""

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.closed_loop import SIGNAL_NAMES, SLICES, state_names
from flexarm_sym.codegen import (CFLAGS, FLOAT_EXP_LIMIT, P_FLAGS, check, compile_shared, exported_functions, generate,
                                 guard_exp_of_squares, params_files)
from flexarm_sym.validate_c import _random_inputs, tier1_sizes, tier2_functions, tier3_rollout, tier4_controller

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")


def test_generated_folder_is_up_to_date():
    """CI's staleness guard: regenerating gives the committed bytes."""
    assert check(ROOT / "generated") == []


def test_generation_is_deterministic(tmp_path):
    a, b = generate(tmp_path / "a"), generate(tmp_path / "b")
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes()
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert {"casadi_version", "options", "cflags", "p_names", "state_names", "controller_state_names",
            "functions", "sha256"} <= set(manifest)
    assert len(manifest["state_names"]) == 42 and len(manifest["controller_state_names"]) == 37
    assert [f["name"] for f in manifest["functions"]] == [f.name() for f in exported_functions()]
    float_manifest = json.loads((tmp_path / "a" / "manifest_f.json").read_text())
    assert float_manifest["options"]["casadi_real"] == "float"
    assert all(f["name"].startswith("flexarm_f_") for f in float_manifest["functions"])
    # one exp(zeta^2) per evaluation of the loop: 1 in the RHS, 4 RK4 stages, + the output v
    assert float_manifest["exp_guard"]["guarded_nodes"]["flexarm_f_controller_step"] == 5
    assert float_manifest["exp_guard"]["guarded_nodes"]["flexarm_f_rk4_step"] == 4


def test_codegen_real_float_writes_only_the_float_build(tmp_path, capsys):
    from flexarm_sym.cli import main
    assert main(["codegen", "--out", str(tmp_path), "--real", "float"]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"flexarm_f.c", "flexarm_f.h", "manifest_f.json", "flexarm_constants.h", *params_files()} == names
    assert main(["codegen", "--out", str(tmp_path), "--real", "float", "--check"]) == 0
    assert main(["codegen", "--out", str(tmp_path), "--check"]) == 1      # the double build is missing
    assert "flexarm.c" in capsys.readouterr().err


def test_params_files_come_from_the_presets():
    assert params_files() == [f"params_{name}.txt" for name in fa.settings.PRESETS]
    for name in fa.settings.PRESETS:
        values = [float(v) for v in (GENERATED / f"params_{name}.txt").read_text().split()]
        np.testing.assert_array_equal(values, fa.parameter_vector(fa.preset(name)))


def _macros(path: Path) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (.+)$", path.read_text(), re.M))


def test_constants_header_matches_the_model():
    """The header's sizes and indices against the model's own names (not its SLICES)."""
    m = _macros(GENERATED / "flexarm_constants.h")
    names = state_names()
    assert int(m["FLEXARM_N_P"]) == len(fa.parameter_names()) and int(m["FLEXARM_N_STATES"]) == len(names)
    assert int(m["FLEXARM_N_CONTROLLER"]) == len(names) - int(m["FLEXARM_N_PLANT"]) == 37
    assert int(m["FLEXARM_X_ZETA"]) == names.index("zeta") and int(m["FLEXARM_XC_ZETA"]) == names.index("zeta") - 5
    assert int(m["FLEXARM_X_KAPPA"]) == names.index("kappa1_1") and int(m["FLEXARM_X_W"]) == names.index("w1")
    for i, s in enumerate(SIGNAL_NAMES):
        assert int(m[f"FLEXARM_SIGNAL_{s.upper()}"]) == i
    assert int(m["FLEXARM_P_CONTROLLER_C_0"]) == fa.parameter_names().index("controller.c[0]")
    flags = [int(v) for v in m["FLEXARM_P_FLAGS"].strip("{}").split(",")]
    assert [fa.parameter_names()[i] for i in flags] == list(P_FLAGS)
    assert m["FLEXARM_PRESET_NAMES"] == ", ".join(f'"{n}"' for n in fa.settings.PRESETS)


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    return compile_shared(ROOT / "generated", tmp_path_factory.mktemp("build"))


@needs_gcc
@pytest.mark.parametrize("source", ["flexarm.c", "flexarm_f.c"])
@pytest.mark.parametrize("opt", ["-O2", "-O3"])
def test_compiles_with_warnings_as_errors(opt, source, tmp_path):
    flags = [f if f != "-O2" else opt for f in CFLAGS]
    proc = subprocess.run(["gcc", *flags, "-c", str(GENERATED / source), "-o", str(tmp_path / "f.o")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_tier1_sizes(library):
    assert tier1_sizes(library)["passed"]


def test_tier2_every_function_is_bit_identical_to_the_vm(library):
    report = tier2_functions(library, n_points=1000)
    for name, r in report["functions"].items():
        assert r["bit_identical"], (name, r)


def test_tier3_rollout_matches_cvodes(library):
    r = tier3_rollout(library, "designed", t_end=20.0)
    assert r["max_abs_error"] <= 1e-6, r


def test_codegen_check_cli_names_stale_files(tmp_path, capsys):
    from flexarm_sym.cli import main
    generate(tmp_path)
    (tmp_path / "flexarm.h").write_text("stale")
    assert main(["codegen", "--out", str(tmp_path), "--check"]) == 1
    assert "flexarm.h" in capsys.readouterr().err


def _build_example(tmp_path, extra_flags=()):
    for name in ("flexarm.c", "flexarm.h", "flexarm_constants.h", "main.c", "Makefile", "params_paper.txt",
                 "params_designed.txt"):
        shutil.copy(ROOT / "generated" / name, tmp_path / name)
    exe = tmp_path / "flexarm_main"
    subprocess.run(["gcc", *CFLAGS, *extra_flags, str(tmp_path / "main.c"), str(tmp_path / "flexarm.c"), "-lm",
                    "-o", str(exe)], check=True, capture_output=True)
    return exe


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
    last = (work / "designed.csv").read_text().strip().splitlines()[-1].split(",")
    assert float(last[0]) == pytest.approx(20.0) and abs(float(last[1]) - float(last[2])) < 0.05
    assert re.search(r"^(\d+) checks passed, 0 failed, 0 heap calls$", proc.stdout, re.M)
    sil = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [s["counts"] for s in sil] == [0, 2 ** 20] and all(s["targets_met"] for s in sil)


@pytest.mark.skipif(shutil.which("valgrind") is None or shutil.which("gcc") is None, reason="valgrind/gcc missing")
def test_example_is_clean_under_valgrind(tmp_path):
    exe = _build_example(tmp_path)
    proc = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full", str(exe),
                           str(tmp_path / "params_designed.txt"), "0.01", "2.5e-4"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


@needs_gcc
def test_example_survives_extreme_inputs_under_sanitizers(tmp_path):
    exe = _build_example(tmp_path, ["-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-g"])
    base = (tmp_path / "params_designed.txt").read_text().split()
    for i, bad in enumerate(["nan", "inf", "-inf", "1e300", "-1e300", "0"]):
        values = list(base)
        for j in range(i, len(values), 7):
            values[j] = bad
        path = tmp_path / f"p{i}.txt"
        path.write_text("\n".join(values) + "\n")
        proc = subprocess.run([str(exe), str(path), "0.002", "2.5e-4"], capture_output=True, text=True, timeout=120)
        assert proc.returncode in (0, 3), (bad, proc.returncode, proc.stderr[-1500:])
        assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr


def test_tier4_controller_step_closed_around_the_plant(library):
    """Sampled controller (y and y_r held over a step) vs the closed-loop rollout: O(dt) agreement."""
    r = tier4_controller(library, t_end=2.0, dts=(1e-3, 2.5e-4), overrides={"controller.v_max": math.inf})
    errs = [row["max_abs_error"] for row in r["table"]]
    # a sample-and-hold controller converges at first order: dt / 4 should cut the error ~4x; ask for 2x
    assert errs[1] < errs[0] / 2 and errs[1] < 1e-4, r


def test_tier4_with_the_voltage_limit_active(library):
    """The designed preset clips v at 10 kV until ~1.3 s: the order drops, the error still shrinks."""
    r = tier4_controller(library, t_end=2.0, dts=(1e-3, 2.5e-4))
    errs = [row["max_abs_error"] for row in r["table"]]
    # measured 7.7e-4 and 4.7e-4 rad: 1e-3 rad is 5 % of the 0.02-rad tracking target
    assert r["passed"] and errs[1] < errs[0] and errs[1] < 1e-3, r


@needs_gcc
def test_step_functions_survive_extreme_states_under_sanitizers(tmp_path):
    """NaN, +-inf, +-1e300 and 0 in X, xc and p through every step function: no sanitizer report."""
    for name in ("flexarm.c", "flexarm.h", "flexarm_constants.h", "test_flexarm.c", "params_paper.txt"):
        shutil.copy(ROOT / "generated" / name, tmp_path / name)
    exe = tmp_path / "test_flexarm"
    subprocess.run(["gcc", *CFLAGS, "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-g",
                    str(tmp_path / "test_flexarm.c"), str(tmp_path / "flexarm.c"), "-lm", "-o", str(exe)],
                   check=True, capture_output=True)
    proc = subprocess.run([str(exe), str(tmp_path / "params_paper.txt")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert proc.stdout.strip() == "126 calls" and "runtime error" not in proc.stderr


def test_guard_replays_the_graph_exactly_and_clamps_only_exp_of_squares(rng):
    for fn in exported_functions():
        if not fn.is_a("SXFunction"):
            continue
        same, n = guard_exp_of_squares(fn, 1e300, "same")      # the clamp is present but never active
        for args in _random_inputs(fn, rng, 50):
            for u, w in zip(fn.call(args), same.call(args)):
                u, w = np.asarray(u), np.asarray(w)
                assert ((u == w) | (np.isnan(u) & np.isnan(w))).all(), fn.name()
    signals = next(f for f in exported_functions() if f.name() == "flexarm_signals")
    guarded, n = guard_exp_of_squares(signals, FLOAT_EXP_LIMIT, "g")
    assert n == 1
    X, p = np.zeros(42), fa.parameter_vector(fa.preset("designed"))
    i_n = SIGNAL_NAMES.index("N")
    for zeta in (3.0, math.sqrt(FLOAT_EXP_LIMIT), 10.0, 20.0):
        X[SLICES["zeta"].start] = zeta
        exact = math.exp(zeta ** 2) * math.cos(math.pi * zeta / 2)
        clamped = math.exp(min(zeta ** 2, FLOAT_EXP_LIMIT)) * math.cos(math.pi * zeta / 2)
        assert float(signals(0, X, p)[i_n]) == pytest.approx(exact, rel=1e-12)
        assert float(guarded(0, X, p)[i_n]) == pytest.approx(clamped, rel=1e-12)


def _deps(manifest: str) -> dict[str, list[str]]:
    m = json.loads((GENERATED / manifest).read_text())
    return {f["name"]: f["p_dependencies"] for f in m["functions"]}


def test_manifest_lists_the_p_dependencies_and_the_controller_reads_no_true_plant_entry():
    deps = _deps("manifest.json")
    ctrl = deps["flexarm_controller_step"]
    assert not [n for n in ctrl if n.startswith(("arm.", "dead_zone."))]
    assert [n for n in ctrl if n.startswith("nominal.")] == ["nominal.m_r", "nominal.m_l", "nominal.b_r", "nominal.b_l"]
    init = deps["flexarm_initial_state"]
    assert not [n for n in init if n.startswith(("arm.", "dead_zone."))] and "nominal.K" in init
    assert {n.split(".")[0] for n in deps["flexarm_plant_step"]} == {"arm", "dead_zone"}
    assert _deps("manifest_f.json")["flexarm_f_controller_step"] == ctrl


def test_p_dependencies_agree_with_perturbing_p(rng):
    """Independent of the Jacobian's sparsity: perturbing an entry the list leaves out changes
    no output bit; perturbing a listed continuous entry of the controller or plant step
    changes some output at some of the points (the reference's join entries act only for
    t < join_time, which random points rarely hit, so only the first half is asked of it)."""
    names = fa.parameter_names()
    deps = _deps("manifest.json")
    for fn in exported_functions():
        if fn.name() not in ("flexarm_controller_step", "flexarm_plant_step", "flexarm_reference"):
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
            if name not in listed:
                assert not changed, (fn.name(), name)
            elif name not in P_FLAGS and fn.name() != "flexarm_reference":
                assert changed, (fn.name(), name)
