"""The generated C library (``generated/flexarm.c``) from Python, through ctypes on numpy buffers.

:func:`build` compiles ``flexarm.c`` as it is (with the pinned flags of
:data:`flexarm_sym.codegen.codegen.CFLAGS` at ``-O3``, the level the issue measured) together
with the timing harness ``time_calls.c`` into a shared library cached like
:mod:`flexarm_sym.simulation.compiled` (by the hash of both sources, the flags and the compiler).
:class:`CFunction` calls one exported function with numpy arrays and no CasADi in the
loop; :func:`rollout` runs the RK4 rollout for a whole horizon; :func:`time_calls`
measures a function's cost per call inside C.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import CodegenError
from ..outputs import write_text
from ..simulation import compiled
from .codegen import CFLAGS, ROLLOUT_STEPS, compile_error

HARNESS = Path(__file__).with_name("time_calls.c")
BENCH_CFLAGS = [f if f != "-O2" else "-O3" for f in CFLAGS]

_double_p = ctypes.POINTER(ctypes.c_double)
_int = ctypes.c_longlong


def source_dir(src: str | Path | None = None) -> Path:
    """The folder with flexarm.c.

    Parameters
    ----------
    src : str or Path, optional
        A folder to use; else the repository's ``generated/``, else a fresh generation
        (byte-identical to it for this CasADi version) in the cache.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    CodegenError
        If ``src`` holds no flexarm.c.
    """
    if src is not None:
        path = Path(src)
        if not (path / "flexarm.c").exists():
            raise CodegenError(f"--src {str(path)!r}: no flexarm.c there (run `flexarm codegen --out {path}`)")
        return path
    shipped = Path(__file__).resolve().parents[2] / "generated"
    if (shipped / "flexarm.c").exists():
        return shipped
    import casadi as ca

    from .codegen import generate

    version = ca.__version__  # type: ignore[attr-defined]  # not in casadi's stubs
    fresh = _cache() / f"generated-casadi-{version}"
    if not (fresh / "flexarm.c").exists():
        generate(fresh)
    return fresh


def build(src: str | Path | None = None, cflags: list[str] | None = None) -> Path:
    """``libflexarm-<hash>.so`` built from ``src/flexarm.c`` and the timing harness (cached).

    Parameters
    ----------
    src : str or Path, optional
        As for :func:`source_dir`.
    cflags : list of str, optional
        Flags instead of the benchmark's.

    Returns
    -------
    Path
        The shared library (in the cache; rebuilt only when the code, flags or compiler change).

    Raises
    ------
    CodegenError
        If there is no C compiler or the compilation fails.
    """
    compiler = compiled.find_compiler()
    if compiler is None:
        raise CodegenError("no C compiler ($CC, gcc or cc) on PATH: install gcc (e.g. apt-get install gcc)")
    folder = source_dir(src)
    flags = list(cflags or BENCH_CFLAGS)
    code = (folder / "flexarm.c").read_bytes()
    key = hashlib.sha256(
        b"\n".join(
            [
                code,
                (folder / "flexarm.h").read_bytes(),
                HARNESS.read_bytes(),
                " ".join(flags).encode(),
                compiled._compiler_identity(compiler).encode(),
            ]
        )
    )
    lib = _cache() / f"libflexarm-{key.hexdigest()[:24]}.so"
    with compiled._locked(lib.parent / "compile.lock"):
        if compiled.verified(lib):  # never a library this cache did not build (compiled.py)
            return lib
        compiled._remove(lib)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            shutil.copy(folder / "flexarm.h", tmp)
            out = Path(tmp) / lib.name
            cmd = [
                *compiler.split(),
                *flags,
                "-fPIC",
                "-shared",
                str(folder / "flexarm.c"),
                str(HARNESS),
                "-I",
                tmp,
                "-o",
                str(out),
                "-lm",
            ]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise compile_error(cmd, proc.stderr)
            if not compiled.elf_complete(out):
                raise CodegenError(f"{cmd[0]} exited 0 but wrote no whole library ({out.name}); check $CC")
            digest = compiled.file_sha256(out)
            out.replace(lib)
        write_text(lib.with_name(lib.name + ".sha256"), digest + "\n")
    return lib


def _cache() -> Path:
    """The compiled-function cache folder (:func:`flexarm_sym.simulation.compiled.cache_dir`), or a CodegenError."""
    try:
        return compiled.cache_dir()
    except compiled.CacheError as exc:
        raise CodegenError(str(exc)) from None


def _sizes(so, name: str) -> tuple[int, int, int, int]:
    sz = [_int() for _ in range(4)]
    getattr(so, f"{name}_work")(*[ctypes.byref(v) for v in sz])
    a, b, c, d = (int(v.value) for v in sz)
    return a, b, c, d


class CFunction:
    """One generated function, called with numpy arrays (``casadi_real`` = double).

    ``f(*inputs)`` writes into fresh arrays of the output sizes (column-major, as CasADi)
    and returns them; work arrays are allocated once per instance (the generated code is
    reentrant: one instance per thread).

    Parameters
    ----------
    lib : Path
        A shared library of the generated code.
    name : str
        The function's C name (``flexarm_rollout``, ...).
    """

    def __init__(self, lib: Path, name: str):
        self.so = ctypes.CDLL(str(lib))
        self.name = name
        self.fn = getattr(self.so, name)
        self.fn.restype = ctypes.c_int
        n_arg, n_res, n_iw, n_w = _sizes(self.so, name)
        self.n_in, self.n_out = int(getattr(self.so, f"{name}_n_in")()), int(getattr(self.so, f"{name}_n_out")())
        self.numel_in = [self._numel(getattr(self.so, f"{name}_sparsity_in"), i) for i in range(self.n_in)]
        self.numel_out = [self._numel(getattr(self.so, f"{name}_sparsity_out"), i) for i in range(self.n_out)]
        self.arg = (_double_p * max(n_arg, self.n_in))()
        self.res = (_double_p * max(n_res, self.n_out))()
        self.iw = (_int * max(n_iw, 1))()
        self.w = (ctypes.c_double * max(n_w, 1))()
        self._keep: list[np.ndarray] = []

    @staticmethod
    def _numel(sparsity, i: int) -> int:
        sparsity.restype = ctypes.POINTER(_int)
        sp = sparsity(i)
        rows, cols = sp[0], sp[1]
        return int(rows * cols)

    def bind(self, *inputs: ArrayLike) -> list[np.ndarray]:
        """Point the argument slots at ``inputs`` and the result slots at fresh arrays.

        Parameters
        ----------
        *inputs : array_like
            One array per input, each with that input's number of entries.

        Returns
        -------
        list of numpy.ndarray
            The output arrays the next call writes.

        Raises
        ------
        ValueError
            If an input has the wrong number of entries.
        """
        keep = []
        for i, a in enumerate(inputs):
            arr = np.ascontiguousarray(a, dtype=float).reshape(-1)
            if arr.size != self.numel_in[i]:
                raise ValueError(f"{self.name}: input {i} has {arr.size} entries, expected {self.numel_in[i]}")
            self.arg[i] = arr.ctypes.data_as(_double_p)
            keep.append(arr)
        outs = [np.empty(n) for n in self.numel_out]
        for j, out in enumerate(outs):
            self.res[j] = out.ctypes.data_as(_double_p)
        self._keep = keep + outs
        return outs

    def __call__(self, *inputs: ArrayLike) -> list[np.ndarray]:
        """Call the function on ``inputs``.

        Parameters
        ----------
        *inputs : array_like
            As for :meth:`bind`.

        Returns
        -------
        list of numpy.ndarray
            The outputs.

        Raises
        ------
        ValueError
            If an input has the wrong number of entries.
        RuntimeError
            If the generated function returns an error.
        """
        outs = self.bind(*inputs)
        if self.fn(self.arg, self.res, self.iw, self.w, 0) != 0:
            raise RuntimeError(f"{self.name} returned an error")
        return outs


def rollout(
    lib: Path, X0: np.ndarray, p: np.ndarray, dt: float, n_steps: int, stride: int = 1, fn: CFunction | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``flexarm_rollout`` from X0 at t = 0 over n_steps RK4 steps of dt.

    The library runs ROLLOUT_STEPS steps per call; only the rows needed are kept.

    Parameters
    ----------
    lib : Path
        The library (:func:`build`).
    X0 : numpy.ndarray
        The initial state (54).
    p : numpy.ndarray
        The parameter vector.
    dt : float
        The RK4 step [s].
    n_steps : int
        Steps in all.
    stride : int
        Keep y every ``stride`` steps.
    fn : CFunction, optional
        A bound ``flexarm_rollout`` to reuse.

    Returns
    -------
    y : numpy.ndarray
        y at t = 0, stride dt, 2 stride dt, ...
    X : numpy.ndarray
        The final state.
    """
    f = fn or CFunction(lib, "flexarm_rollout")
    t0, X = np.zeros(1), np.asarray(X0, dtype=float).copy()
    dts = np.array([dt])
    ys = [X[0]]
    done = 0
    block: np.ndarray = np.empty(0)
    while done < n_steps:
        block = f(t0, X, p, dts)[0].reshape(ROLLOUT_STEPS, -1)  # column-major 54 x 1000 = (1000, 54)
        take = min(ROLLOUT_STEPS, n_steps - done)
        # steps done + 1 .. done + take; keep those that are multiples of stride
        first = (-(done + 1)) % stride
        ys.extend(block[first:take:stride, 0])
        X = block[take - 1].copy()
        done += take
        t0 = np.array([done * dt])
        if not np.isfinite(X).all():
            break
    return np.asarray(ys), X


