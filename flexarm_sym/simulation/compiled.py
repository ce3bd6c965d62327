"""CasADi Functions compiled with the system's C compiler, cached on disk by the hash of their code.

:func:`compile_functions` writes CasADi's C code for a list of Functions into one source,
hashes it (with the compiler, its flags and the CasADi version), and loads
``<cache>/<name>-<hash>.so`` with :func:`casadi.external`, compiling it first only when no
such library exists. The C code is a canonical print of the expression graph, so its hash
is the expression's: a second run, in this process or any later one, compiles nothing.

A Function's derivatives come along when they are compiled into the same library under
CasADi's names (``jac_<name>`` for :meth:`casadi.Function.jacobian`): ``casadi.external``
finds them there, which is what an integrator's Newton iteration needs.

The cache folder is ``$FLEXARM_CACHE_DIR``, else ``$XDG_CACHE_HOME/flexarm_sym``, else
``~/.cache/flexarm_sym``. The compiler is ``$CC``, else ``gcc``, else ``cc``. Without one
(or when it fails) :func:`compile_functions` returns None after saying so in one line on
stderr, once per process, and the caller evaluates the Functions in CasADi's virtual
machine instead: slower, never different in kind.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca

# -O2: what validate-c pins for the shipped C. -ffp-contract=off: no fused multiply-add,
# so the compiled arithmetic is the VM's operation for operation (results equal to ~1e-16).
CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
OPTIONS: dict[str, Any] = {"casadi_real": "double", "casadi_int": "long long int", "with_header": False}

_noted: list[str] = []
_loaded: dict[str, list[ca.Function]] = {}


def cache_dir() -> Path:
    """Where compiled libraries are kept (created on first use).

    Returns
    -------
    Path
        ``$FLEXARM_CACHE_DIR``, else ``$XDG_CACHE_HOME/flexarm_sym``, else ``~/.cache/flexarm_sym``.
    """
    if os.environ.get("FLEXARM_CACHE_DIR"):
        return Path(os.environ["FLEXARM_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "flexarm_sym"


_CC_NOTED = "FLEXARM_CC_NOTED"  # the $CC already said to be missing, for the worker processes


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC``, ``gcc`` or ``cc``, whichever is found first on PATH.

    Returns
    -------
    str or None
        The command, or None if there is none.
    """
    cc = os.environ.get("CC")
    if cc and cc.split() and not shutil.which(cc.split()[0]) and os.environ.get(_CC_NOTED) != cc:
        # said once: the environment carries it to worker processes, which would each say it again
        os.environ[_CC_NOTED] = cc
        print(
            f"flexarm: CC={cc!r} is not on PATH: using gcc or cc instead (unset CC, or point it at a compiler)",
            file=sys.stderr,
        )
    for name in (cc, "gcc", "cc"):
        if name and name.split() and shutil.which(name.split()[0]):
            return name
    return None


@cache
def _compiler_identity(compiler: str) -> str:
    """The compiler's path and version line: part of the hash, so an upgrade recompiles."""
    path = shutil.which(compiler.split()[0]) or compiler
    try:
        out = subprocess.run([*compiler.split(), "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    return f"{path} {out.splitlines()[0] if out else ''}"


def note_fallback(reason: str) -> None:
    """Say once per process, in one line on stderr, that compiled evaluation falls back to the VM.

    Parameters
    ----------
    reason : str
        Why (no compiler, a failed compilation).
    """
    if _noted:
        return
    _noted.append(reason)
    print(f"flexarm: {reason}: evaluating in the CasADi VM instead (slower, same results)", file=sys.stderr)


def source(name: str, functions: list[ca.Function]) -> str:
    """CasADi's C code for ``functions``, as one translation unit.

    Parameters
    ----------
    name : str
        The file stem CasADi's code generator is given.
    functions : list of casadi.Function
        The Functions to generate.

    Returns
    -------
    str
        The C source.
    """
    cg = ca.CodeGenerator(f"{name}.c", OPTIONS)
    for fn in functions:
        cg.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + os.sep)
        return (Path(tmp) / f"{name}.c").read_text()


@contextlib.contextmanager
def _locked(path: Path):
    """An exclusive lock on ``path`` (two processes that miss the cache compile once, not twice)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: compile without the lock; the rename below stays atomic
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _build(code: str, lib: Path, compiler: str) -> None:
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src, out = Path(tmp) / (lib.stem + ".c"), Path(tmp) / lib.name
        src.write_text(code)
        cmd = [*compiler.split(), *CFLAGS, str(src), "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["no message"])[0]
            raise RuntimeError(f"{' '.join(cmd[:1])} failed ({first})")
        os.replace(out, lib)  # atomic: a reader sees no library or a whole one


def compile_functions(
    name: str, functions: list[ca.Function], load: list[str] | None = None
) -> list[ca.Function] | None:
    """Compiled versions of ``functions`` (all in one library), or None without a compiler.

    Parameters
    ----------
    name : str
        Stem of the library's file name (the hash is appended).
    functions : list of casadi.Function
        Compiled into one library; a Function's ``jacobian()`` among them serves as its
        derivative (CasADi's ``jac_<name>`` convention).
    load : list of str, optional
        The names to load (default: every Function given).

    Returns
    -------
    list of casadi.Function or None
        ``casadi.external`` Functions in the order of ``load``; None after
        :func:`note_fallback` when no compiler is found or compiling fails.
    """
    compiler = find_compiler()
    if compiler is None:
        note_fallback("no C compiler found ($CC, gcc or cc) for simulation.rhs = 'compiled'")
        return None
    code = source(name, functions)
    version = ca.__version__  # type: ignore[attr-defined]  # not in casadi's stubs
    key = hashlib.sha256("\n".join([code, _compiler_identity(compiler), " ".join(CFLAGS), version]).encode())
    lib = cache_dir() / f"{name}-{key.hexdigest()[:24]}.so"
    if str(lib) in _loaded:
        return _loaded[str(lib)]
    try:
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            with _locked(lib.parent / "compile.lock"):
                if not lib.exists():
                    _build(code, lib, compiler)
        out = [ca.external(n, str(lib)) for n in (load or [fn.name() for fn in functions])]
    except (OSError, RuntimeError) as exc:
        note_fallback(f"compiling {name} failed: {exc}")
        return None
    _loaded[str(lib)] = out
    return out
