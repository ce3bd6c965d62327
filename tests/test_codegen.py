"""Generated C: reproducible, compiles clean, equal to the CasADi VM, and to cvodes."""

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest

from flexarm_sym.codegen import CFLAGS, check, compile_shared, generate
from flexarm_sym.validate_c import tier1_sizes, tier2_functions, tier3_rollout, tier4_controller

ROOT = Path(__file__).resolve().parents[1]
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
            "sha256"} <= set(manifest)
    assert len(manifest["state_names"]) == 42 and len(manifest["controller_state_names"]) == 37


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    return compile_shared(ROOT / "generated", tmp_path_factory.mktemp("build"))


@needs_gcc
@pytest.mark.parametrize("opt", ["-O2", "-O3"])
def test_compiles_with_warnings_as_errors(opt, tmp_path):
    flags = [f if f != "-O2" else opt for f in CFLAGS]
    proc = subprocess.run(["gcc", *flags, "-c", str(ROOT / "generated" / "flexarm.c"), "-o", str(tmp_path / "f.o")],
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
    for name in ("flexarm.c", "flexarm.h", "main.c", "Makefile", "params_paper.txt", "params_designed.txt"):
        shutil.copy(ROOT / "generated" / name, tmp_path / name)
    exe = tmp_path / "flexarm_main"
    subprocess.run(["gcc", *CFLAGS, *extra_flags, str(tmp_path / "main.c"), str(tmp_path / "flexarm.c"), "-lm",
                    "-o", str(exe)], check=True, capture_output=True)
    return exe


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("gcc") is None, reason="make/gcc missing")
def test_makefile_builds_the_library_and_runs_the_c_test(tmp_path):
    _build_example(tmp_path)
    proc = subprocess.run(["make", "-s", "test"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "libflexarm.a").exists()
    last = (tmp_path / "designed.csv").read_text().strip().splitlines()[-1].split(",")
    assert float(last[0]) == pytest.approx(20.0) and abs(float(last[1]) - float(last[2])) < 0.05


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
    for name in ("flexarm.c", "flexarm.h", "test_flexarm.c", "params_paper.txt"):
        shutil.copy(ROOT / "generated" / name, tmp_path / name)
    exe = tmp_path / "test_flexarm"
    subprocess.run(["gcc", *CFLAGS, "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-g",
                    str(tmp_path / "test_flexarm.c"), str(tmp_path / "flexarm.c"), "-lm", "-o", str(exe)],
                   check=True, capture_output=True)
    proc = subprocess.run([str(exe), str(tmp_path / "params_paper.txt")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert proc.stdout.strip() == "105 calls" and "runtime error" not in proc.stderr
