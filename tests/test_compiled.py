"""simulation.rhs = 'compiled': the same results as the CasADi VM, a disk cache, a VM fallback."""

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.report.figures import SWEEP
from flexarm_sym.simulation import compiled
from flexarm_sym.simulation import simulation as sim_module

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")


def _close(a, b, rel=1e-12):
    """|a - b| <= rel * max(1, |a|) entrywise: the compiled C does the VM's operations in the
    VM's order (no fused multiply-add), so only libm's last bit could differ."""
    return bool(np.all(np.abs(a - b) <= rel * np.maximum(1.0, np.abs(a))))


@pytest.mark.parametrize("integrator", ["cvodes", "rk"])
def test_compiled_equals_vm_on_the_designed_preset(integrator):
    s = fa.designed_settings().replace({"simulation.integrator": integrator})
    m = fa.build_model(s)
    vm = fa.simulate(s.replace({"simulation.rhs": "vm"}), model=m, t_final=2.0)
    cc = fa.simulate(s.replace({"simulation.rhs": "compiled"}), model=m, t_final=2.0)
    assert vm.method["rhs"] == "vm" and cc.method["rhs"] == "compiled"
    assert vm.status == cc.status == "ok" and vm.stats["nsteps"] == cc.stats["nsteps"]
    np.testing.assert_array_equal(vm.t, cc.t)
    assert _close(vm.X, cc.X)
    for name in vm.signals:
        assert _close(vm.signals[name], cc.signals[name]), name


def test_compiled_stops_where_the_vm_stops():
    """Statuses, stop times and reasons of runs that leave their limits (quadratures included)."""
    for s, t_final in [
        (fa.paper_settings(), 0.05),
        (fa.designed_settings().replace({"controller.c": list(SWEEP["e4"])}), 2.0),
    ]:
        m = fa.build_model(s)
        vm = fa.simulate(s.replace({"simulation.rhs": "vm"}), model=m, t_final=t_final)
        cc = fa.simulate(s.replace({"simulation.rhs": "compiled"}), model=m, t_final=t_final)
        assert vm.status == cc.status == "diverged" and vm.t_stop == cc.t_stop and vm.message == cc.message
        assert _close(vm.X, cc.X)


def test_a_run_out_of_its_limits_stops_at_once():
    """The designed preset with the paper's gains leaves |v_cmd| <= 1e10 V at 2.19 s. The
    chunk it leaves in used to be followed in blow-up to its end (185 000 cvodes steps);
    a chunk interval that needs more than 500 steps now sends it one interval at a time."""
    s = fa.designed_settings().replace({"controller.c": list(SWEEP["e1"])})
    r = fa.simulate(s)
    assert r.status == "diverged" and 2.1 < r.t_stop < 2.3 and "voltage_limit" in r.message
    assert r.stats["nsteps"] < 20000


def test_a_second_load_compiles_nothing(tmp_path, monkeypatch):
    import casadi as ca

    monkeypatch.setenv("FLEXARM_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 3)
    f = ca.Function("flexarm_test_square", [x], [x * x])
    first = compiled.compile_functions("flexarm_test", [f])
    libs = sorted(tmp_path.glob("flexarm_test-*.so"))
    assert first is not None and len(libs) == 1
    monkeypatch.setattr(compiled, "_loaded", {})

    def no_compiler(*args):
        raise AssertionError("compiled again")

    monkeypatch.setattr(compiled, "_build", no_compiler)
    again = compiled.compile_functions("flexarm_test", [f])
    np.testing.assert_array_equal(np.asarray(again[0]([1.0, 2.0, 3.0])).ravel(), [1.0, 4.0, 9.0])
    assert sorted(tmp_path.glob("flexarm_test-*.so")) == libs


def test_without_a_compiler_the_vm_is_used_and_said_once(monkeypatch, capsys):
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    monkeypatch.setattr(compiled, "_noted", [])
    monkeypatch.setattr(sim_module, "_LOOPS", {})
    s = fa.designed_settings()
    m = fa.build_model(s)
    r = fa.simulate(s, model=m, t_final=0.05)
    fa.simulate(s, model=m, t_final=0.05)
    assert r.success and r.method["rhs"] == "vm"
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 1 and "no C compiler" in lines[0] and "VM" in lines[0]


def test_rhs_is_validated():
    with pytest.raises(fa.SettingsError, match="simulation.rhs = 'jit': must be one of 'compiled', 'vm'"):
        fa.designed_settings().replace({"simulation.rhs": "jit"})


def test_simulations_in_threads_equal_the_serial_ones():
    """The integrators and maps are built once per process and shared: four threads at once
    must each get their own run (the buffers take turns), bit for bit the serial results."""
    from concurrent.futures import ThreadPoolExecutor

    variants = [fa.designed_settings().replace({"controller.c": [c] * 5}) for c in (2.0, 2.5, 3.0, 1.5)]
    serial = [fa.simulate(v, t_final=1.0) for v in variants]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(lambda v: fa.simulate(v, t_final=1.0), variants))
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a.X, b.X)
        assert a.stats == b.stats and a.status == b.status


# --------------------------------------------------------------------------- the cache checks what it loads


def _square():
    import casadi as ca

    x = ca.SX.sym("x", 3)
    return ca.Function("flexarm_test_square", [x], [x * x])


def _fresh(monkeypatch, folder):
    monkeypatch.setenv("FLEXARM_CACHE_DIR", str(folder))
    monkeypatch.setattr(compiled, "_loaded", {})
    monkeypatch.setattr(compiled, "_noted", [])


def _works(fns):
    return fns is not None and list(np.asarray(fns[0]([1.0, 2.0, 3.0])).ravel()) == [1.0, 4.0, 9.0]


