"""C code for the closed-loop step and the deployable controller, from the model's own Functions.

Nothing here writes a law a second time: every exported C function is CasADi's code
for a Function built from :func:`flexarm_sym.closed_loop.build_functions`. The output
is deterministic for a CasADi version (file name and function order fixed, every
physical value in p), so ``flexarm codegen --check`` can compare byte for byte.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from functools import lru_cache
from pathlib import Path

import casadi as ca

from .closed_loop import N_STATES, SIGNAL_NAMES, SLICES, _loop, build_functions, state_names
from .errors import CodegenError
from .parameters import parameter_names
from .rk4 import rk4

ROLLOUT_STEPS = 1000          # steps per flexarm_rollout call (a loop in C, never unrolled)
N_CONTROLLER = N_STATES - SLICES["x"].stop
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wno-unused-parameter",
          "-ffp-contract=off"]
OPTIONS = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
GENERATED = ["flexarm.c", "flexarm.h"]
PARAMS = ["params_paper.txt", "params_designed.txt"]


@lru_cache(maxsize=None)
def exported_functions() -> list[ca.Function]:
    """The Functions compiled into flexarm.c, in a fixed order."""
    f = build_functions(False)
    n_p = len(parameter_names())
    t, X, p, dt = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", n_p), ca.SX.sym("dt")
    closed = ca.Function("flexarm_closed_loop", [t, X, p], [f["closed_loop"](t, X, p)], ["t", "X", "p"], ["dX"])
    step_expr = rk4(lambda tt, xx: f["closed_loop"](tt, xx, p), t, X, dt)
    step = ca.Function("flexarm_rk4_step", [t, X, p, dt], [step_expr], ["t", "X", "p", "dt"], ["X_next"])

    tX = ca.SX.sym("tX", N_STATES + 1)
    acc = ca.Function("flexarm_rollout_step", [tX, p, dt],
                      [ca.vertcat(tX[0] + dt, step(tX[0], tX[1:], p, dt))], ["tX", "p", "dt"], ["tX_next"])
    many = acc.mapaccum("flexarm_rollout_acc", ROLLOUT_STEPS)
    mt, mX, mp, mdt = ca.MX.sym("t0"), ca.MX.sym("X0", N_STATES), ca.MX.sym("p", n_p), ca.MX.sym("dt")
    traj = many(ca.vertcat(mt, mX), ca.repmat(mp, 1, ROLLOUT_STEPS), ca.repmat(mdt, 1, ROLLOUT_STEPS))
    rollout = ca.Function("flexarm_rollout", [mt, mX, mp, mdt], [traj[1:, :]], ["t0", "X0", "p", "dt"], ["X"])

    # The controller: everything but the plant, driven by the measured y and the reference.
    y, yr, yrd = ca.SX.sym("y"), ca.SX.sym("y_r"), ca.SX.sym("y_r_dot")
    xc = ca.SX.sym("xc", N_CONTROLLER)

    def ctrl_rhs(tt, xcc):
        Xc = ca.vertcat(y, ca.SX.zeros(4), xcc)
        dX, _ = _loop(tt, Xc, p, False, reference_values=(yr, yrd))
        return dX[SLICES["x"].stop:]

    Xc0 = ca.vertcat(y, ca.SX.zeros(4), xc)
    _, sig0 = _loop(t, Xc0, p, False, reference_values=(yr, yrd))
    xc_next = rk4(ctrl_rhs, t, xc, dt)
    controller = ca.Function("flexarm_controller_step", [t, y, yr, yrd, xc, p, dt], [sig0["v"], xc_next],
                             ["t", "y", "y_r", "y_r_dot", "xc", "p", "dt"], ["v", "xc_next"])
    # The plant alone, RK4 with the voltage held over the step (for closing the controller around it).
    from .dead_zone import dead_zone
    from .plant import plant
    xp, vin = ca.SX.sym("x", 5), ca.SX.sym("v")
    u_held = dead_zone()(vin, p)
    plant_next = rk4(lambda tt, xx: plant()(xx, u_held, p), t, xp, dt)
    plant_step = ca.Function("flexarm_plant_step", [t, xp, vin, p, dt], [plant_next], ["t", "x", "v", "p", "dt"],
                             ["x_next"])
    init = ca.Function("flexarm_initial_state", [p], [f["initial_state"](p)], ["p"], ["X0"])
    signals = ca.Function("flexarm_signals", [t, X, p], f["signals"](t, X, p), ["t", "X", "p"], SIGNAL_NAMES)
    return [closed, step, rollout, controller, plant_step, init, signals]


def controller_state_names() -> list[str]:
    return state_names()[SLICES["x"].stop:]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def generate(out: Path) -> list[Path]:
    """Write flexarm.c, flexarm.h and manifest.json into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("flexarm.c", OPTIONS)
    for fn in exported_functions():
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        for name in GENERATED:
            shutil.copyfile(Path(tmp) / name, out / name)
    from .parameters import parameter_vector
    from .settings import preset
    for name in ("paper", "designed"):
        (out / f"params_{name}.txt").write_text("".join(f"{float(v)!r}\n" for v in parameter_vector(preset(name))))
    manifest = {
        "casadi_version": ca.__version__,
        "options": OPTIONS,
        "cflags": CFLAGS,
        "rollout_steps": ROLLOUT_STEPS,
        "functions": [fn.name() for fn in exported_functions()],
        "p_names": parameter_names(),
        "state_names": state_names(),
        "controller_state_names": controller_state_names(),
        "sha256": {name: _sha(out / name) for name in GENERATED + PARAMS},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return [out / name for name in GENERATED + PARAMS] + [out / "manifest.json"]


def check(out: Path) -> list[str]:
    """Regenerate into a temporary folder; return the names of files in ``out`` that differ."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate(Path(tmp))
        stale = []
        for path in fresh:
            mine = out / path.name
            if not mine.exists() or mine.read_bytes() != path.read_bytes():
                stale.append(path.name)
    return stale


def compile_shared(src_dir: Path, build: Path, cflags=None, compiler: str = "gcc") -> Path:
    """Compile flexarm.c into a shared library with the pinned flags; raise CodegenError on failure."""
    import subprocess
    if shutil.which(compiler) is None:
        raise CodegenError(f"no C compiler '{compiler}' on PATH: install gcc (e.g. apt-get install gcc)")
    build.mkdir(parents=True, exist_ok=True)
    lib = build / "libflexarm.so"
    cmd = [compiler, *(cflags or CFLAGS), "-fPIC", "-shared", str(src_dir / "flexarm.c"), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CodegenError(f"{' '.join(cmd)} failed: {proc.stderr.strip().splitlines()[:3]}")
    return lib
