"""Size and cost of the deployed controller: .text bytes, worst-case stack, ns per step.

For each optimisation level of :data:`OPT_LEVELS` the double build and the plain API are
compiled with the pinned flags plus ``-ffunction-sections -fstack-usage
-fcallgraph-info=su``. GCC's call graph (``.ci``) gives, for each entry point of the API,
the functions it can reach; their sizes (``nm -S``) add up to its .text, and the largest
sum of frame sizes along a call path is its worst-case stack (calls into libm and libc,
e.g. exp and cos, are outside the count). ``cost_flexarm`` then times the step on this
machine beside the closed-loop right-hand side.
"""

from __future__ import annotations

import json
import platform
import re
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import CodegenError
from ..model.parameters import parameter_vector
from ..settings import preset
from . import c_build
from .codegen import BUILDS, CFLAGS, require_compiler

OPT_LEVELS = ("-Os", "-O2")
ENTRY_POINTS = ("flexarm_ctrl_step", "flexarm_ctrl_init")
# the specialised build (`flexarm codegen --specialize`), measured beside the generic one when present
SPEC_SOURCE, SPEC_API, SPEC_COST = "flexarm_spec.c", "flexarm_spec_controller.c", "cost_spec.c"
SPEC_ENTRY_POINTS = ("flexarm_spec_ctrl_step", "flexarm_spec_ctrl_init")
TIMING_SAMPLES = 20000  # controller steps timed (5 s of the designed run at 2.5e-4 s)
TIMING_PRESET = "designed"
COST_SOURCE = "cost_flexarm.c"
_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"\n]*\\n[^"\\]*\\n(\d+) bytes \((\w+)\)"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def _symbol(title: str) -> str:
    """nm's name of a call-graph node: GCC titles a static function "file.c:name", and with
    -fPIC calls a global one of the same file through "file.c:name.localalias"."""
    return title.rsplit(":", 1)[-1].removesuffix(".localalias")


def call_graph(ci_files: list[Path]) -> tuple[dict[str, tuple[int, str]], dict[str, set[str]]]:
    """Read GCC's call graphs (``-fcallgraph-info=su``).

    Parameters
    ----------
    ci_files : list of Path

    Returns
    -------
    (dict, dict)
        The frame of every function defined there (bytes, GCC's qualifier: static, dynamic,
        bounded) and the callees of each, keyed by nm's symbol name.
    """
    frames: dict[str, tuple[int, str]] = {}
    calls: dict[str, set[str]] = {}
    for path in ci_files:
        text = path.read_text()
        for name, size, kind in _NODE.findall(text):
            frames[_symbol(name)] = (int(size), kind)
        for src, dst in _EDGE.findall(text):
            calls.setdefault(_symbol(src), set()).add(_symbol(dst))
    return frames, calls


def symbol_sizes(objects: list[Path]) -> dict[str, int]:
    """Sizes of the text symbols (T, t) defined in ``objects``, from ``nm -S``.

    Parameters
    ----------
    objects : list of Path

    Returns
    -------
    dict
        Bytes per symbol name.
    """
    sizes: dict[str, int] = {}
    for obj in objects:
        out = subprocess.run(["nm", "-S", str(obj)], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) == 4 and parts[2] in ("T", "t"):
                sizes[parts[3]] = sizes.get(parts[3], 0) + int(parts[1], 16)
    return sizes


def footprint(
    root: str, frames: dict[str, tuple[int, str]], calls: dict[str, set[str]], sizes: dict[str, int]
) -> dict[str, Any]:
    """.text bytes of everything ``root`` reaches and its worst-case stack.

    Parameters
    ----------
    root : str
        A function name.
    frames, calls : dict
        From :func:`call_graph`.
    sizes : dict
        From :func:`symbol_sizes`.

    Returns
    -------
    dict
        ``text_bytes``, ``stack_bytes``, ``functions`` (reached, defined here), ``external``
        (reached, not defined here: libm/libc) and ``bounded`` (every frame static).

    Raises
    ------
    CodegenError
        If the call graph has a cycle or an indirect call (then the stack has no static bound).
    """
    reached, external, kinds = set(), set(), set()
    memo: dict[str, int] = {}

    def worst(name: str, path: tuple) -> int:
        if name in path:
            raise CodegenError(f"recursion through {name}: no static stack bound")
        if name == "__indirect_call":
            raise CodegenError(f"{path[-1]} calls through a pointer: no static stack bound")
        if name not in frames:
            external.add(name)
            return 0
        if name not in memo:
            reached.add(name)
            size, kind = frames[name]
            kinds.add(kind)
            memo[name] = size + max((worst(c, path + (name,)) for c in calls.get(name, ())), default=0)
        return memo[name]

    stack = worst(root, ())
    return {
        "text_bytes": sum(sizes.get(n, 0) for n in reached),
        "stack_bytes": stack,
        "functions": sorted(reached),
        "external": sorted(external),
        "bounded": kinds <= {"static"},
    }