def time_calls(
    lib: Path,
    name: str,
    inputs: list,
    vary: int | None = None,
    samples: np.ndarray | None = None,
    n_calls: int = 100_000,
) -> float:
    """Nanoseconds per call of ``name`` on ``inputs``, measured in C over n_calls calls.

    Parameters
    ----------
    lib : Path
        The library (:func:`build`, with the harness ``time_calls.c``).
    name : str
        The generated function.
    inputs : list of array_like
        Its inputs.
    vary : int, optional
        The index of an input that cycles through the rows of ``samples`` (n, size), e.g.
        the states of a trajectory, so that every branch is taken as in a run.
    samples : numpy.ndarray, optional
        The rows for ``vary``.
    n_calls : int
        Calls timed.

    Returns
    -------
    float
        ns per call.
    """
    f = CFunction(lib, name)
    f.bind(*inputs)
    harness = f.so.flexarm_time_calls
    harness.restype = ctypes.c_double
    harness.argtypes = [
        ctypes.c_void_p,
        ctypes.POINTER(_double_p),
        ctypes.POINTER(_double_p),
        ctypes.POINTER(_int),
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_int,
        _double_p,
        _int,
        _int,
        _int,
    ]
    rows = np.ascontiguousarray(samples if samples is not None else np.zeros((1, 1)), dtype=float)
    fn_ptr = ctypes.cast(f.fn, ctypes.c_void_p)
    return float(
        harness(
            fn_ptr,
            f.arg,
            f.res,
            f.iw,
            f.w,
            -1 if vary is None else int(vary),
            rows.ctypes.data_as(_double_p),
            rows.shape[1],
            rows.shape[0],
            int(n_calls),
        )
    )
