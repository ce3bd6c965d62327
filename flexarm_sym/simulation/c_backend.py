"""The C fast path of a Monte Carlo study: ``flexarm montecarlo --backend c``.

A study's samples differ only in the entries of p it draws (:data:`FREE`: the arm's and the
dead zone's parameters, the actuator's sign, x(0)); the controller keeps its nominal model.
So every other entry is folded into the loop's Functions, CasADi's ``cse`` shares what is
left, and q, the drawn entries, stays an input: one library serves every sample of the
study, at the cost of the fully specialised build (700 instructions for the designed loop's
right-hand side against 672 with every entry folded, and 1 200 generic; 6 295 for one sample
period of the deployable loop against 24 017 generic). The generic RHS with p as input
would work too, and cost 1.7x (continuous) to 3.8x (sampled) as much per evaluation.

The library is CasADi's C for those Functions with the hand-written driver
``codegen/flexarm_mc.c`` appended (``codegen/c/flexarm_rk_core.h`` pasted at its include, with
the integrators it picks from: ``flexarm_dp54_core.h``, ``flexarm_dop853_core.h`` and
``flexarm_adams_core.h``),
compiled once per study (cached on disk by the hash of its code, as
:mod:`flexarm_sym.simulation.compiled` caches) and called through ctypes. It runs a batch
of samples on POSIX threads (``--workers`` threads in this process; with ``--scheduler``,
:func:`chunk_rows` on each Dask worker, one thread a task):

* the continuous loop (``controller.sample_period = 0``) by the integrator a study's
  ``montecarlo.c_method`` picks (default ``"adams"``: Adams-Bashforth-Moulton PECE of variable
  step and order, ``flexarm_adams_core.h``; ``"dp54"``: the adaptive Dormand-Prince 5(4) of
  ``flexarm_dp54_core.h``, ``flexarm_dp54.c``'s too, and :func:`library`'s default;
  ``tune --backend c`` and ``simulate --verify`` take ``c_method`` too; ``"dop853"``: Dormand-Prince 8(5,3),
  ``flexarm_dop853_core.h``) at ``simulation.rtol`` and ``atol``,
  the signals and the limits on the dt_out grid by its dense output, the limits also at
  every step's end, and the exit from the limits located by bisection to dt_out / 1000
  (``simulate`` refines to the same);
* the sampled loop (``controller.sample_period > 0``) one sample period at a time, the same
  Function :func:`flexarm_sym.model.sampled.sampled_period` that ``simulate`` marches, with
  the same RK4 substeps and the same noise sequence.

``flexarm tune --backend c`` scores its scenarios by :func:`scenario_metrics`: the design's
entries of p (:data:`TUNED_SECTIONS`) are left free as well, so that one library serves every
trial of a law (the deployable period: 7 143 instructions).

The metrics are computed in C with montecarlo's definitions (the grid samples within the
limits, RMS and max |e| over t >= SETTLE_S; max |v| and the total variation of v over
t >= SETTLE_S and max |v| before it, as ``summary.steady_effort`` and ``startup_peak_v``
take them), so no trajectory crosses into Python. What depends on the drawn arm and the
reference alone, u*'s yardsticks for the effort ratios, is computed in Python per sample by
the functions ``summary.json`` uses (:func:`effort_from_output`).

How close to the Python path (tests/test_c_backend.py): the sampled loop runs the same
arithmetic but for the folding of p (rounding, ~1e-15 relative per period), so its metrics
agree to 1e-9 where the loop is stable; the continuous loop is a different integrator at the
same tolerances (DP54 or Adams against cvodes at rtol 1e-6: y within ~1e-6 rad), so its RMS
and max errors agree to 1e-5 rad. A sample whose loop diverges or wanders far (RMS error of radians)
is chaotic and only its status and verdict are comparable; the verdicts agree.

Not supported (the study runs on the Python path, after one line on stderr): the continuous
loop with sensor noise (``sensor.noise_std > 0``: cvodes restarts at every sample period
there), a continuous loop with a fixed-step ``simulation.integrator``, and a machine without
a C compiler.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..model.closed_loop import N_STATES, SLICES, controller_functions
from ..model.model import Model, build_model
from ..model.parameters import parameter_vector
from ..model.sampled import sampled_period, sensor
from ..settings import Settings
from . import compiled
from .montecarlo.drawing import PERTURBED, SIGN, X0
from .summary import SETTLE_S, effort_against_reference, reference_voltage

FREE = (*PERTURBED, SIGN, *X0)  # the entries of p a study draws (montecarlo.drawing)
DRIVER = "flexarm_mc.c"
RK_CORE = "c/flexarm_rk_core.h"  # picks the pair (flexarm_dp54.c's too), pasted into DRIVER at its #include
RK_PAIRS = ("c/flexarm_dp54_core.h", "c/flexarm_dop853_core.h", "c/flexarm_adams_core.h")  # pasted into RK_CORE
# the continuous loop's integrators: Dormand-Prince 5(4) and 8(5,3), Adams-Bashforth-Moulton PECE (orders 1 .. 12)
METHODS = ("dp54", "dop853", "adams")
_METHOD_DEFINE = {"dp54": "", "dop853": "#define FLEXARM_RK_DOP853 1\n", "adams": "#define FLEXARM_RK_ADAMS 1\n"}
DEFAULT_METHOD = "dp54"
BATCH_PER_THREAD = 4  # samples per thread in one call: progress, and Ctrl-C, between calls
H_MAX_S = 1e-2  # the largest Dormand-Prince step (the spec rollout's)

# the slots of a sample's output (flexarm_mc.c's FLEXARM_MC_* enum)
(
    STATUS,
    REASON,
    REASON_INDEX,
    REASON_VALUE,
    T_END,
    T_STOP,
    RMS,
    MAX_E,
    MAX_V,
    MAX_X5,
    ZETA_FINAL,
    N_GRID,
    N_LATE,
    N_RHS,
    N_STEPS,
    N_REJECT,
    WALL_S,
    CPU_S,
    MAX_V_LATE,
    TV_V_LATE,
    MAX_V_EARLY,
    N_OUT,
) = range(22)
_STATUS = {0: "ok", 1: "diverged", 2: "integrator_failed", 3: "error"}
(_NONFINITE, _ZETA, _VOLTAGE, _CURRENT, _STATE, _SIGNAL, _STEP, _BUDGET, _RHS, _INITIAL) = range(1, 11)


class _Config(ctypes.Structure):
    """flexarm_mc.c's flexarm_mc_config, field for field."""

    _fields_ = [
        ("t_final", ctypes.c_double),
        ("dt_out", ctypes.c_double),
        ("rtol", ctypes.c_double),
        ("atol", ctypes.c_double),
        ("h_max", ctypes.c_double),
        ("settle", ctypes.c_double),
        ("ts", ctypes.c_double),
        ("timeout_s", ctypes.c_double),
        ("lim", ctypes.c_double * 4),
        ("y_bias", ctypes.c_double),
        ("max_steps", ctypes.c_long),
        ("nq", ctypes.c_long),
        ("k_samples", ctypes.c_long),
        ("every", ctypes.c_long),
        ("i_x5", ctypes.c_long),
        ("i_zeta", ctypes.c_long),
    ]