def _timing_params(src: Path) -> tuple[str, Any]:
    """The setting timed: the folder's own (its settings_<name>.toml), else TIMING_PRESET."""
    from .codegen import folder_settings

    settings, name = folder_settings(src)
    return (name or "custom", settings) if settings is not None else (TIMING_PRESET, preset(TIMING_PRESET))


def measure(src: Path, build: Path, opt: str, samples: int = TIMING_SAMPLES) -> dict:
    """Footprint of the API's entry points and ns per call at one optimisation level.

    Parameters
    ----------
    src : Path
        The folder with flexarm.c and the hand-written C.
    build : Path
        A scratch folder.
    opt : str
        ``-Os``, ``-O2``, ...
    samples : int
        Controller steps timed.

    Returns
    -------
    dict
        Per entry point :func:`footprint`'s result, and ``timing`` (median ns per call).

    Raises
    ------
    CodegenError
        If a compilation or the timing run fails.
    """
    require_compiler("gcc")
    out = build / opt.lstrip("-")
    out.mkdir(parents=True, exist_ok=True)
    flags = [opt if f == "-O2" else f for f in CFLAGS] + ["-ffunction-sections", "-fstack-usage", "-fcallgraph-info=su"]
    sources = [BUILDS["double"].source, c_build.API_SOURCES["double"], COST_SOURCE]
    # -fcallgraph-info writes <object stem>.ci beside the object
    objects = c_build.compile_objects(src, out, sources, cflags=flags)
    frames, calls = call_graph([o.with_suffix(".ci") for o in objects[:2]])
    sizes = symbol_sizes(objects[:2])
    result: dict[str, Any] = {root: footprint(root, frames, calls, sizes) for root in ENTRY_POINTS}
    exe = c_build.link(objects, out / "cost_flexarm")
    _, settings = _timing_params(src)
    params = c_build.write_params(out / "params.txt", parameter_vector(settings))
    proc = subprocess.run([str(exe), str(params), str(samples)], capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise CodegenError(f"{exe} exited {proc.returncode}: {proc.stderr.strip()[:300]}")
    result["timing"] = json.loads(proc.stdout)
    if (src / SPEC_SOURCE).exists():
        spec = c_build.compile_objects(src, out, [SPEC_SOURCE, SPEC_API, SPEC_COST], cflags=flags)
        frames, calls = call_graph([o.with_suffix(".ci") for o in spec[:2]])
        sizes = symbol_sizes(spec[:2])
        result["specialized"] = {root: footprint(root, frames, calls, sizes) for root in SPEC_ENTRY_POINTS}
        exe = c_build.link([*spec, *objects[:2]], out / "cost_spec")
        proc = subprocess.run([str(exe), str(params), str(samples)], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            raise CodegenError(f"{exe} exited {proc.returncode}: {proc.stderr.strip()[:300]}")
        result["specialized"]["timing"] = json.loads(proc.stdout)
        result["specialized"]["rollout"] = _spec_rollout(src, out, flags, settings)
    return result


def _spec_rollout(src: Path, out: Path, flags: list[str], settings: Any) -> dict[str, Any]:
    """The C fast path's cost: one rollout of the setting's t_final by the adaptive Dormand-Prince
    5(4) of flexarm_dp54.h at validate-c's tolerances (median of 5 runs, this machine)."""
    from ..model.model import build_model
    from .validate_c import DP_ATOL, DP_RTOL

    files = [SPEC_SOURCE, "flexarm_dp54.c", "flexarm_dop853.c", "flexarm_adams.c", "spec_rollout.c"]
    objs = c_build.compile_objects(src, out / "dp54", files, cflags=flags)
    exe = c_build.link(objs, out / "dp54" / "spec_rollout")
    x0 = c_build.write_params(out / "dp54" / "X0.txt", build_model(settings).initial_state)
    t_final = settings.simulation.t_final
    cmd = [str(exe), str(x0), repr(float(t_final)), "1e-3", repr(DP_RTOL), repr(DP_ATOL), "5"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise CodegenError(f"{exe} exited {proc.returncode}: {proc.stderr.strip()[:300]}")
    stats = json.loads(proc.stderr.strip().splitlines()[-1])
    return stats | {
        "t_final": t_final,
        "rtol": DP_RTOL,
        "atol": DP_ATOL,
        "ns_per_rhs": 1e9 * stats["s_per_run"] / stats["n_rhs"],
    }


def _machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    return {"machine": platform.machine(), "cpu": cpu, "gcc": gcc}


def cost(src: Path, build: Path, opts: Sequence[str] = OPT_LEVELS) -> dict[str, Any]:
    """:func:`measure` at every level of ``opts``, with the machine and compiler.

    Parameters
    ----------
    src, build : Path
    opts : sequence of str

    Returns
    -------
    dict
        ``machine`` and, per level, the footprints and timings.
    """
    return {
        "preset": _timing_params(src)[0],
        **_machine(),
        "entry_points": list(ENTRY_POINTS),
        "levels": {opt: measure(src, build, opt) for opt in opts},
    }
