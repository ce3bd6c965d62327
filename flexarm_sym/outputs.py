"""Writing results: every file atomically (a temporary file beside it, then ``os.replace``).

A crash, a Ctrl-C or a second writer never leaves half a file; a reader sees the old
file or the new one (pip's ``adjacent_tmp_file`` habit).
"""

from __future__ import annotations

import contextlib
import dataclasses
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


def prepare_folder(out: str | Path, option: str = "--out") -> Path:
    """Create ``out`` (and its parents) or raise a one-line SettingsError saying why not.

    Parameters
    ----------
    out : str or Path
        The folder.
    option : str
        The command-line option that named it, for the message.

    Returns
    -------
    Path
        The folder, existing and writable.

    Raises
    ------
    SettingsError
        If the name is empty, names a file, or the folder cannot be created or written.
    """
    if str(out).strip() == "":
        raise SettingsError(f"{option} {str(out)!r}: give a folder name (e.g. {option} out/run)")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise SettingsError(f"{option} {str(path)!r} is a file: give a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SettingsError(f"{option} {str(path)!r}: cannot create the folder ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK):
        raise SettingsError(f"{option} {str(path)!r}: the folder is not writable")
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
    if path.is_dir():
        raise SettingsError(f"{option} {str(path)!r} is a folder: give a file name (e.g. {path / 'cost.json'})")
    prepare_folder(path.parent if str(path.parent) else ".", option=f"{option} {str(path)!r}: its folder")
    return path


@contextlib.contextmanager
def folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` while a command writes its set of files.

    Two runs writing one folder at once leave one run's complete set, never a mix
    (``fcntl.flock`` on ``folder/.flexarm.lock``).

    Parameters
    ----------
    folder : str or Path
        An existing folder.

    Yields
    ------
    None
        While the lock is held.
    """
    fd = os.open(Path(folder) / ".flexarm.lock", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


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
