"""C code for the closed-loop step and the deployable controller, from the model's own Functions.

Nothing here writes a law a second time: every exported C function is CasADi's code
for a Function of the model: the closed loop's from
:func:`flexarm_sym.model.closed_loop.build_functions`, the deployable controller's, the
plant's and the sensor's from :mod:`flexarm_sym.model.sampled` (the ones the sampled
simulation runs) and the controller's start from the measured y(0) from
:func:`flexarm_sym.model.closed_loop.controller_functions`. The output
is deterministic for a CasADi version (file names and function order fixed, every
physical value in p), so ``flexarm codegen --check`` can compare byte for byte.

Two builds, each its own library and manifest (:data:`BUILDS`):

* ``double`` (``flexarm.c``, functions ``flexarm_*``, ``manifest.json``);
* ``float`` (``flexarm_f.c``, functions ``flexarm_f_*``, ``manifest_f.json``):
  ``casadi_real = float``, the SX Functions only (no rollout), with one guard:
  every exp(x^2) (the Nussbaum gain's exp(zeta^2)) becomes exp(min(x^2,
  :data:`FLOAT_EXP_LIMIT`)), since a float's exp overflows past 88.72; its controller
  step returns the state's increment (``controller_increment``), which the float API adds
  to its state compensated.

Beside them ``flexarm_constants.h`` (sizes, indices, work sizes, documented input
ranges, tracking targets) is shared by both builds and the hand-written C.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca

from .._version import __version__
from ..errors import CodegenError
from ..model.closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions, state_names
from ..model.parameters import FLAGS, parameter_names
from ..model.rk4 import rk4
from ..simulation.summary import SETTLE_S

ROLLOUT_STEPS = 1000  # steps per flexarm_rollout call (a loop in C, never unrolled)
N_PLANT = SLICES["x"].stop
N_CONTROLLER = N_STATES - N_PLANT
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wno-unused-parameter", "-ffp-contract=off"]
CASADI_INT = "long long int"
CONSTANTS_HEADER = "flexarm_constants.h"
PARAMS_HEADER = "flexarm_params.h"  # each parameter vector of the folder as a static const double array
PARAMS_MAKE = "flexarm_params.mk"  # the Makefile's default p file
HAND_WRITTEN_DIR = Path(__file__).parent / "c"  # the hand-written C, package data, copied into every folder
# what the plain controller API (flexarm_controller.h) calls: nothing of these may read the plant
CONTROLLER_API = ("controller_step", "controller_initial_state")

# ln(FLT_MAX) = 88.72: exp of a larger argument overflows a float (and converting C's
# double exp of it to float is undefined behaviour). The float build clamps the exponent
# of exp(x^2) here: N(zeta) = exp(zeta^2) cos(pi zeta / 2) is exact for |zeta| <= sqrt(88)
# = 9.38 and e^88 cos(pi zeta / 2) (|N| <= 1.65e38) beyond.
FLOAT_EXP_LIMIT = 88.0

# The tracking targets the deployed preset must meet (RMS and max |y - y_r| over
# [SETTLE_S, t_final]); the SIL run and validate-c check them.
TARGET_RMS_ERROR = 0.02  # rad
TARGET_MAX_ERROR = 0.05  # rad

# Documented input ranges of flexarm_controller_step and flexarm_rk4_step inside which
# every output of the double build is finite (the fuzz test checks it: a range twice as wide
# in the states gives non-finite outputs, the next zeta passing 1e40). The designed preset's
# 20-s run stays inside them: its largest |xc_i| is 3.5 (kappa1_4), |zeta| <= 2.6e-6, |x5| <=
# 12 A, |y| <= 2 rad (tests check it).
INPUT_RANGES = {
    "state": 10.0,  # |xc_i| (zeta excepted) and |x2..x4| [state units]
    "zeta": 2.0,  # |zeta| (N(2) = -54.6)
    "current": 50.0,  # |x5| [A]
    "y": 6.3,  # |y|, |y_r| and |x1| [rad] (about 2 pi)
    "y_r_dot": 10.0,  # |y_r'| [rad/s]
    "t_max": 20.0,  # t in [0, t_max] [s]
    "dt_min": 1e-5,  # dt in [dt_min, dt_max] [s]
    "dt_max": 1e-3,
    "p_scale_min": 0.5,  # p: the designed preset's, every entry but the P_FLAGS switches
    "p_scale_max": 2.0,  # scaled by a factor in [p_scale_min, p_scale_max]
}
RANGE_PRESET = "designed"
# The entries of p that are switches (0/1/2 choices, the actuator's sign): the documented
# range keeps them at the preset's values while it scales the others.
P_FLAGS = FLAGS  # the switches of p (parameters.FLAGS)


@dataclass(frozen=True)
class Build:
    """One generated library: its real type, symbol prefix (= file stem) and manifest."""

    real: str
    prefix: str
    manifest: str

    @property
    def source(self) -> str:
        """The generated C file: ``<prefix>.c``."""
        return f"{self.prefix}.c"

    @property
    def header(self) -> str:
        """Its header: ``<prefix>.h``."""
        return f"{self.prefix}.h"

    @property
    def options(self) -> dict[str, Any]:
        """The options of CasADi's code generator for this build."""
        return {"with_header": True, "casadi_real": self.real, "casadi_int": CASADI_INT}

    @property
    def files(self) -> list[str]:
        """The files CasADi generates for it: source and header."""
        return [self.source, self.header]