def unsupported(settings: Settings) -> str | None:
    """Why the C fast path cannot run this study, or None if it can.

    Parameters
    ----------
    settings : Settings
        The study's settings.

    Returns
    -------
    str or None
        The reason, one line.
    """
    if settings.montecarlo.nominal != "pinned":
        return (
            f"montecarlo.nominal = {settings.montecarlo.nominal!r} varies the nominal model per sample, which the "
            "C fast path folds"
        )
    if settings.controller.sample_period > 0:
        return None
    if settings.sensor.noise_std > 0:
        return "the continuous loop with sensor noise (sensor.noise_std > 0) has no C fast path"
    if settings.simulation.integrator not in ("cvodes", "idas"):
        return f"simulation.integrator = {settings.simulation.integrator!r} has no C fast path (cvodes, idas have)"
    return None


TUNED_SECTIONS = ("observer", "controller", "filter", "fuzzy")  # what flexarm tune varies between trials


def free_names(p_names: Sequence[str], sections: Sequence[str] = ()) -> tuple[str, ...]:
    """The entries of p left free: :data:`FREE`, and every entry of ``sections``.

    Parameters
    ----------
    p_names : sequence of str
        The model's p names.
    sections : sequence of str
        Sections left free besides (``tune``: :data:`TUNED_SECTIONS`, the controller's design).

    Returns
    -------
    tuple of str
        In the order of q.
    """
    extra = tuple(n for n in p_names if n.split(".", 1)[0] in sections and n not in FREE)
    return (*FREE, *extra)


def _free_indices(p_names: Sequence[str], sections: Sequence[str] = ()) -> list[int]:
    names = list(p_names)
    return [names.index(name) for name in free_names(p_names, sections)]


def _folded(p: np.ndarray, free: list[int], q: ca.SX, bias: tuple[int, ca.SX] | None = None) -> ca.SX:
    entries = [ca.SX(float(v)) for v in p]
    for k, i in enumerate(free):
        entries[i] = q[k]
    if bias is not None:
        entries[bias[0]] = bias[1]
    return ca.vertcat(*entries)


