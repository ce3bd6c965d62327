"""``flexarm codegen --specialize``: the deployable controller for one setting, with p folded in.

The generic build takes p at run time (every setting, one code). A deployed controller has
one setting: its numbers are substituted into the same Functions the generic build exports
(:func:`flexarm_sym.model.sampled.controller_step` and the controller's start,
``controller_functions()["controller_initial_state"]``) before generation, SX folds the
constant arithmetic, and CasADi's ``cse`` shares what is left. The structure follows the
setting: states whose next value is their own and that no output reads (the sign
identifier's 12 with ``controller.direction`` not ``"identified"``) are dropped, found from
the folded expressions themselves (not from a list), so the step takes only the states it
uses. The files:

* ``flexarm_spec.c`` / ``.h``: ``flexarm_spec_controller_step(t, y, y_r, y_r_dot, xc[n], dt)
  -> (v, xc_next)``, ``flexarm_spec_controller_initial_state(y0) -> xc0`` and
  ``flexarm_spec_rhs(t, X[54]) -> dX``, the closed loop with p folded, which the C fast path
  (``flexarm_dp54.h``: an adaptive Dormand-Prince 5(4) rollout) integrates;
* ``flexarm_spec_constants.h``: n, the generic index of each kept state, the settings' SHA-256;
* ``manifest_spec.json``: the same, with the files' SHA-256.

The plain API for it is ``flexarm_spec_controller.h`` (hand-written): init(Ts, y0) and step,
sizes known at compile time, so no argument checks against the generated sparsity.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._version import __version__
from ..model.closed_loop import N_STATES, build_functions, controller_functions
from ..model.parameters import parameter_vector
from ..model.sampled import controller_step
from .codegen import CASADI_INT, N_CONTROLLER, controller_state_names

SPEC_PREFIX = "flexarm_spec"
SPEC_SOURCE = f"{SPEC_PREFIX}.c"
SPEC_HEADER = f"{SPEC_PREFIX}.h"
SPEC_CONSTANTS = f"{SPEC_PREFIX}_constants.h"
SPEC_MANIFEST = "manifest_spec.json"
SPEC_OPTIONS: dict[str, Any] = {"with_header": True, "casadi_real": "double", "casadi_int": CASADI_INT}


def _kept_states(p: np.ndarray) -> list[int]:
    """The controller states the folded step needs: all but those that stay as they are and that
    no output reads (structurally, after substituting p)."""
    t, y, yr, yrd, dt = (ca.SX.sym(n) for n in ("t", "y", "y_r", "y_r_dot", "dt"))
    xc = ca.SX.sym("xc", N_CONTROLLER)
    v, xn = controller_step()(t, y, yr, yrd, xc, ca.DM(p), dt)
    dropped = []
    for i in range(N_CONTROLLER):
        if not ca.is_equal(xn[i], xc[i], 0):
            continue
        others = ca.vertcat(v, *[xn[j] for j in range(N_CONTROLLER) if j != i])
        if not ca.depends_on(others, xc[i]):
            dropped.append(i)
    # a dropped state may only have been read by another dropped one: repeat until none is read
    changed = True
    while changed:
        changed = False
        keep = [j for j in range(N_CONTROLLER) if j not in dropped]
        outs = ca.vertcat(v, *[xn[j] for j in keep])
        for i in list(dropped):
            if ca.depends_on(outs, xc[i]):
                dropped.remove(i)
                changed = True
    return [j for j in range(N_CONTROLLER) if j not in dropped]


@cache
def _specialized_cached(p_bytes: bytes) -> tuple[tuple[ca.Function, ...], tuple[int, ...]]:
    p = np.frombuffer(p_bytes, dtype=float)
    kept = _kept_states(p)
    t, y, yr, yrd, dt, y0 = (ca.SX.sym(n) for n in ("t", "y", "y_r", "y_r_dot", "dt", "y0"))
    xr = ca.SX.sym("xc", len(kept))
    full = [ca.SX(0)] * N_CONTROLLER
    for k, j in enumerate(kept):
        full[j] = xr[k]
    v, xn = controller_step()(t, y, yr, yrd, ca.vertcat(*full), ca.DM(p), dt)
    out = ca.cse(ca.vertcat(v, *[xn[j] for j in kept]))
    step = ca.Function(
        f"{SPEC_PREFIX}_controller_step",
        [t, y, yr, yrd, xr, dt],
        [out[0], out[1:]],
        ["t", "y", "y_r", "y_r_dot", "xc", "dt"],
        ["v", "xc_next"],
    )
    xc0 = controller_functions()["controller_initial_state"](y0, ca.DM(p))
    init = ca.Function(
        f"{SPEC_PREFIX}_controller_initial_state",
        [y0],
        [ca.cse(ca.vertcat(*[xc0[j] for j in kept]))],
        ["y0"],
        ["xc0"],
    )
    # the closed loop with p folded: the right-hand side of the C fast path (flexarm_dp54.h)
    X = ca.SX.sym("X", N_STATES)
    rhs = ca.Function(
        f"{SPEC_PREFIX}_rhs",
        [t, X],
        [ca.cse(build_functions(False)["closed_loop"](t, X, ca.DM(p)))],
        ["t", "X"],
        ["dX"],
    )
    return (step, init, rhs), tuple(kept)


def specialized_functions(settings: Any) -> tuple[list[ca.Function], list[int]]:
    """The specialised controller step and start for ``settings``, and the states they keep.

    Parameters
    ----------
    settings : Settings
        The setting whose p is folded in.

    Returns
    -------
    (list of casadi.Function, list of int)
        ``flexarm_spec_controller_step``, ``flexarm_spec_controller_initial_state``,
        ``flexarm_spec_rhs`` (t, X[54]) -> dX (the closed loop, for the C fast path), and the
        index (in the generic controller state, 0..48) of each state the controller keeps.
    """
    p = np.ascontiguousarray(parameter_vector(settings), dtype=float)
    fns, kept = _specialized_cached(p.tobytes())
    return list(fns), list(kept)


def _constants(settings: Any, kept: list[int]) -> str:
    from ..settings import settings_hash

    names = controller_state_names()
    lines = [
        "/* Generated by `flexarm codegen --specialize` (do not edit): the specialised controller's sizes.",
        " * Its state is the generic controller's (flexarm_constants.h) without the states this setting",
        " * never changes nor reads; FLEXARM_SPEC_KEPT maps each to its index in the generic xc. */",
        "#ifndef FLEXARM_SPEC_CONSTANTS_H",
        "#define FLEXARM_SPEC_CONSTANTS_H",
        "",
        f"#define FLEXARM_SPEC_N_XC {len(kept)}",
        "#define FLEXARM_SPEC_KEPT {" + ", ".join(map(str, kept)) + "}",
        f'#define FLEXARM_SPEC_SETTINGS_SHA256 "{settings_hash(settings)}"',
        "/* kept states: " + ", ".join(names[j] for j in kept) + " */",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def generate_specialized(out: Path, settings: Any, name: str | None = None) -> list[Path]:
    """Write the specialised build for ``settings`` into ``out`` (beside the generic one).

    Parameters
    ----------
    out : Path
        The folder (written by :func:`flexarm_sym.codegen.codegen.generate`).
    settings : Settings
        The setting whose p is folded in.
    name : str, optional
        Its name (the manifest records it).

    Returns
    -------
    list of Path
        The files written.
    """
    from ..settings import settings_hash

    fns, kept = specialized_functions(settings)
    cg = ca.CodeGenerator(SPEC_SOURCE, SPEC_OPTIONS)
    for fn in fns:
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        for f in (SPEC_SOURCE, SPEC_HEADER):
            shutil.copyfile(Path(tmp) / f, out / f)
    (out / SPEC_CONSTANTS).write_text(_constants(settings, kept))
    manifest = {
        "flexarm_sym_version": __version__,
        "casadi_version": ca.__version__,  # type: ignore[attr-defined]  # not in casadi's stubs
        "name": name or "custom",
        "settings_sha256": settings_hash(settings),
        "options": SPEC_OPTIONS,
        "functions": [
            {
                "name": fn.name(),
                "inputs": [[fn.name_in(i), fn.nnz_in(i)] for i in range(fn.n_in())],
                "outputs": [[fn.name_out(i), fn.nnz_out(i)] for i in range(fn.n_out())],
                "instructions": int(fn.n_instructions()),
            }
            for fn in fns
        ],
        "kept_states": kept,
        "kept_state_names": [controller_state_names()[j] for j in kept],
        "dropped_state_names": [n for j, n in enumerate(controller_state_names()) if j not in kept],
    }
    manifest["sha256"] = {
        f: hashlib.sha256((out / f).read_bytes()).hexdigest() for f in (SPEC_SOURCE, SPEC_HEADER, SPEC_CONSTANTS)
    }
    (out / SPEC_MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    return [out / f for f in (SPEC_SOURCE, SPEC_HEADER, SPEC_CONSTANTS, SPEC_MANIFEST)]