BUILDS = {
    "double": Build("double", "flexarm", "manifest.json"),
    "float": Build("float", "flexarm_f", "manifest_f.json"),
}
OPTIONS = BUILDS["double"].options
GENERATED = BUILDS["double"].files


def _presets() -> list[str]:
    from ..settings import PRESETS

    return list(PRESETS)


def params_files() -> list[str]:
    """The p files ``flexarm codegen`` writes.

    Returns
    -------
    list of str
        ``params_<preset>.txt`` for every preset of :data:`flexarm_sym.settings.PRESETS`.
    """
    return [f"params_{name}.txt" for name in _presets()]


@cache
def _double_functions() -> tuple[ca.Function, ...]:
    f = build_functions(False)
    n_p = len(parameter_names())
    t, X, p, dt = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", n_p), ca.SX.sym("dt")
    closed = ca.Function("flexarm_closed_loop", [t, X, p], [f["closed_loop"](t, X, p)], ["t", "X", "p"], ["dX"])
    step_expr = rk4(lambda tt, xx: f["closed_loop"](tt, xx, p), t, X, dt)
    step = ca.Function("flexarm_rk4_step", [t, X, p, dt], [step_expr], ["t", "X", "p", "dt"], ["X_next"])

    tX = ca.SX.sym("tX", N_STATES + 1)
    acc = ca.Function(
        "flexarm_rollout_step",
        [tX, p, dt],
        [ca.vertcat(tX[0] + dt, step(tX[0], tX[1:], p, dt))],
        ["tX", "p", "dt"],
        ["tX_next"],
    )
    many = acc.mapaccum("flexarm_rollout_acc", ROLLOUT_STEPS)
    mt, mX, mp, mdt = ca.MX.sym("t0"), ca.MX.sym("X0", N_STATES), ca.MX.sym("p", n_p), ca.MX.sym("dt")
    traj = many(ca.vertcat(mt, mX), ca.repmat(mp, 1, ROLLOUT_STEPS), ca.repmat(mdt, 1, ROLLOUT_STEPS))
    rollout = ca.Function("flexarm_rollout", [mt, mX, mp, mdt], [traj[1:, :]], ["t0", "X0", "p", "dt"], ["X"])

    # The deployable controller and the plant around it: model/sampled.py's Functions, the
    # ones the sampled simulation runs, renamed (called on fresh symbols, so inlined).
    from ..model.closed_loop import controller_functions
    from ..model.reference import reference
    from ..model.sampled import controller_step as sampled_controller_step
    from ..model.sampled import plant_step as sampled_plant_step
    from ..model.sampled import sensor as sampled_sensor

    controller = _renamed(sampled_controller_step(), "flexarm_controller_step")
    plant_step = _renamed(sampled_plant_step(), "flexarm_plant_step")
    init = ca.Function("flexarm_initial_state", [p], [f["initial_state"](p)], ["p"], ["X0"])
    # a Function called on SX gives one SX per output, a tuple, which casadi's stubs type as one SX
    outputs = f["signals"](t, X, p)
    signals = ca.Function("flexarm_signals", [t, X, p], outputs, ["t", "X", "p"], SIGNAL_NAMES)  # type: ignore[call-overload]
    # The reference generator (with the planned join polynomial), so that C can feed the
    # controller without a second implementation of y_r. Appended last: the functions
    # before it keep their generated code.
    ref = ca.Function("flexarm_reference", [t, p], list(reference()(t, p)), ["t", "p"], ["y_r", "y_r_dot"])
    # what the C SIL measures (offset, noise, encoder) and where the controller starts from it
    sensor = _renamed(sampled_sensor(), "flexarm_sensor")
    ctrl_init = _renamed(controller_functions()["controller_initial_state"], "flexarm_controller_initial_state")
    return (closed, step, rollout, controller, plant_step, init, signals, ref, sensor, ctrl_init)


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` (an SX Function) under ``name``, with the same inputs and outputs (inlined)."""
    syms = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = fn.call(syms)
    return ca.Function(name, syms, outs, fn.name_in(), fn.name_out())


def guard_exp_of_squares(fn: ca.Function, limit: float, name: str) -> tuple[ca.Function, int]:
    """Rebuild an SX Function with every exp(x^2) (or exp(min(x^2, c))) replaced by exp(min(., limit)).

    The graph is replayed instruction by instruction, so every other operation is the
    same; with ``limit = inf`` the result equals ``fn`` bit for bit.

    Parameters
    ----------
    fn : casadi.Function
        An SX Function.
    limit : float
        The largest exponent passed to exp.
    name : str
        The new Function's name.

    Returns
    -------
    (casadi.Function, int)
        The guarded Function and the number of exp nodes it guards.

    Raises
    ------
    CodegenError
        If ``fn`` is not an SX Function or holds an instruction this replay does not know.
    """
    if not fn.is_a("SXFunction"):
        raise CodegenError(f"{fn.name()}: only SX Functions can be guarded (it is {fn.class_name()})")
    inputs = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outputs = [ca.SX(fn.sparsity_out(i)) for i in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    squares: set[int] = set()  # work slots that currently hold a sq(.)
    guarded = 0
    for k in range(fn.n_instructions()):
        op, i_in, i_out = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = inputs[i_in[0]].nz[i_in[1]]
        elif op == ca.OP_OUTPUT:
            outputs[i_out[0]].nz[i_out[1]] = work[i_in[0]]
            continue
        elif op == ca.OP_CONST:
            work[i_out[0]] = ca.SX(fn.instruction_constant(k))
        elif op in (ca.OP_PARAMETER, ca.OP_CALL):
            raise CodegenError(f"{fn.name()}: instruction {op} cannot be replayed")
        elif len(i_in) == 1:
            arg = work[i_in[0]]
            if op == ca.OP_EXP and i_in[0] in squares:
                arg = ca.fmin(arg, limit)
                guarded += 1
            work[i_out[0]] = ca.SX.unary(op, arg)
        else:
            work[i_out[0]] = ca.SX.binary(op, work[i_in[0]], work[i_in[1]])
        # a square, or the Nussbaum cap's min(square, ln cap), is what exp must not see above limit
        if op == ca.OP_SQ or (op == ca.OP_FMIN and any(i in squares for i in i_in)):
            squares.add(i_out[0])
        else:
            squares.discard(i_out[0])
    names_in = [fn.name_in(i) for i in range(fn.n_in())]
    names_out = [fn.name_out(i) for i in range(fn.n_out())]
    return ca.Function(name, inputs, outputs, names_in, names_out), guarded


@cache
def _float_functions() -> tuple[tuple[ca.Function, int], ...]:
    from ..model.sampled import controller_increment

    prefix = BUILDS["double"].prefix + "_"
    out = []
    for fn in _double_functions():
        if fn.is_a("SXFunction"):
            if fn.name() == "flexarm_controller_step":
                # the float API sums the state compensated: it needs the increment, not xc + it
                fn = _renamed(controller_increment(), fn.name())
            new = BUILDS["float"].prefix + "_" + fn.name()[len(prefix) :]
            out.append(guard_exp_of_squares(fn, FLOAT_EXP_LIMIT, new))
    return tuple(out)


def exported_functions(real: str = "double") -> list[ca.Function]:
    """The Functions compiled into the ``real`` build (see :data:`BUILDS`), in a fixed order.

    Parameters
    ----------
    real : {"double", "float"}

    Returns
    -------
    list of casadi.Function

    Raises
    ------
    CodegenError
        For an unknown ``real``.
    """
    if real == "double":
        return list(_double_functions())
    if real == "float":
        return [fn for fn, _ in _float_functions()]
    raise CodegenError(f"--real {real!r}: must be one of {', '.join(BUILDS)}")


def controller_state_names() -> list[str]:
    """The controller's states: the closed loop's without the plant's (49).

    Returns
    -------
    list of str
        ``state_names()[N_PLANT:]``.
    """
    return state_names()[N_PLANT:]


def p_dependencies(fn: ca.Function) -> list[str]:
    """The entries of p that ``fn``'s outputs depend on, from the structural sparsity of
    the Jacobian of every output with respect to p (an entry is listed if any output's
    expression graph reaches it; a numerical zero derivative does not remove it).

    Parameters
    ----------
    fn : casadi.Function
        A Function with an input named ``p``.

    Returns
    -------
    list of str
        Names from :func:`flexarm_sym.parameter_names`, in p's order.
    """
    names = parameter_names()
    i = fn.index_in("p")
    used: set[int] = set()
    for o in range(fn.n_out()):
        used |= set(fn.jac_sparsity(o, i).get_col())
    return [names[j] for j in sorted(used)]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _c_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").upper()


def _work_sizes(functions) -> dict[str, int]:
    sizes = {"arg": 1, "res": 1, "iw": 1, "w": 1}
    for fn in functions:
        for key, value in (("arg", fn.sz_arg()), ("res", fn.sz_res()), ("iw", fn.sz_iw()), ("w", fn.sz_w())):
            sizes[key] = max(sizes[key], int(value))
    return sizes


def constants_header() -> str:
    """The text of ``flexarm_constants.h``.

    Returns
    -------
    str
        Every size and index the hand-written C needs (N_P, N_STATES, the layout of X, the
        signal and p indices, the presets), the plain API's work sizes (the largest of both
        builds), the documented input ranges, the tracking targets and the float guard.
    """
    from ..model.closed_loop import LAYOUT

    lines = [
        "/* Generated by `flexarm codegen` (do not edit): the sizes and indices of the generated code,",
        " * the work sizes of the plain controller API, its documented input ranges and the tracking",
        " * targets. Shared by flexarm.c (double) and flexarm_f.c (float). */",
        "#ifndef FLEXARM_CONSTANTS_H",
        "#define FLEXARM_CONSTANTS_H",
        "",
        f"#define FLEXARM_N_P {len(parameter_names())}",
        f"#define FLEXARM_N_STATES {N_STATES}",
        f"#define FLEXARM_N_PLANT {N_PLANT}",
        f"#define FLEXARM_N_CONTROLLER {N_CONTROLLER}",
        f"#define FLEXARM_ROLLOUT_STEPS {ROLLOUT_STEPS}",
        f"#define FLEXARM_N_SIGNALS {len(SIGNAL_NAMES)}",
        "",
        "/* Start and length of each part of X (closed_loop.LAYOUT); subtract FLEXARM_N_PLANT for xc. */",
    ]
    for part, n in LAYOUT:
        lines += [
            f"#define FLEXARM_X_{_c_name(part)} {SLICES[part].start}",
            f"#define FLEXARM_X_{_c_name(part)}_LEN {n}",
        ]
    lines += [
        f"#define FLEXARM_XC_ZETA {SLICES['zeta'].start - N_PLANT}",
        "",
        "/* Output index of each signal of flexarm_signals (res[i]). */",
    ]
    lines += [f"#define FLEXARM_SIGNAL_{_c_name(s)} {i}" for i, s in enumerate(SIGNAL_NAMES)]
    lines += ["", "/* Index of each entry of p (manifest.json's p_names). */"]
    lines += [f"#define FLEXARM_P_{_c_name(s)} {i}" for i, s in enumerate(parameter_names())]
    presets = _presets()
    lines += [
        "",
        "/* The presets whose p is written as params_<name>.txt. */",
        f"#define FLEXARM_N_PRESETS {len(presets)}",
        "#define FLEXARM_PRESET_NAMES " + ", ".join(f'"{n}"' for n in presets),
    ]
    api = [
        fn
        for fn in _double_functions() + tuple(exported_functions("float"))
        if fn.name().endswith(("_controller_step", "_controller_initial_state"))
    ]
    sizes = _work_sizes(api)
    lines += [
        "",
        "/* Work sizes of the plain controller API: the largest of flexarm_controller_step and",
        " * flexarm_controller_initial_state in either build, at least 1 (a C array cannot be empty). */",
    ]
    lines += [f"#define FLEXARM_CTRL_SZ_{key.upper()} {value}" for key, value in sizes.items()]
    lines += [
        "",
        "/* Documented input ranges (README, flexarm_controller.h): inside them every output of",
        " * flexarm_controller_step and flexarm_rk4_step is finite (the fuzz test checks it). */",
    ]
    lines += [f"#define FLEXARM_RANGE_{_c_name(k)} {float(v)!r}" for k, v in INPUT_RANGES.items()]
    flags = [parameter_names().index(name) for name in P_FLAGS]
    lines += [
        f'#define FLEXARM_RANGE_PRESET "{RANGE_PRESET}"',
        "/* The switches of p (0/1/2 choices, the actuator's sign), which the range does not scale. */",
        f"#define FLEXARM_N_P_FLAGS {len(flags)}",
        "#define FLEXARM_P_FLAGS {" + ", ".join(map(str, flags)) + "}",
        "",
        "/* Tracking targets: RMS and max |y - y_r| over [FLEXARM_TARGET_T_START, t_final] [rad, s]. */",
        f"#define FLEXARM_TARGET_RMS_ERROR {TARGET_RMS_ERROR!r}",
        f"#define FLEXARM_TARGET_MAX_ERROR {TARGET_MAX_ERROR!r}",
        f"#define FLEXARM_TARGET_T_START {SETTLE_S!r}",
        "",
        "/* The float build clamps the exponent of exp(zeta^2) here (FLT_MAX = e^88.72). */",
        f"#define FLEXARM_F_EXP_LIMIT {FLOAT_EXP_LIMIT!r}",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _function_entry(fn: ca.Function) -> dict:
    return {
        "name": fn.name(),
        "inputs": [[fn.name_in(i), fn.nnz_in(i)] for i in range(fn.n_in())],
        "outputs": [[fn.name_out(i), fn.nnz_out(i)] for i in range(fn.n_out())],
        "p_dependencies": p_dependencies(fn),
    }


@dataclass(frozen=True)
class ParamSet:
    """One parameter vector a folder holds: ``params_<name>.txt`` and ``flexarm_p_<name>`` in
    :data:`PARAMS_HEADER`, from a preset or from the user's settings."""

    name: str
    settings: Any  # flexarm_sym.settings.Settings
    preset: bool  # a preset of PRESETS (else the user's settings, written as settings_<name>.toml)

    @property
    def file(self) -> str:
        """``params_<name>.txt``."""
        return f"params_{self.name}.txt"

    @property
    def array(self) -> str:
        """The C array's name in :data:`PARAMS_HEADER`: ``flexarm_p_<name>``."""
        return f"flexarm_p_{_c_name(self.name).lower()}"

    @property
    def settings_file(self) -> str | None:
        """``settings_<name>.toml`` for the user's settings (None for a preset)."""
        return None if self.preset else f"settings_{self.name}.toml"


def param_sets(settings: Any = None, name: str | None = None) -> list[ParamSet]:
    """The parameter vectors ``flexarm codegen`` writes.

    Parameters
    ----------
    settings : Settings, optional
        The user's settings (``--config`` / ``--set``); None: every preset of PRESETS.
    name : str, optional
        Its name in the file names (default ``"custom"``): letters, digits, ``_`` and ``-``.

    Returns
    -------
    list of ParamSet

    Raises
    ------
    CodegenError
        For a name that is not a C identifier's tail or a file name.
    """
    from ..settings import preset

    if settings is None:
        return [ParamSet(n, preset(n), True) for n in _presets()]
    name = name or "custom"
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
        raise CodegenError(f"--name {name!r}: must be 1-64 letters, digits, '_' or '-' (it names params_<name>.txt)")
    return [ParamSet(name, settings, False)]


def params_header(sets: list[ParamSet]) -> str:
    """The text of :data:`PARAMS_HEADER`: each set's p as a ``static const double`` array.

    Parameters
    ----------
    sets : list of ParamSet

    Returns
    -------
    str
        A C header; each entry commented with its name in p.
    """
    from ..model.parameters import parameter_vector
    from ..settings import settings_hash

    names = parameter_names()
    lines = [
        "/* Generated by `flexarm codegen` (do not edit): the parameter vectors of this folder, in the",
        " * order of manifest.json's p_names (FLEXARM_P_* of flexarm_constants.h), one static const",
        " * array per setting (the same numbers as params_<name>.txt): pass it to flexarm_ctrl_init. */",
        "#ifndef FLEXARM_PARAMS_H",
        "#define FLEXARM_PARAMS_H",
        "",
        "#include <math.h> /* INFINITY */",
        "",
        '#include "flexarm_constants.h"',
    ]
    for ps in sets:
        p = parameter_vector(ps.settings)
        lines += [
            "",
            f"/* {ps.name}: settings SHA-256 {settings_hash(ps.settings)} */",
            f"static const double {ps.array}[FLEXARM_N_P] = {{",
        ]
        lines += [f"    {_c_double(float(v))}, /* {n} */" for n, v in zip(names, p)]
        lines += ["};"]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _c_double(v: float) -> str:
    """A double as C source: exact (repr), +-inf as C99's INFINITY (an option that is off)."""
    if v == float("inf"):
        return "INFINITY"
    if v == float("-inf"):
        return "-INFINITY"
    text = repr(v)
    return text if any(c in text for c in ".e") else text + ".0"


def hand_written_files() -> list[str]:
    """The hand-written C shipped in the package (:data:`HAND_WRITTEN_DIR`), copied into every folder.

    Returns
    -------
    list of str
        File names, sorted.
    """
    return sorted(p.name for p in HAND_WRITTEN_DIR.iterdir() if p.is_file() and not p.name.startswith("."))


def _generate_build(build: Build, out: Path, sets: list[ParamSet]) -> list[Path]:
    from ..settings import settings_hash

    cg = ca.CodeGenerator(build.source, build.options)
    functions = exported_functions(build.real)
    for fn in functions:
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        for name in build.files:
            shutil.copyfile(Path(tmp) / name, out / name)
    manifest = {
        "flexarm_sym_version": __version__,  # the package's version string: the same for every build of a commit
        "casadi_version": ca.__version__,  # type: ignore[attr-defined]  # not in casadi's stubs
        "real": build.real,
        "options": build.options,
        "cflags": CFLAGS,
        "constants_header": CONSTANTS_HEADER,
        "functions": [_function_entry(fn) for fn in functions],
        "controller_api": list(CONTROLLER_API),
        "p_names": parameter_names(),
        "state_names": state_names(),
        "controller_state_names": controller_state_names(),
        "params": [
            {
                "name": ps.name,
                "file": ps.file,
                "header": PARAMS_HEADER,
                "array": ps.array,
                "settings_sha256": settings_hash(ps.settings),
                "settings": f"preset {ps.name}" if ps.preset else ps.settings_file,
            }
            for ps in sets
        ],
        # machine-dependent, so outside this byte-reproducible manifest:
        "cost": "cost.json (.text, worst-case stack and ns per step at -Os and -O2; written by `flexarm c-cost "
        "--out generated/cost.json` on the machine it names)",
    }
    if build.real == "double":
        manifest["rollout_steps"] = ROLLOUT_STEPS
    else:
        manifest["exp_guard"] = {
            "what": "exp(x^2) -> exp(min(x^2, limit)): the Nussbaum gain exp(zeta^2) cos(pi zeta/2)",
            "limit": FLOAT_EXP_LIMIT,
            "zeta_exact_up_to": FLOAT_EXP_LIMIT**0.5,
            "guarded_nodes": {fn.name(): n for fn, n in _float_functions()},
        }
    shared = [CONSTANTS_HEADER, PARAMS_HEADER, PARAMS_MAKE, *(ps.file for ps in sets), *hand_written_files()]
    shared += [ps.settings_file for ps in sets if ps.settings_file]
    manifest["sha256"] = {name: _sha(out / name) for name in build.files + shared}
    (out / build.manifest).write_text(json.dumps(manifest, indent=2) + "\n")
    return [out / name for name in build.files] + [out / build.manifest]


