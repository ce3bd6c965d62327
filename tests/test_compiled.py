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