def test_a_damaged_cached_library_is_said_deleted_and_rebuilt_never_loaded(tmp_path):
    """Truncated to 1000 bytes (a full disk, a killed copy), the cached library used to be
    dlopened and crash every later run with SIGBUS. The load runs in a child process, so that
    the old behaviour fails this test instead of killing the suite."""
    import subprocess
    import sys

    script = (
        "from flexarm_sym.simulation import compiled; import casadi as ca; x = ca.SX.sym('x', 3); "
        "f = compiled.compile_functions('flexarm_test', [ca.Function('flexarm_test_square', [x], [x * x])]); "
        "print(f is not None and f[0]([1.0, 2.0, 3.0]).full().ravel().tolist())"
    )
    env = {**__import__("os").environ, "FLEXARM_CACHE_DIR": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert first.returncode == 0 and first.stdout.strip() == "[1.0, 4.0, 9.0]" and first.stderr == ""
    (lib,) = tmp_path.glob("flexarm_test-*.so")
    record = lib.with_name(lib.name + ".sha256")
    assert record.read_text().strip() == compiled.file_sha256(lib)  # recorded when built
    with open(lib, "r+b") as fh:
        fh.truncate(1000)
    again = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert again.returncode == 0 and again.stdout.strip() == "[1.0, 4.0, 9.0]", (again.returncode, again.stderr)
    err = again.stderr.strip().splitlines()
    assert len(err) == 1 and "does not match its recorded SHA-256" in err[0] and "rebuilding" in err[0]
    assert lib.stat().st_size > 1000 and record.read_text().strip() == compiled.file_sha256(lib)


def test_a_foreign_library_under_the_cache_name_is_never_loaded(tmp_path, monkeypatch, capsys):
    """Any shared object with a constructor, put in the library's place, used to run when
    the cache dlopened it; now it is deleted and the library rebuilt first."""
    import subprocess

    _fresh(monkeypatch, tmp_path)
    assert _works(compiled.compile_functions("flexarm_test", [_square()]))
    (lib,) = tmp_path.glob("flexarm_test-*.so")
    marker = tmp_path / "foreign_code_ran"
    src = tmp_path / "foreign.c"
    src.write_text(
        "#include <stdio.h>\n"
        f'__attribute__((constructor)) static void planted(void) {{ FILE *f = fopen("{marker}", "w"); '
        "if (f) fclose(f); }\n"
    )
    subprocess.run([compiled.find_compiler(), "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    _fresh(monkeypatch, tmp_path)
    assert _works(compiled.compile_functions("flexarm_test", [_square()]))
    assert not marker.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not match its recorded SHA-256" in err[0]
    # junk in its place (300 kB of random bytes): one line, rebuilt, and the next run is quiet
    lib.write_bytes(np.random.default_rng(1).bytes(300_000))
    _fresh(monkeypatch, tmp_path)
    assert _works(compiled.compile_functions("flexarm_test", [_square()]))
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    _fresh(monkeypatch, tmp_path)
    assert _works(compiled.compile_functions("flexarm_test", [_square()])) and capsys.readouterr().err == ""


def test_the_cache_folder_is_the_users_alone(tmp_path, monkeypatch, capsys):
    """Created 0700; a folder others can write to is refused (the VM is used, said once);
    an empty HOME gives no cache folder rather than one under the filesystem's root."""
    import os
    import stat

    folder = tmp_path / "new" / "cache"
    _fresh(monkeypatch, folder)
    assert _works(compiled.compile_functions("flexarm_test", [_square()]))
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    _fresh(monkeypatch, shared)
    assert compiled.compile_functions("flexarm_test", [_square()]) is None and not list(shared.iterdir())
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "writable by other users (mode 0777)" in err[0] and "VM" in err[0]
    _fresh(monkeypatch, tmp_path)
    monkeypatch.delenv("FLEXARM_CACHE_DIR")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", "")
    before = os.path.exists("/.cache/flexarm_sym")
    assert compiled.compile_functions("flexarm_test", [_square()]) is None
    assert os.path.exists("/.cache/flexarm_sym") == before
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "HOME is ''" in err[0] and "FLEXARM_CACHE_DIR" in err[0]


def test_a_compiler_that_writes_no_or_part_of_a_library_stores_nothing(tmp_path):
    """A $CC that exits 0 after writing half a library used to have it stored under the real
    key (and crash every later run with SIGBUS: the compile runs in a child process, so that
    the old behaviour fails this test instead of killing the suite); one that writes none
    gave a raw errno."""
    import os
    import subprocess
    import sys

    compiler = compiled.find_compiler()
    partial = tmp_path / "partial-cc"
    partial.write_text(
        f'#!/bin/sh\n{compiler} "$@" || exit $?\nwhile [ $# -gt 1 ]; do [ "$1" = -o ] && truncate -s 1000 "$2"; '
        "shift; done\nexit 0\n"
    )
    partial.chmod(0o755)
    script = (
        "from flexarm_sym.simulation import compiled; import casadi as ca; x = ca.SX.sym('x', 3); "
        "print(compiled.compile_functions('flexarm_test', [ca.Function('flexarm_test_square', [x], [x * x])]))"
    )
    for k, (cc, needle) in enumerate(
        ((str(partial), "wrote an incomplete library (1000 bytes"), ("true", "wrote no library"))
    ):
        cache = tmp_path / f"cache{k}"
        env = {**os.environ, "FLEXARM_CACHE_DIR": str(cache), "CC": cc}
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
        err = proc.stderr.strip().splitlines()
        assert proc.returncode == 0 and proc.stdout.strip() == "None", (proc.returncode, err)
        assert len(err) == 1 and needle in err[0] and "Errno" not in err[0], err
        assert not list(cache.glob("flexarm_test-*"))