def generate(
    out: Path, reals: Iterable[str] = tuple(BUILDS), settings: Any = None, name: str | None = None
) -> list[Path]:
    """Write a self-contained C folder: the builds ``reals``, the shared files and the hand-written C.

    Parameters
    ----------
    out : Path
        Target folder (created if missing).
    reals : iterable of str
        Keys of :data:`BUILDS` to write; the shared files (``flexarm_constants.h``, the
        parameter vectors, the hand-written C of :data:`HAND_WRITTEN_DIR`) are written every time.
    settings : Settings, optional
        The user's settings: the folder holds their p (``params_<name>.txt``, ``flexarm_p_<name>``
        in ``flexarm_params.h``) and ``settings_<name>.toml``; None: every preset's p (the
        repository's generated/).
    name : str, optional
        The user's setting's name (default ``"custom"``).

    Returns
    -------
    list of Path
        Every file written.

    Raises
    ------
    CodegenError
        For an unknown build or a bad name.
    """
    unknown = [r for r in reals if r not in BUILDS]
    if unknown:
        raise CodegenError(f"--real {unknown[0]!r}: must be one of {', '.join(BUILDS)}")
    from ..model.parameters import parameter_vector
    from ..settings import settings_to_toml

    sets = param_sets(settings, name)
    out.mkdir(parents=True, exist_ok=True)
    (out / CONSTANTS_HEADER).write_text(constants_header())
    written = [out / CONSTANTS_HEADER]
    for ps in sets:
        (out / ps.file).write_text("".join(f"{float(v)!r}\n" for v in parameter_vector(ps.settings)))
        written.append(out / ps.file)
        if ps.settings_file:
            (out / ps.settings_file).write_text(settings_to_toml(ps.settings))
            written.append(out / ps.settings_file)
    (out / PARAMS_HEADER).write_text(params_header(sets))
    default = next((ps for ps in sets if ps.name == "designed"), sets[0])
    (out / PARAMS_MAKE).write_text(
        "# Generated by `flexarm codegen` (do not edit): the p file the Makefile's runs use.\n"
        f"PARAMS = {default.file}\n"
    )
    written += [out / PARAMS_HEADER, out / PARAMS_MAKE]
    for fname in hand_written_files():
        shutil.copyfile(HAND_WRITTEN_DIR / fname, out / fname)
        written.append(out / fname)
    for real in reals:
        written += _generate_build(BUILDS[real], out, sets)
    return written


