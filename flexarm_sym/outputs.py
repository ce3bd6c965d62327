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
    """Create ``out`` (and its parents) or raise a one-line SettingsError saying why not."""
    if str(out).strip() == "":
        raise SettingsError(f"{option} '': give a folder name (e.g. {option} out/run)")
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


@contextlib.contextmanager
def folder_lock(folder: str | Path):
    """Hold an exclusive lock on ``folder`` while a command writes its set of files, so that
    two runs writing one folder at once leave one run's complete set, never a mix."""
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
    """Write ``data`` to ``path`` atomically."""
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
    return json.dumps(data, indent=2, default=_json_default)


def write_json(path: str | Path, data: Any) -> Path:
    return write_text(path, to_json(data) + "\n")


def write_npz(path: str | Path, **arrays: Any) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_bytes(path, buf.getvalue())
