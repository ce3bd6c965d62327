"""Compiling the generated C and the hand-written programs beside it, and running the SIL.

The generated libraries (``flexarm.c``, ``flexarm_f.c``) are compiled once per flag set
into position-independent objects, from which both the shared libraries that
``casadi.external`` loads and the hand-written executables are linked; independent
compilations run side by side on the machine's cores.
"""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import CodegenError
from .codegen import BUILDS, CFLAGS, compile_error, require_compiler

API_SOURCES = {"double": "flexarm_controller.c", "float": "flexarm_f_controller.c"}
SIL_SOURCE = "flexarm_sil.c"
SIL_EXIT = {0: "ok", 3: "failed", 4: "targets missed"}


def _run_all(commands: list[list[str]]) -> None:
    """Run compiler commands, as many at once as there are cores; raise on the first failure."""
    jobs = max(1, os.cpu_count() or 1)
    pending: list[list[str]] = list(commands)
    running: list[tuple[list[str], subprocess.Popen]] = []
    while pending or running:
        while pending and len(running) < jobs:
            cmd = pending.pop(0)
            running.append((cmd, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
        cmd, proc = running.pop(0)
        _, err = proc.communicate()
        if proc.returncode != 0:
            for _, other in running:
                other.kill()
                other.wait()
            raise compile_error(cmd, err)


def compile_objects(
    src: Path,
    build: Path,
    sources: list[str],
    cflags: list[str] | None = None,
    compiler: str = "gcc",
    extra: Sequence[str] = (),
) -> list[Path]:
    """Compile each of ``sources`` (in ``src``) to ``build/<stem>.o`` with -fPIC.

    Parameters
    ----------
    src, build : Path
        Source folder and output folder (created if missing).
    sources : list of str
        C file names in ``src``.
    cflags : list of str, optional
        Instead of :data:`flexarm_sym.codegen.codegen.CFLAGS`.
    compiler : str
    extra : sequence of str
        Flags added after ``cflags`` (e.g. sanitizers).

    Returns
    -------
    list of Path
        The objects, in the order of ``sources``.

    Raises
    ------
    CodegenError
        If the compiler is missing, a source is missing, or a compilation fails.
    """
    require_compiler(compiler)
    build.mkdir(parents=True, exist_ok=True)
    commands, objects = [], []
    for name in sources:
        if not (src / name).exists():
            raise CodegenError(f"{src / name} not found")
        obj = build / (Path(name).stem + ".o")
        commands.append(
            [compiler, *(cflags or CFLAGS), *extra, "-fPIC", "-I", str(src), "-c", str(src / name), "-o", str(obj)]
        )
        objects.append(obj)
    _run_all(commands)
    return objects


def link(
    objects: list[Path], out: Path, shared: bool = False, compiler: str = "gcc", extra: Sequence[str] = ()
) -> Path:
    """Link objects (with libm) into an executable or a shared library.

    Parameters
    ----------
    objects : list of Path
    out : Path
        The file to write.
    shared : bool
        A shared library instead of an executable.
    compiler : str
    extra : sequence of str
        Flags before the objects (e.g. sanitizers, ``-Wl,--wrap=...``).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    CodegenError
        If the link fails.
    """
    cmd = [compiler, *(["-shared"] if shared else []), *extra, *map(str, objects), "-lm", "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise compile_error(cmd, proc.stderr)
    return out


def libraries(src: Path, build: Path, reals: Sequence[str] = ("double", "float")) -> dict[str, Path]:
    """Compile the generated builds ``reals`` that are present in ``src``, side by side.

    Parameters
    ----------
    src, build : Path
    reals : sequence of str
        Keys of :data:`flexarm_sym.codegen.codegen.BUILDS`.

    Returns
    -------
    dict
        The object of each build found, keyed by real.

    Raises
    ------
    CodegenError
        If a compilation fails.
    """
    present = [r for r in reals if (src / BUILDS[r].source).exists()]
    objs = compile_objects(src, build, [BUILDS[r].source for r in present])
    return dict(zip(present, objs))


def sil_executable(src: Path, build: Path, generated: dict[str, Path]) -> Path:
    """``flexarm_sil`` linked from the generated objects and the plain API.

    Parameters
    ----------
    src, build : Path
    generated : dict
        From :func:`libraries`; without a float build the program is compiled without the
        float controller (``-DFLEXARM_SIL_NO_FLOAT``).

    Returns
    -------
    Path
        The executable.

    Raises
    ------
    CodegenError
        If a source is missing or a compilation fails.
    """
    with_float = "float" in generated
    sources = [SIL_SOURCE, API_SOURCES["double"]] + ([API_SOURCES["float"]] if with_float else [])
    objs = compile_objects(src, build, sources, extra=() if with_float else ("-DFLEXARM_SIL_NO_FLOAT",))
    return link([*objs, *generated.values()], build / "flexarm_sil")


def write_params(path: Path, p: ArrayLike) -> Path:
    """Write p one number a line (``repr``, exact), as the C programs read it.

    Parameters
    ----------
    path : Path
        The file.
    p : array_like
        The parameter vector.

    Returns
    -------
    Path
        ``path``.
    """
    path.write_text("".join(f"{float(v)!r}\n" for v in np.asarray(p, float)))
    return path


def write_noise(path: Path, noise: ArrayLike) -> Path:
    """Write the sensor noise of each sample one number a line (``repr``, exact), as the SIL reads it.

    Parameters
    ----------
    path : Path
        The file.
    noise : array_like
        One value per sample [rad] (:func:`flexarm_sym.simulation.sampled.measurement_noise`).

    Returns
    -------
    Path
        ``path``.
    """
    path.write_text("".join(f"{float(v)!r}\n" for v in np.asarray(noise, float).ravel()))
    return path


def run_sil(
    exe: Path,
    params: Path,
    t_final: float,
    Ts: float,
    *,
    plant_dt: float | None = None,
    noise_file: Path | None = None,
    resolution: float | None = None,
    real: str = "double",
    float_inputs: bool = False,
    trace: Path | None = None,
    timeout: float = 600,
) -> dict:
    """Run ``flexarm_sil`` once and return its JSON summary (plus ``exit_status``).

    Parameters
    ----------
    exe, params : Path
        The SIL executable and a p file (its ``sensor.*`` entries are the sensor's).
    t_final, Ts : float
        Horizon and sample period [s].
    plant_dt : float, optional
        Largest plant substep (the program's default if None; the Python side's is
        ``simulation.fixed_step``).
    noise_file : Path, optional
        The noise of each sample (:func:`write_noise`); None: no noise.
    resolution : float, optional
        Replaces p's ``sensor.resolution`` [rad/count] (0: exact y).
    real : {"double", "float"}
        Which build of the controller.
    float_inputs : bool
        The double controller with its inputs rounded to float.
    trace : Path, optional
        Where to write the per-sample CSV.
    timeout : float
        Seconds before the run is abandoned.

    Returns
    -------
    dict
        The program's summary (``rms_error_after_5s``, ``max_abs_error_after_5s``,
        ``targets_met``, ``substeps``, ...) and ``exit_status``.

    Raises
    ------
    CodegenError
        If the program rejects its arguments or prints no summary.
    """
    cmd = [str(exe), str(params), repr(float(t_final)), repr(float(Ts))]
    if plant_dt is not None:
        cmd += ["--plant-dt", repr(float(plant_dt))]
    if noise_file is not None:
        cmd += ["--noise-file", str(noise_file)]
    if resolution is not None:
        cmd += ["--resolution", repr(float(resolution))]
    if real == "float":
        cmd.append("--float")
    if float_inputs:
        cmd.append("--float-inputs")
    if trace is not None:
        cmd += ["--trace", str(trace)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode not in SIL_EXIT or not proc.stdout.strip():
        raise CodegenError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr.strip()[:300]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["exit_status"] = proc.returncode
    return out


def read_trace(path: Path) -> dict[str, np.ndarray]:
    """The SIL's per-sample CSV (``--trace``) as arrays keyed by column.

    Parameters
    ----------
    path : Path
        The trace file.

    Returns
    -------
    dict of str to numpy.ndarray
        t, y, y_meas, y_r, v, zeta.
    """
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.atleast_1d(data[name]) for name in data.dtype.names or ()}