def check(out: Path, reals: Iterable[str] = tuple(BUILDS)) -> list[str]:
    """Regenerate into a temporary folder; return the names of files in ``out`` that differ.

    A folder written for the user's settings (its manifest names a ``settings_<name>.toml``)
    is regenerated from that file; any other from the presets.

    Parameters
    ----------
    out : Path
        The folder to check.
    reals : iterable of str
        The builds to check (the shared files always are).

    Returns
    -------
    list of str
        Stale or missing file names (empty when up to date).
    """
    settings, name = folder_settings(out)
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate(Path(tmp), reals, settings, name)
        stale = []
        for path in fresh:
            mine = out / path.name
            if not mine.exists() or mine.read_bytes() != path.read_bytes():
                stale.append(path.name)
    return stale


def folder_settings(src: Path) -> tuple[Any, str | None]:
    """The user's settings a C folder was written for, from its manifest and settings_<name>.toml.

    Parameters
    ----------
    src : Path
        A folder written by :func:`generate`.

    Returns
    -------
    (Settings or None, str or None)
        The settings and their name; (None, None) for a folder of the presets (or one without a
        readable manifest).

    Raises
    ------
    CodegenError
        If the manifest names a settings file that is missing or invalid.
    """
    from ..errors import SettingsError
    from ..settings import load_settings

    for build in BUILDS.values():
        try:
            entries = json.loads((src / build.manifest).read_text()).get("params", [])
        except (OSError, ValueError, AttributeError):
            continue
        for entry in entries if isinstance(entries, list) else []:
            file = entry.get("settings") if isinstance(entry, dict) else None
            if isinstance(file, str) and file.endswith(".toml"):
                try:
                    return load_settings(src / file), str(entry.get("name"))
                except (OSError, SettingsError) as exc:
                    raise CodegenError(f"{src / file}: {exc}; regenerate the folder with `flexarm codegen`") from exc
        return None, None
    return None, None