def study_functions(base: Settings, model: Model, sections: Sequence[str] = ()) -> list[ca.Function]:
    """The study's Functions with every entry of p but q (:data:`FREE`) folded, then ``cse``.

    Parameters
    ----------
    base : Settings
        The study's base settings (``montecarlo.study_base``).
    model : Model
        Its model.
    sections : sequence of str
        Sections of p left free besides :data:`FREE` (:func:`free_names`).

    Returns
    -------
    list of casadi.Function
        Continuous: ``flexarm_mc_rhs(t, X, q) -> (dX, v_cmd)`` (v_cmd, which the step ends' limit
        check takes from the step's last evaluation, shares the RHS's subexpressions),
        ``flexarm_mc_ref(t, q) -> y_r``, ``flexarm_mc_vc(t, X, q, y_bias) -> [v, v_cmd]`` (the grid
        times' signals: e = x1 - y_r is formed in C where the metrics take it, t >= SETTLE_S) and
        ``flexarm_mc_out(t, X, q, y_bias) -> [e, v, v_cmd]`` (all three, the same expressions);
        sampled: ``flexarm_mc_period(X, t, noise, q) -> (X_next, y, v)`` and ``flexarm_mc_out``.
        ``flexarm_mc_out`` is last in both.
    """
    p, free = model.p, _free_indices(model.p_names, sections)
    t, X, q, b = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("q", len(free)), ca.SX.sym("y_bias")
    i_bias = list(model.p_names).index("sensor.y_bias")
    sig = model.signals(t, X, _folded(p, free, q, (i_bias, b)))
    names = model.signals.name_out()
    y, y_r, v, v_cmd = (sig[names.index(n)] for n in ("y", "y_r", "v", "v_cmd"))
    out = ca.Function("flexarm_mc_out", [t, X, q, b], [ca.cse(ca.vertcat(y - y_r, v, v_cmd))])
    ts = base.controller.sample_period
    if ts > 0:
        from .sampled import plant_substeps

        period = sampled_period(plant_substeps(base), base.controller.law)
        noise = ca.SX.sym("noise")
        Xn, yk, vk = period(X, t, noise, _folded(p, free, q), ts)
        both = ca.cse(ca.vertcat(Xn, yk, vk))
        main = ca.Function("flexarm_mc_period", [X, t, noise, q], [both[:N_STATES], both[N_STATES], both[N_STATES + 1]])
    else:
        folded = _folded(p, free, q)
        v_cmd_rhs = model.signals(t, X, folded)[names.index("v_cmd")]
        both = ca.cse(ca.vertcat(model.closed_loop(t, X, folded), v_cmd_rhs))
        main = ca.Function("flexarm_mc_rhs", [t, X, q], [both[:N_STATES], both[N_STATES]])
        ref = ca.Function("flexarm_mc_ref", [t, q], [ca.cse(y_r)])
        vc = ca.Function("flexarm_mc_vc", [t, X, q, b], [ca.cse(ca.vertcat(v, v_cmd))])
        return [main, ref, vc, out]
    return [main, out]


def out_reads(out: ca.Function) -> list[int]:
    """The entries of X that ``flexarm_mc_out(t, X, q, y_bias)`` reads (those in its expression graph).

    At a grid time the driver interpolates only these (and x1, x5, zeta) when a bound says the
    other states are within the limits (``FLEXARM_MC_OUT_READS``).

    Parameters
    ----------
    out : casadi.Function
        ``flexarm_mc_out`` of :func:`study_functions`.

    Returns
    -------
    list of int
        The indices into X, ascending.
    """
    xs = [ca.SX.sym(f"x{i}") for i in range(out.size1_in(1))]
    args = [ca.SX.sym(out.name_in(i), out.sparsity_in(i)) for i in range(out.n_in())]
    args[1] = ca.vertcat(*xs)
    used = {v.name() for v in ca.symvar(ca.vertcat(*out.call(args)))}
    return [i for i, x in enumerate(xs) if x.name() in used]


#: CasADi's fmax and fmin (C99), each a call into libm at -O2, and the same functions inline: libm's
#: result for every pair (x > y ? x : y, or y when x is NaN; x when y is NaN), signed zeros included
#: (glibc's maxsd/minsd keep y on a tie; tests/test_c_backend.py checks them against libm's).
MIN_MAX_INLINE = {
    "  return fmax(x, y);": "  return x > y || y != y ? x : y; /* fmax, inline (flexarm_sym) */",
    "  return fmin(x, y);": "  return x < y || y != y ? x : y; /* fmin, inline (flexarm_sym) */",
}


def inline_min_max(code: str) -> str:
    """``code`` (CasADi's C) with its fmax and fmin helpers computed inline (:data:`MIN_MAX_INLINE`).

    The designed loop's Functions call them 22 (RHS) and 9 (signals) times an evaluation; inline, they are a
    compare and a branch instead of a call. A helper written otherwise (another CasADi) is left as is.

    Parameters
    ----------
    code : str
        The C of :func:`flexarm_sym.simulation.compiled.source`.

    Returns
    -------
    str
        The same C with the helpers' C99 branch replaced.
    """
    for old, new in MIN_MAX_INLINE.items():
        code = code.replace(old, new)
    return code


def _paste(text: str, what: str, header: str) -> str:
    """``text`` with the package's ``header`` (a path under codegen/) pasted at its one ``#include``."""
    include = f'#include "{Path(header).name}"'
    if text.count(include) != 1:
        raise RuntimeError(f"{what} must #include {Path(header).name} exactly once")
    code = resources.files("flexarm_sym.codegen").joinpath(header).read_text().rstrip("\n")
    return text.replace(include, code)


