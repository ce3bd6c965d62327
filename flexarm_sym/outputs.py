"""Writing results: every file atomically (a temporary file beside it, then ``os.replace``).

A crash, a Ctrl-C or a second writer never leaves half a file; a reader sees the old
file or the new one (pip's ``adjacent_tmp_file`` habit).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import io
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SettingsError


@dataclasses.dataclass(frozen=True)
class Record:
    """The common form of the package's results: a frozen dataclass with typed fields.

    :meth:`to_dict` gives the fields as the JSON the CLI prints and the files hold (the
    keys are the field names, in order); ``record["name"]`` reads a field like a dict's
    item, so code written against the dicts the results once were keeps working.
    """

    def to_dict(self) -> dict[str, Any]:
        """The fields by name, in order (values as they are: :func:`to_json` writes arrays as lists).

        Returns
        -------
        dict
            ``{field name: value}``.
        """
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __getitem__(self, key: str) -> Any:
        if key not in {f.name for f in dataclasses.fields(self)}:
            raise KeyError(key)
        return getattr(self, key)


def _path_error(option: str, path: Path, exc: OSError) -> SettingsError:
    """A one-line SettingsError for an OSError on a path the user named."""
    if exc.errno == errno.ENAMETOOLONG:
        return SettingsError(
            f"{option} {str(path)!r}: a name in it is longer than the file system allows "
            f"({os.pathconf('/', 'PC_NAME_MAX') if hasattr(os, 'pathconf') else 255} bytes): shorten it"
        )
    return SettingsError(f"{option} {str(path)!r}: cannot use it ({exc.strerror or exc})")


def prepare_folder(out: str | Path, option: str = "--out", files: tuple[str, ...] = ()) -> Path:
    """Create ``out`` (and its parents) or raise a one-line SettingsError saying why not.

    Parameters
    ----------
    out : str or Path
        The folder.
    option : str
        The command-line option that named it, for the message.
    files : tuple of str
        The names of the files the command will write into it: each that exists as
        something other than a file (a folder named ``summary.json``) is refused now, before
        any work, so that a set of outputs is never left half-written.

    Returns
    -------
    Path
        The folder, existing and writable.

    Raises
    ------
    SettingsError
        If the name is empty, names a file, is too long, or the folder cannot be created or
        written, or one of ``files`` is in the way.
    """
    if str(out).strip() == "":
        raise SettingsError(f"{option} {str(out)!r}: give a folder name (e.g. {option} out/run)")
    path = Path(out)
    try:
        if path.exists() and not path.is_dir():
            raise SettingsError(f"{option} {str(path)!r} is a file: give a folder")
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise _path_error(option, path, exc) from None
        raise SettingsError(f"{option} {str(path)!r}: cannot create the folder ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK):
        raise SettingsError(f"{option} {str(path)!r}: the folder is not writable")
    for name in files:
        target = path / name
        if target.exists() and not target.is_file():
            raise SettingsError(
                f"{option} {str(path)!r}: {str(target)!r} is a folder (or another non-file) where flexarm writes "
                f"the file {name}: remove it, or choose another {option}"
            )
    return path


def prepare_file(out: str | Path, option: str = "--out") -> Path:
    """Check that the file ``out`` can be written (its folder created if need be), before any work.

    Parameters
    ----------
    out : str or Path
        The file.
    option : str
        The command-line option that named it, for the message.

    Returns
    -------
    Path
        The file's path; its folder exists and is writable.

    Raises
    ------
    SettingsError
        If the name is empty or names a folder, or its folder cannot be created or written.
    """
    if str(out).strip() == "":
        raise SettingsError(f"{option} {str(out)!r}: give a file name (e.g. {option} out/cost.json)")
    path = Path(out)
    try:
        is_dir = path.is_dir()
    except OSError as exc:
        raise _path_error(option, path, exc) from None
    if is_dir:
        raise SettingsError(f"{option} {str(path)!r} is a folder: give a file name (e.g. {path / 'cost.json'})")
    prepare_folder(path.parent if str(path.parent) else ".", option=f"{option} {str(path)!r}: its folder")
    return path


LOCK_NAME = ".flexarm.lock"


@contextlib.contextmanager
def folder_lock(folder: str | Path, wait: bool = True, option: str = "--out") -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` while a command writes its set of files.

    Two runs writing one folder at once leave one run's complete set, never a mix
    (``fcntl.flock`` on ``folder/.flexarm.lock``, which holds the holder's pid). The lock
    goes with the process: a killed holder leaves no stale lock.

    Parameters
    ----------
    folder : str or Path
        An existing folder.
    wait : bool
        Wait for another holder to finish (``simulate``: the later run's set wins), or, with
        False, refuse at once (a study or a tuning run, which must not interleave).
    option : str
        The command-line option that named the folder, for the message.

    Yields
    ------
    None
        While the lock is held.

    Raises
    ------
    SettingsError
        If ``wait`` is False and another process holds the lock, or the lock file cannot be
        opened (a folder of that name is in the way).
    """
    lock = Path(folder) / LOCK_NAME
    try:
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
    except OSError as exc:
        raise SettingsError(
            f"{option} {str(folder)!r}: cannot open its lock file {str(lock)!r} ({exc.strerror or exc}): "
            f"remove what is in the way, or choose another {option}"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise SettingsError(
                f"{option} {str(folder)!r}: another flexarm run (pid {holder}) is writing into this folder; "
                f"wait for it to end, or choose another {option}"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def claim_folder(
    out: str | Path,
    record: str,
    files: tuple[str, ...],
    resume: bool = False,
    overwrite: bool = False,
    option: str = "--out",
    what: str = "run",
) -> Iterator[Path]:
    """Hold the folder ``out`` for one long job (a Monte Carlo study, a tuning run) from start to end.

    The API a command that writes a set of files over minutes uses:

    - the folder is created (:func:`prepare_folder`, which refuses a folder in the place of
      one of ``files``) and locked without waiting (:func:`folder_lock`): a second writer
      gets a one-line SettingsError, never a mix of two jobs;
    - a folder that already holds a job's files (``record`` or any of ``files``) is refused
      unless ``resume`` (the caller then checks that ``record`` is its own job's) or
      ``overwrite`` (the old job's files are removed first, so that nothing of it is left
      beside the new one).

    Parameters
    ----------
    out : str or Path
        The folder.
    record : str
        The file that identifies the job a folder holds (``study.json``).
    files : tuple of str
        The names (or glob patterns, ``hist_*.png``) of every file the job writes, ``record``
        among them or not.
    resume : bool
        The job continues the one in the folder.
    overwrite : bool
        Replace the job in the folder.
    option : str
        The command-line option that named the folder, for the messages.
    what : str
        What a job is called in the messages (``study``).

    Yields
    ------
    Path
        The folder, locked until the block ends.

    Raises
    ------
    SettingsError
        For ``resume`` with ``overwrite``, a folder held by another process, or one that
        holds another job's files without ``resume`` or ``overwrite``.
    """
    if resume and overwrite:
        raise SettingsError(
            f"--resume with --overwrite: --resume continues the {what} in {option}, --overwrite replaces it; drop one"
        )
    names = (record, *files)
    path = prepare_folder(out, option, files=tuple(n for n in names if "*" not in n) + (LOCK_NAME,))
    with folder_lock(path, wait=False, option=option):
        held = sorted({p for n in names for p in path.glob(n) if p.is_file()}, key=lambda p: (p.name != record, p.name))
        if held and not resume:
            if not overwrite:
                raise SettingsError(
                    f"{option} {str(path)!r} holds another {what} ({', '.join(p.name for p in held[:3])}"
                    f"{', ...' if len(held) > 3 else ''}): continue it with --resume, replace it with --overwrite, "
                    f"or choose another {option}"
                )
            for p in held:
                p.unlink()
        yield path


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_MODE = _file_mode()  # what open() would give a new file (mkstemp's are 0600)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, then ``os.replace``).

    Parameters
    ----------
    path : str or Path
        The file.
    data : bytes
        Its new content.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, _MODE)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        Its new content.

    Returns
    -------
    Path
        ``path``.
    """
    return write_bytes(path, text.encode())


def _json_default(o: Any) -> Any:
    if isinstance(o, Record):
        return o.to_dict()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def to_json(data: Any) -> str:
    """``data`` as indented JSON: numpy scalars and arrays as numbers and lists, records by :meth:`Record.to_dict`.

    Parameters
    ----------
    data : object
        Dicts, lists, numbers, strings, numpy values and :class:`Record` s, nested.

    Returns
    -------
    str
        The JSON text (anything else is written as its ``str``).
    """
    return json.dumps(data, indent=2, default=_json_default)


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON (:func:`to_json`) to ``path`` atomically, with a final newline.

    Parameters
    ----------
    path : str or Path
        The file.
    data : object
        What :func:`to_json` takes.

    Returns
    -------
    Path
        ``path``.
    """
    return write_text(path, to_json(data) + "\n")


def write_npz(path: str | Path, **arrays: Any) -> Path:
    """Write numpy arrays to an ``.npz`` file atomically.

    Parameters
    ----------
    path : str or Path
        The file.
    **arrays : array_like
        The arrays by name.

    Returns
    -------
    Path
        ``path``.
    """
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_bytes(path, buf.getvalue())