def compile_error(cmd: list[str], stderr: str) -> CodegenError:
    """One line for a failed compile or link: what failed, the compiler's first error, the fix.

    Parameters
    ----------
    cmd : list of str
        The command that failed.
    stderr : str
        Its standard error.

    Returns
    -------
    CodegenError
        To raise.
    """
    sources = [a for a in cmd if a.endswith(".c")] or [a for a in cmd if a.endswith(".o")]
    # the linker's own summary ("collect2: error: ld returned 1") says less than the line above it
    lines = [ln.strip() for ln in stderr.strip().splitlines() if ln.strip() and "collect2" not in ln]
    first = next((ln for ln in lines if "error" in ln or "undefined reference" in ln), lines[0] if lines else "")
    what = ", ".join(Path(a).name for a in sources[:3]) or " ".join(cmd[:2])
    return CodegenError(
        f"{cmd[0]} failed on {what}: {first or 'no message'}; if the C was edited or is incomplete, regenerate "
        "it with `flexarm codegen --out DIR`; if the compiler rejects a flag, check $CC"
    )


def require_compiler(compiler: str = "gcc") -> None:
    """Check that ``compiler`` is on PATH.

    Parameters
    ----------
    compiler : str
        The compiler's command.

    Raises
    ------
    CodegenError
        With one line naming the compiler and how to install it.
    """
    if shutil.which(compiler) is None:
        raise CodegenError(f"no C compiler '{compiler}' on PATH: install gcc (e.g. apt-get install gcc)")


def compile_shared(
    src_dir: Path, build: Path, cflags: list[str] | None = None, compiler: str = "gcc", source: str = "flexarm.c"
) -> Path:
    """Compile ``src_dir/source`` into a shared library with the pinned flags.

    Parameters
    ----------
    src_dir, build : Path
        Where the C file is, and where the library goes.
    cflags : list of str, optional
        Flags instead of :data:`CFLAGS`.
    compiler : str
    source : str
        ``flexarm.c`` or ``flexarm_f.c``; the library is ``lib<stem>.so``.

    Returns
    -------
    Path
        The shared library.

    Raises
    ------
    CodegenError
        If the compiler is missing or the compilation fails.
    """
    require_compiler(compiler)
    build.mkdir(parents=True, exist_ok=True)
    lib = build / f"lib{Path(source).stem}.so"
    cmd = [compiler, *(cflags or CFLAGS), "-fPIC", "-shared", str(src_dir / source), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise compile_error(cmd, proc.stderr)
    return lib
