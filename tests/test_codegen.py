"""Generated C: reproducible, compiles clean, equal to the CasADi VM, and to cvodes."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from flexarm_sym.codegen import CFLAGS, check, compile_shared, generate
from flexarm_sym.validate_c import tier1_sizes, tier2_functions, tier3_rollout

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
    r = tier3_rollout(library, "designed", t_end=0.4)
    assert r["max_abs_error"] <= 1e-6, r


def test_codegen_check_cli_names_stale_files(tmp_path, capsys):
    from flexarm_sym.cli import main
    generate(tmp_path)
    (tmp_path / "flexarm.h").write_text("stale")
    assert main(["codegen", "--out", str(tmp_path), "--check"]) == 1
    assert "flexarm.h" in capsys.readouterr().err