def _driver_source(method: str = DEFAULT_METHOD) -> str:
    """:data:`DRIVER` with :data:`RK_CORE` and :data:`RK_PAIRS` pasted at their ``#include`` (the library is
    built from one string), the pair ``method`` picked."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    driver = _paste(resources.files("flexarm_sym.codegen").joinpath(DRIVER).read_text(), DRIVER, RK_CORE)
    for pair in RK_PAIRS:
        driver = _paste(driver, RK_CORE, pair)
    return _METHOD_DEFINE[method] + driver


def _compile(name: str, code: str) -> Path | None:
    """The cached library of ``code`` (built with -pthread), or None after one line on stderr."""
    compiler = compiled.find_compiler()
    if compiler is None:
        print("flexarm: no C compiler found ($CC, gcc or cc) for --backend c", file=sys.stderr)
        return None
    compiler = f"{compiler} -pthread"
    try:
        folder = compiled.cache_dir()
        version = ca.__version__  # type: ignore[attr-defined]  # not in casadi's stubs
        key = hashlib.sha256(
            "\n".join([code, compiled._compiler_identity(compiler), " ".join(compiled.CFLAGS), version]).encode()
        )
        lib = folder / f"{name}-{key.hexdigest()[:24]}.so"
        with compiled._locked(folder / "compile.lock"):
            if compiled.verified(lib) is not True:
                compiled._remove(lib)
                compiled._build(code, lib, compiler)
        if compiled.verified(lib) is not True:  # checked again just before the dlopen
            raise RuntimeError(f"{lib} does not match its recorded SHA-256")
    except (OSError, RuntimeError) as exc:
        print(f"flexarm: compiling the C fast path failed ({exc})", file=sys.stderr)
        return None
    return lib


@dataclass(frozen=True)
class StudyLibrary:
    """A compiled study: the library, its entry point and what it needs per sample."""

    cdll: Any
    path: Path
    model: Model
    free: tuple[int, ...]
    sampled: bool
    functions: tuple[ca.Function, ...]
    method: str = DEFAULT_METHOD


_LIBRARIES: dict[tuple, StudyLibrary | None] = {}


def _build_library(
    base: Settings, sections: Sequence[str], method: str = DEFAULT_METHOD, defines: str = ""
) -> StudyLibrary | None:
    """The study's library (``defines``: more ``#define`` lines at its head, for the tests' A/B builds)."""
    model = build_model(base)
    fns = study_functions(base, model, sections)
    sampled = base.controller.sample_period > 0
    head = "#define _POSIX_C_SOURCE 200809L\n" + ("#define FLEXARM_MC_SAMPLED 1\n" if sampled else "")
    head += f"#define FLEXARM_MC_OUT_READS {', '.join(map(str, out_reads(fns[-1])))}\n" + defines
    code = head + inline_min_max(compiled.source("flexarm_mc", fns)) + "\n" + _driver_source(method)
    path = _compile("flexarm_mc_" + ("sampled" if sampled else "continuous"), code)
    if path is None:
        return None
    cdll = ctypes.CDLL(str(path))
    cdll.flexarm_mc_run.restype = ctypes.c_int
    ptr = ctypes.c_void_p
    cdll.flexarm_mc_run.argtypes = [ctypes.POINTER(_Config), ctypes.c_long, ptr, ptr, ptr, ctypes.c_int, ptr]
    if not sampled:
        cdll.flexarm_mc_trajectory.restype = ctypes.c_int
        cdll.flexarm_mc_trajectory.argtypes = [ctypes.POINTER(_Config), ptr, ptr, ptr, ctypes.c_int, ptr]
        cdll.flexarm_mc_time_rhs.restype = ctypes.c_double
        cdll.flexarm_mc_time_rhs.argtypes = [ctypes.POINTER(_Config), ptr, ptr, ctypes.c_long, ctypes.c_long]
    if cdll.flexarm_mc_n_out() != N_OUT or cdll.flexarm_mc_sizeof_config() != ctypes.sizeof(_Config):
        raise RuntimeError(f"{path}: its driver does not match flexarm_sym.simulation.c_backend")
    free = tuple(_free_indices(model.p_names, sections))
    return StudyLibrary(cdll, path, model, free, sampled, tuple(fns), method)


def library(base: Settings, sections: Sequence[str] = (), method: str = DEFAULT_METHOD) -> StudyLibrary | None:
    """The compiled study of ``base`` (built once per process and cached on disk).

    One library serves every setting with the same structure (the law, the sampling, the
    plant's substeps) and the same folded entries of p: its key is those, not the settings.

    Parameters
    ----------
    base : Settings
        The study's base settings.
    sections : sequence of str
        Sections of p left free besides :data:`FREE` (:func:`free_names`).
    method : str
        The continuous loop's integrator (:data:`METHODS`): ``"dp54"``, Dormand-Prince 5(4)
        (the default), ``"dop853"``, Dormand-Prince 8(5,3), or ``"adams"``, Adams-Bashforth-Moulton
        PECE (orders 1 .. 12, Shampine and Gordon). The sampled loop ignores it.

    Returns
    -------
    StudyLibrary or None
        None when no compiler is found or compiling fails (said in one line on stderr).

    Raises
    ------
    ValueError
        If ``method`` is not one of :data:`METHODS`.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    from .sampled import plant_substeps

    p = parameter_vector(base)
    names = list(build_model(base).p_names)
    fixed = np.array(p, dtype=float)
    fixed[_free_indices(names, sections)] = 0.0
    ts = base.controller.sample_period
    method = method if ts == 0 else DEFAULT_METHOD
    key = (base.controller.law, ts, plant_substeps(base) if ts > 0 else 0, tuple(sections), fixed.tobytes(), method)
    if key not in _LIBRARIES:
        _LIBRARIES[key] = _build_library(base, sections, method)
    return _LIBRARIES[key]


def _config(base: Settings, lib: StudyLibrary, rtol: float | None = None, atol: float | None = None) -> _Config:
    sim, ts = base.simulation, base.controller.sample_period
    cfg = _Config()
    cfg.t_final, cfg.dt_out = sim.t_final, sim.dt_out
    cfg.rtol, cfg.atol = sim.rtol if rtol is None else rtol, sim.atol if atol is None else atol
    cfg.h_max, cfg.settle, cfg.ts = min(H_MAX_S, sim.t_final), SETTLE_S, ts
    cfg.timeout_s = base.montecarlo.timeout_per_sample
    cfg.lim[:] = [sim.voltage_limit, sim.current_limit, sim.zeta_limit, sim.state_limit]
    cfg.y_bias = base.sensor.y_bias
    cfg.max_steps = int(min(sim.max_steps, 2**62))
    cfg.nq = len(lib.free)
    cfg.k_samples = int(round(sim.t_final / ts)) if ts > 0 else 0
    cfg.every = max(1, int(round(sim.dt_out / ts))) if ts > 0 else 1
    cfg.i_x5, cfg.i_zeta = SLICES["x"].start + 4, SLICES["zeta"].start
    return cfg


def _inputs(base: Settings, lib: StudyLibrary, index: int, k_samples: int):
    """(the sample, q, X0, noise) of sample ``index``."""
    from .montecarlo import draw

    sample = draw(base, index)
    return (sample, *_settings_inputs(sample.settings, lib, k_samples, f"sample {index}"))


def _settings_inputs(settings: Settings, lib: StudyLibrary, k_samples: int, what: str):
    """(q, X0, noise) of one run of ``settings`` on ``lib``."""
    from .sampled import measurement_noise

    p = parameter_vector(settings)
    fixed = np.ones(len(p), bool)
    fixed[list(lib.free)] = False
    if not np.array_equal(p[fixed], lib.model.p[fixed]):
        names = [lib.model.p_names[i] for i in np.nonzero(fixed & (p != lib.model.p))[0]]
        raise RuntimeError(f"{what} changes entries of p the C fast path folded: {', '.join(names)}")
    q = p[list(lib.free)]
    noise = None
    if lib.sampled:
        noise = measurement_noise(settings, k_samples)
        x0 = np.asarray(settings.initial.x, dtype=float)
        y0 = float(sensor()(x0[0], noise[0] if k_samples else 0.0, p))
        xc0 = controller_functions(settings.controller.law)["controller_initial_state"](y0, p)
        X0 = np.r_[x0, np.asarray(xc0).ravel()]
    else:
        X0 = np.asarray(lib.model.initial_state_function(p)).ravel()
    return q, X0, noise


def _reason(code: int, index: int, value: float, base: Settings, names: Sequence[str]) -> str:
    from .simulation import _past  # simulate's way of printing a value past its limit

    sim = base.simulation
    if code > 100 * _INITIAL:
        return "the initial state is already out of range: " + _reason(code - 100 * _INITIAL, index, value, base, names)
    texts = {
        _NONFINITE: lambda: f"state {names[index]} became non-finite",
        _ZETA: lambda: (
            f"the Nussbaum argument |zeta| = {_past(value, sim.zeta_limit)} passed "
            f"simulation.zeta_limit = {sim.zeta_limit:g} "
            f"(exp(zeta^2) = {math.exp(min(value**2, 700)):.3g})"
        ),
        _VOLTAGE: lambda: (
            f"the commanded voltage |v_cmd| = {_past(value, sim.voltage_limit)} V passed "
            f"simulation.voltage_limit = {sim.voltage_limit:g} V"
        ),
        _CURRENT: lambda: (
            f"the current |x5| = {_past(value, sim.current_limit)} A passed "
            f"simulation.current_limit = {sim.current_limit:g} A"
        ),
        _STATE: lambda: (
            f"|{names[index]}| = {_past(value, sim.state_limit)} passed simulation.state_limit = {sim.state_limit:g}"
        ),
        _SIGNAL: lambda: "signal y - y_r or v became non-finite",
        _STEP: lambda: f"the {_METHOD_NAME[method_ran(base)]} step fell to {value:.3g} s",
        _BUDGET: lambda: f"simulation.max_steps = {sim.max_steps:g} steps were used up",
        _RHS: lambda: "the right-hand side failed",
    }
    return texts.get(code, lambda: f"reason {code}")()


_METHOD_NAME = {"dp54": "Dormand-Prince", "dop853": "Dormand-Prince", "adams": "Adams", "rk4": "RK4"}


def method_ran(settings: Settings) -> str:
    """The integrator a study of ``settings`` runs on the C fast path, as summary.json names it.

    Parameters
    ----------
    settings : Settings
        The study's settings.

    Returns
    -------
    str
        ``montecarlo.c_method`` for the continuous loop; ``"rk4"`` for the sampled loop, which
        marches the plant's RK4 substeps one sample period at a time whatever ``c_method`` is.
    """
    return "rk4" if settings.controller.sample_period > 0 else settings.montecarlo.c_method


def grid_times(settings: Settings) -> np.ndarray:
    """The output grid the C fast path takes its metrics on: ``simulate``'s.

    Parameters
    ----------
    settings : Settings
        The run's settings (``simulation.t_final``, ``dt_out``, ``controller.sample_period``).

    Returns
    -------
    numpy.ndarray
        The grid times [s]: the sampled loop's every dt_out / Ts-th sample time, the
        continuous loop's k dt_out with t_final last.
    """
    sim, ts = settings.simulation, settings.controller.sample_period
    if ts > 0:
        k_total, every = int(round(sim.t_final / ts)), max(1, int(round(sim.dt_out / ts)))
        return np.arange(0, k_total + 1, every) * ts
    from .simulation import output_intervals

    t = np.arange(output_intervals(sim.t_final, sim.dt_out) + 1) * sim.dt_out
    t[-1] = sim.t_final
    return t


def effort_from_output(settings: Settings, o: np.ndarray) -> dict[str, Any]:
    """The effort columns of samples.csv (``montecarlo.EFFORT``) from a run's C output.

    The C gives v's numbers on its grid (max |v| and the total variation of v over
    t >= SETTLE_S, max |v| before it); u*'s yardsticks and the ratios are those of
    :func:`~flexarm_sym.simulation.summary.effort_against_reference`, with u* of the
    run's own arm (:func:`~flexarm_sym.simulation.summary.reference_voltage`) on the grid
    times the run reached.

    Parameters
    ----------
    settings : Settings
        The run's settings (a Monte Carlo sample's: its drawn arm).
    o : numpy.ndarray
        Its :data:`N_OUT` slots.

    Returns
    -------
    dict
        The effort columns.
    """
    from .montecarlo.samples import effort_metrics

    def value(slot: int) -> float | None:
        return None if math.isnan(o[slot]) else float(o[slot])

    t = grid_times(settings)[: int(o[N_GRID])]
    late = t >= SETTLE_S
    steady = None
    if np.count_nonzero(late) >= 2:  # summary.steady_effort's window: two grid times at least
        mv, tv = value(MAX_V_LATE), value(TV_V_LATE)
        steady = {"max_abs_v": mv, "total_variation_v": tv} | effort_against_reference(
            mv, tv, reference_voltage(settings, t[late])
        )
    return effort_metrics(steady, value(MAX_V_EARLY))


def row_from_output(
    base: Settings,
    index: int,
    drawn: dict[str, float],
    o: np.ndarray,
    names: Sequence[str],
    sample_settings: Settings | None = None,
) -> dict[str, Any]:
    """A sample's row of samples.csv (montecarlo.COLUMNS) from its slots of the C output.

    Parameters
    ----------
    base : Settings
        The study's base settings (targets, limits).
    index : int
        The sample.
    drawn : dict
        What was drawn (``montecarlo.Sample.drawn``).
    o : numpy.ndarray
        Its :data:`N_OUT` slots.
    names : sequence of str
        The state names (for the messages).
    sample_settings : Settings, optional
        The sample's settings (``montecarlo.Sample.settings``: its drawn arm, whose u* the
        effort ratios take, :func:`effort_from_output`); default the sample ``index`` of
        ``base`` drawn again.

    Returns
    -------
    dict
        The row.
    """
    from .montecarlo import METRICS, draw

    mc = base.montecarlo
    status = _STATUS[int(o[STATUS])]
    row: dict[str, Any] = {"index": index} | drawn | {"status": status}
    if status == "error":
        row |= {
            "tracks": False,
            "message": f"TimeoutError: the sample ran {o[REASON_VALUE]:.3g} s, past montecarlo.timeout_per_sample",
        }
        return row | {k: None for k in METRICS}
    reason = _reason(int(o[REASON]), int(o[REASON_INDEX]), float(o[REASON_VALUE]), base, names)
    if status == "ok":
        row["message"] = f"reached t = {base.simulation.t_final:g} s"
    elif status == "diverged":
        row["message"] = f"diverged at t = {o[T_STOP]:.6g} s: {reason}"
    else:
        row["message"] = f"integrator failed at t = {o[T_STOP]:.6g} s: {reason}"

    def value(slot: int) -> float | None:
        return None if math.isnan(o[slot]) else float(o[slot])

    row |= {
        "t_end": float(o[T_END]),
        "rms_error": value(RMS),
        "max_abs_error": value(MAX_E),
        "max_abs_v": value(MAX_V),
        "max_abs_x5": value(MAX_X5),
        "zeta_final": value(ZETA_FINAL),
    }
    row |= effort_from_output(draw(base, index).settings if sample_settings is None else sample_settings, o)
    row["tracks"] = bool(
        status == "ok"
        and row["rms_error"] is not None
        and row["rms_error"] <= mc.rms_target
        and row["max_abs_error"] <= mc.max_target
    )
    return row


def run_batch(base: Settings, indices: Sequence[int], threads: int, lib: StudyLibrary) -> np.ndarray:
    """The C output of the samples ``indices``, on ``threads`` threads (the GIL released).

    Parameters
    ----------
    base : Settings
        The study's base settings.
    indices : sequence of int
        The samples.
    threads : int
        Threads.
    lib : StudyLibrary
        :func:`library` of ``base``.

    Returns
    -------
    numpy.ndarray
        Shape (len(indices), :data:`N_OUT`): each sample's slots.
    """
    return _run(base, indices, threads, lib)[1]


def run_settings(samples: Sequence[Settings], threads: int, lib: StudyLibrary) -> np.ndarray:
    """The C output of one run of each of ``samples`` (each differing from the library's settings
    only in :data:`FREE`), on ``threads`` threads: what the bench's throughput times.

    Parameters
    ----------
    samples : sequence of Settings
        The runs; the first gives the horizon, tolerances and limits.
    threads : int
        Threads.
    lib : StudyLibrary
        :func:`library` of settings with the same folded entries.

    Returns
    -------
    numpy.ndarray
        Shape (len(samples), :data:`N_OUT`).
    """
    k = _config(samples[0], lib).k_samples
    inputs = [(s, *_settings_inputs(s, lib, k, "a sample")) for s in samples]
    return _call(samples[0], inputs, threads, lib)


def _run(base: Settings, indices: Sequence[int], threads: int, lib: StudyLibrary):
    cfg = _config(base, lib)
    inputs = [_inputs(base, lib, i, cfg.k_samples) for i in indices]
    return [s for s, _, _, _ in inputs], _call(base, inputs, threads, lib)


def _call(base: Settings, inputs: list, threads: int, lib: StudyLibrary) -> np.ndarray:
    cfg = _config(base, lib)
    n = len(inputs)
    Q = np.ascontiguousarray([q for _, q, _, _ in inputs], dtype=float).reshape(n, len(lib.free))
    X0 = np.ascontiguousarray([x for _, _, x, _ in inputs], dtype=float).reshape(n, N_STATES)
    noise = (
        np.ascontiguousarray([z for _, _, _, z in inputs], dtype=float).reshape(n, cfg.k_samples)
        if lib.sampled
        else None
    )
    out = np.zeros((n, N_OUT))
    rc = lib.cdll.flexarm_mc_run(
        ctypes.byref(cfg),
        n,
        Q.ctypes.data,
        X0.ctypes.data,
        None if noise is None else noise.ctypes.data,
        int(threads),
        out.ctypes.data,
    )
    if rc:
        raise MemoryError("flexarm_mc_run could not start its threads or allocate their memory")
    return out


def sample_rows(
    base: Settings, indices: Sequence[int], threads: int
) -> Iterator[tuple[dict[str, Any], float, float]] | None:
    """The rows of samples ``indices`` on the C fast path, batch by batch; None if it cannot run.

    When it cannot (:func:`unsupported`, no compiler), says why in one line on stderr and
    returns None: the caller runs the Python path.

    Parameters
    ----------
    base : Settings
        The study's base settings.
    indices : sequence of int
        The samples to run.
    threads : int
        Threads in this process.

    Returns
    -------
    iterator of (row, wall_s, cpu_s) or None
        Each sample's row, its wall time and its thread's CPU time in C [s].
    """
    why = unsupported(base)
    if why is not None:
        print(f"flexarm: {why}: montecarlo runs on the Python path instead", file=sys.stderr)
        return None
    lib = library(base, method=base.montecarlo.c_method)
    if lib is None:
        print("flexarm: montecarlo runs on the Python path instead", file=sys.stderr)
        return None
    return _rows(base, list(indices), threads, lib)


DASK_CHUNK = 8  # samples per Dask task of the C fast path (~0.1 s of the designed loop's)


class WorkerCannotBuild(RuntimeError):
    """A Dask worker could not build the C fast path's library (:func:`chunk_rows`)."""


def chunk_rows(base: Settings, indices: Sequence[int], threads: int = 1) -> list[tuple[dict[str, Any], float, float]]:
    """The rows of samples ``indices`` on the C fast path in this process: a Dask task's work.

    A Dask worker builds (or loads from its disk cache) the study's library on its first task
    and keeps it for the next; the samples run on ``threads`` threads with the GIL released.

    Parameters
    ----------
    base : Settings
        The study's base settings (``montecarlo.c_method`` picks the integrator).
    indices : sequence of int
        The samples.
    threads : int
        Threads in this process.

    Returns
    -------
    list of (row, wall_s, cpu_s)
        As :func:`sample_rows` yields them, in the order of ``indices``.

    Raises
    ------
    WorkerCannotBuild
        If this process cannot run the C fast path (no C compiler, or compiling failed).
    """
    lib = library(base, method=base.montecarlo.c_method)
    if lib is None:
        import socket

        raise WorkerCannotBuild(
            f"the C fast path could not be built on the Dask worker on {socket.gethostname()} (no C compiler, "
            "or compiling failed: see its log); give that worker a C compiler, or use --backend python"
        )
    return list(_rows(base, list(indices), threads, lib))


def _rows(base: Settings, indices: list[int], threads: int, lib: StudyLibrary):
    from .. import interrupt

    step = max(1, BATCH_PER_THREAD * threads)
    names = lib.model.state_names
    for start in range(0, len(indices), step):
        part = indices[start : start + step]
        samples, out = _run(base, part, threads, lib)
        for sample, o in zip(samples, out):
            row = row_from_output(base, sample.index, sample.drawn, o, names, sample.settings)
            yield row, float(o[WALL_S]), float(o[CPU_S])
        interrupt.check()


def trajectory(
    settings: Settings,
    lib: StudyLibrary,
    rtol: float | None = None,
    atol: float | None = None,
    X0: np.ndarray | None = None,
    metrics: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """One continuous run of ``settings`` itself (its p, its x(0)) on the C fast path, with y on the grid.

    Parameters
    ----------
    settings : Settings
        The run's settings: p must differ from the library's only in :data:`FREE`.
    lib : StudyLibrary
        :func:`library` of settings with the same folded entries (a continuous loop).
    rtol, atol : float, optional
        The tolerances of ``lib.method`` (default ``simulation.rtol``, ``atol``).
    X0 : numpy.ndarray, optional
        The closed-loop state at t = 0 (default the model's, Lemma 2).
    metrics : bool
        True: the Monte Carlo's run, the signals, the limits and the metrics at every grid time
        too. False: y on the grid alone, the task of the bench's other contenders; the limits on
        the states are checked at the grid times and v_cmd's at the steps' ends only (an
        excursion of |v_cmd| between two step ends is then not seen), and the metrics' slots of
        ``out`` mean nothing.

    Returns
    -------
    y : numpy.ndarray
        x1 on simulate's output grid (NaN past a stop).
    out : numpy.ndarray
        The run's :data:`N_OUT` slots (status, evaluations, ...).

    Raises
    ------
    MemoryError
        If the C could not allocate its work arrays.
    """
    cfg = _config(settings, lib, rtol, atol)
    p = parameter_vector(settings)
    q = np.ascontiguousarray(p[list(lib.free)])
    X0 = np.ascontiguousarray(np.asarray(lib.model.initial_state_function(p) if X0 is None else X0, float).ravel())
    from .simulation import output_intervals

    y = np.full(output_intervals(settings.simulation.t_final, settings.simulation.dt_out) + 1, np.nan)
    out = np.zeros(N_OUT)
    if lib.cdll.flexarm_mc_trajectory(
        ctypes.byref(cfg), q.ctypes.data, X0.ctypes.data, y.ctypes.data, int(metrics), out.ctypes.data
    ):
        raise MemoryError("flexarm_mc_trajectory could not allocate its memory")
    return y, out


def rhs_ns(settings: Settings, lib: StudyLibrary, X: np.ndarray, n_calls: int) -> float:
    """ns per call of the folded right-hand side ``flexarm_mc_rhs``, timed inside one C loop.

    Parameters
    ----------
    settings : Settings
        Whose q (:data:`FREE` entries of p) the calls take.
    lib : StudyLibrary
        A continuous loop's library.
    X : numpy.ndarray
        States to call it on, shape (n, 54), cycled.
    n_calls : int
        Calls.

    Returns
    -------
    float
        ns per call.

    Raises
    ------
    RuntimeError
        If the right-hand side failed.
    """
    cfg = _config(settings, lib)
    q = np.ascontiguousarray(parameter_vector(settings)[list(lib.free)])
    Xc = np.ascontiguousarray(X, dtype=float)
    ns = lib.cdll.flexarm_mc_time_rhs(ctypes.byref(cfg), q.ctypes.data, Xc.ctypes.data, len(Xc), int(n_calls))
    if ns < 0:
        raise RuntimeError("flexarm_mc_rhs failed while being timed")
    return float(ns)


def scenario_metrics(settings: Settings, sections: Sequence[str] = TUNED_SECTIONS) -> dict[str, Any] | None:
    """One run of ``settings`` on the C fast path and what ``tune`` scores it by; None if it cannot run.

    The library leaves the design's entries of p free (``sections``), so one serves every
    trial of a tune study with the same law and sampling.

    Parameters
    ----------
    settings : Settings
        The scenario's settings.
    sections : sequence of str
        Sections of p left free besides :data:`FREE`.

    Returns
    -------
    dict or None
        ``status`` (as ``simulate``'s), ``t_late`` (the grid times at or after SETTLE_S, for
        an ``ok`` run), ``rms_error`` and ``max_abs_error`` of e there, ``max_abs_v_late``;
        None when the C fast path does not serve these settings (:func:`unsupported`, no
        compiler, or they change an entry of p the library folded).
    """
    if unsupported(settings) is not None:
        return None
    lib = library(settings, sections, method=settings.montecarlo.c_method)
    if lib is None:
        return None
    try:
        o = run_settings([settings], 1, lib)[0]
    except RuntimeError:  # an entry of p this library folded differs: not this library's setting
        return None
    t = grid_times(settings)

    def value(slot: int) -> float | None:
        return None if math.isnan(o[slot]) else float(o[slot])

    return {
        "status": _STATUS[int(o[STATUS])],
        "t_late": t[t >= SETTLE_S],
        "rms_error": value(RMS),
        "max_abs_error": value(MAX_E),
        "max_abs_v_late": value(MAX_V_LATE),
    }


def verify_against(settings: Settings, t: np.ndarray, y: np.ndarray, X0: np.ndarray) -> dict[str, Any] | None:
    """``simulate --verify``'s second check: the same run on the C fast path, y compared on the grid.

    Parameters
    ----------
    settings : Settings
        The run's settings (its ``simulation.t_final`` the run's horizon).
    t, y : numpy.ndarray
        The run's output grid and y = x1 on it (``simulate``'s, cvodes: the reference path).
    X0 : numpy.ndarray
        The run's state at t = 0.

    Returns
    -------
    dict or None
        ``max_abs_dy`` [rad], ``compared_until`` [s], the C run's ``status`` and
        ``evaluations``; None where the C fast path does not serve the settings (the sampled
        loop, :func:`unsupported`, no compiler).
    """
    if settings.controller.sample_period > 0 or unsupported(settings) is not None:
        return None
    lib = library(settings, method=settings.montecarlo.c_method)
    if lib is None:
        return None
    try:
        yc, o = trajectory(settings, lib, X0=X0)
    except (RuntimeError, MemoryError):
        return None
    n = min(len(y), len(yc), int(np.argmin(np.isfinite(yc))) if not np.isfinite(yc).all() else len(yc))
    return {
        "max_abs_dy": float(np.max(np.abs(y[:n] - yc[:n]))) if n else None,
        "compared_until": float(t[n - 1]) if n else None,
        "status": _STATUS[int(o[STATUS])],
        "evaluations": int(o[N_RHS]),
        "method": lib.method,
    }
