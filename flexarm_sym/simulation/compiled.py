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

The cache never loads what it did not build. Each library's SHA-256 is recorded when it is
built (``<library>.sha256``, written atomically beside it, after the compiler's output was
checked to be a whole ELF file), and the library is hashed again and compared before
every ``dlopen``: a truncated, junk or foreign file is said in one line, deleted and
rebuilt, never loaded. The folder is created 0700; one that another user owns or that
group or others can write (where anyone could plant a matching pair) is refused, as ssh
and pip refuse such folders, and the Functions run in the VM.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import stat
import struct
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


class CacheError(OSError):
    """The cache folder cannot be used safely (said in one line; the VM is used instead)."""


def cache_dir(create: bool = True) -> Path:
    """Where compiled libraries are kept, created 0700 and checked to be the user's alone.

    Parameters
    ----------
    create : bool
        Create the folder (mode 0700) when it does not exist.

    Returns
    -------
    Path
        ``$FLEXARM_CACHE_DIR``, else ``$XDG_CACHE_HOME/flexarm_sym``, else ``~/.cache/flexarm_sym``.

    Raises
    ------
    CacheError
        If none of these gives an absolute folder (an empty ``HOME``, which would put the
        cache under the filesystem's root), or the folder is not owned by the user, or group
        or others can write to it, or it cannot be created.
    """
    if os.environ.get("FLEXARM_CACHE_DIR"):
        folder = Path(os.environ["FLEXARM_CACHE_DIR"])
    elif os.environ.get("XDG_CACHE_HOME"):
        folder = Path(os.environ["XDG_CACHE_HOME"]) / "flexarm_sym"
    else:
        home = os.environ.get("HOME", "")
        if not home or not os.path.isabs(home) or home == os.sep:
            raise CacheError(
                f"no folder for the compiled-function cache: HOME is {home!r} and neither FLEXARM_CACHE_DIR nor "
                "XDG_CACHE_HOME is set (set FLEXARM_CACHE_DIR to a folder of yours)"
            )
        folder = Path(home) / ".cache" / "flexarm_sym"
    if create and not folder.exists():
        try:
            folder.parent.mkdir(parents=True, exist_ok=True)
            folder.mkdir(mode=0o700, exist_ok=True)
        except OSError as exc:
            raise CacheError(f"cannot create the cache folder {str(folder)!r} ({exc.strerror or exc})") from None
    if folder.exists():
        st = folder.stat()
        if not stat.S_ISDIR(st.st_mode):
            raise CacheError(f"the cache folder {str(folder)!r} is not a folder (set FLEXARM_CACHE_DIR to a folder)")
        if hasattr(os, "geteuid") and st.st_uid != os.geteuid():
            raise CacheError(
                f"the cache folder {str(folder)!r} belongs to another user (uid {st.st_uid}): its libraries "
                "would run as you; set FLEXARM_CACHE_DIR to a folder of yours"
            )
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise CacheError(
                f"the cache folder {str(folder)!r} is writable by other users (mode {stat.S_IMODE(st.st_mode):04o}): "
                f"its libraries would run as you; chmod 700 it, or set FLEXARM_CACHE_DIR to a folder of yours"
            )
    return folder


def _sidecar(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    str
        Hex digest.
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verified(lib: Path) -> bool | None:
    """Whether ``lib`` is byte for byte the library this cache built under its name.

    Parameters
    ----------
    lib : Path
        A cached library.

    Returns
    -------
    bool or None
        True when it matches its recorded SHA-256; None when neither it nor a record
        exists; False otherwise (damaged, replaced, or a library without a record).
    """
    record = _sidecar(lib)
    if not lib.exists() and not record.exists():
        return None
    try:
        return lib.is_file() and record.read_text().strip() == file_sha256(lib)
    except OSError:
        return False


def elf_complete(path: Path) -> bool:
    """Whether ``path`` is a whole ELF file: every segment and the section table inside it.

    A compiler that exits 0 after writing part of a library (a full disk, a killed linker)
    leaves a file that ``dlopen`` maps and then faults on (SIGBUS); the table of section
    headers comes last in the file, so a truncated one fails this check.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    bool
        True for a structurally whole ELF file.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(64)
            if len(head) < 52 or head[:4] != b"\x7fELF" or head[4] not in (1, 2) or head[5] not in (1, 2):
                return False
            end = "<" if head[5] == 1 else ">"
            if head[4] == 2:
                if len(head) < 64:
                    return False
                phoff, shoff = struct.unpack(end + "QQ", head[32:48])
                phentsize, phnum, shentsize, shnum = struct.unpack(end + "HHHH", head[54:62])
            else:
                phoff, shoff = struct.unpack(end + "II", head[28:36])
                phentsize, phnum, shentsize, shnum = struct.unpack(end + "HHHH", head[42:50])
            if shoff + shnum * shentsize > size or phoff + phnum * phentsize > size:
                return False
            for i in range(phnum):
                fh.seek(phoff + i * phentsize)
                ph = fh.read(phentsize)
                if head[4] == 2:
                    offset, filesz = struct.unpack(end + "Q", ph[8:16])[0], struct.unpack(end + "Q", ph[32:40])[0]
                else:
                    offset, filesz = struct.unpack(end + "I", ph[4:8])[0], struct.unpack(end + "I", ph[16:20])[0]
                if offset + filesz > size:
                    return False
    except (OSError, struct.error):
        return False
    return True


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
        if not out.is_file():
            raise RuntimeError(f"{cmd[0]} exited 0 but wrote no library (expected {out.name}); check $CC")
        if not elf_complete(out):
            raise RuntimeError(
                f"{cmd[0]} exited 0 but wrote an incomplete library ({out.stat().st_size} bytes, not a whole "
                "ELF file); check $CC and the free space in the cache folder"
            )
        digest = file_sha256(out)
        os.replace(out, lib)  # atomic: a reader sees no library or a whole one
    from ..outputs import write_text

    write_text(_sidecar(lib), digest + "\n")  # atomic too; until it exists the library is not loaded


def _remove(lib: Path) -> None:
    for path in (lib, _sidecar(lib)):
        with contextlib.suppress(FileNotFoundError):
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()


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
    try:
        folder = cache_dir()
    except CacheError as exc:
        note_fallback(str(exc))
        return None
    code = source(name, functions)
    version = ca.__version__  # type: ignore[attr-defined]  # not in casadi's stubs
    key = hashlib.sha256("\n".join([code, _compiler_identity(compiler), " ".join(CFLAGS), version]).encode())
    lib = folder / f"{name}-{key.hexdigest()[:24]}.so"
    if str(lib) in _loaded:
        return _loaded[str(lib)]
    try:
        # under the lock: a library another process is building is not judged between its
        # rename and its record
        with _locked(folder / "compile.lock"):
            state = verified(lib)
            if state is not True:
                if state is False and _sidecar(lib).exists():
                    print(
                        f"flexarm: the cached library {lib} does not match its recorded SHA-256 (damaged or "
                        "replaced): deleted, rebuilding it",
                        file=sys.stderr,
                    )
                _remove(lib)
                _build(code, lib, compiler)
        out = [ca.external(n, str(lib)) for n in (load or [fn.name() for fn in functions])]
    except (OSError, RuntimeError) as exc:
        note_fallback(f"compiling {name} failed: {exc}")
        return None
    _loaded[str(lib)] = out
    return out
