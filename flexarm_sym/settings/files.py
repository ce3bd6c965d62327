"""Settings files: TOML read (with a base preset and overrides), written, and hashed."""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..errors import SettingsError
from .coercion import _did_you_mean, _toml_value
from .overrides import apply_overrides
from .presets import PRESETS, preset
from .schema import SECTIONS, Settings


def _flatten(d: dict[str, Any], where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for section, table in d.items():
        if section == "preset":
            out["preset"] = table
            continue
        if section not in SECTIONS:
            raise SettingsError(
                f"{where}: unknown section [{section}]; {_did_you_mean(section, ['preset', *SECTIONS])}"
            )
        if not isinstance(table, dict):
            raise SettingsError(f"{where}: [{section}] must be a table of settings")
        for key, value in table.items():
            out[f"{section}.{key}"] = value
    return out


MAX_SETTINGS_BYTES = 1 << 20  # a settings file is a few kB; this bounds reading /dev/zero or a wrong file


def read_settings_text(path: str | Path) -> str:
    """The text of a settings file, or a one-line SettingsError saying why it cannot be one.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        Its UTF-8 text.

    Raises
    ------
    SettingsError
        If the file is missing, a folder, unreadable, larger than ``MAX_SETTINGS_BYTES``,
        binary or not UTF-8.
    """
    path = Path(path)
    where = f"settings file {str(path)!r}"
    try:
        if path.is_dir():
            raise SettingsError(f"{where} is a folder: give a TOML file")
        with open(path, "rb") as fh:
            data = fh.read(MAX_SETTINGS_BYTES + 1)
    except FileNotFoundError:
        raise SettingsError(f"{where} not found") from None
    except OSError as exc:
        raise SettingsError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_SETTINGS_BYTES:
        raise SettingsError(f"{where} is larger than {MAX_SETTINGS_BYTES} bytes: not a settings file")
    if b"\x00" in data:
        raise SettingsError(f"{where} is binary: give a TOML text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SettingsError(f"{where} is not UTF-8 text (byte {exc.start}): save it as UTF-8") from None


def load_settings(path: str | Path) -> Settings:
    """Read a TOML settings file: ``preset = name`` plus tables that override it.

    Parameters
    ----------
    path : str or Path
        The TOML file (``preset`` defaults to ``"paper"``).

    Returns
    -------
    Settings
        The validated settings; :func:`save_settings` of them gives an equal object back.

    Raises
    ------
    SettingsError
        If the file cannot be read, is not valid TOML, or holds an unknown or invalid
        setting (the message starts with the file's name).
    """
    path = Path(path)
    text = read_settings_text(path)
    if text.startswith("\ufeff"):
        raise SettingsError(
            f"{path}: starts with a UTF-8 byte-order mark (BOM), which TOML does not allow: "
            "save it as UTF-8 without BOM"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise SettingsError(f"{path}: nested too deeply to be a settings file (arrays or tables in arrays)") from None
    flat = _flatten(data, str(path))
    if not flat:
        raise SettingsError(
            f'{path}: sets nothing: give a base preset (preset = "designed", one of {", ".join(PRESETS)}) '
            "and the settings to change"
        )
    name = flat.pop("preset", "paper")
    if not isinstance(name, str):
        raise SettingsError(f"{path}: preset = {name!r}: must be a string")
    base = preset(name)
    try:
        return apply_overrides(base, flat)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def settings_to_dict(s: Settings) -> dict[str, Any]:
    """Settings as a TOML-ready dict (None fields omitted, complex poles as strings).

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    dict
        ``{"preset": name, section: {key: value}}``.
    """
    out: dict[str, Any] = {"preset": s.preset}
    for section in SECTIONS:
        obj = getattr(s, section)
        out[section] = {
            f.name: _toml_value(getattr(obj, f.name)) for f in fields(obj) if getattr(obj, f.name) is not None
        }
    return out


def settings_to_toml(s: Settings) -> str:
    """The complete settings as TOML text; :func:`load_settings` of it gives back an equal object.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    str
        The TOML text.
    """
    import tomli_w

    return tomli_w.dumps(settings_to_dict(s))


def settings_hash(s: Settings) -> str:
    """SHA-256 of the settings' TOML text: the same for equal settings, recorded in every output.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    str
        The hex digest of :func:`settings_to_toml`.
    """
    import hashlib

    return hashlib.sha256(settings_to_toml(s).encode()).hexdigest()


def save_settings(s: Settings, path: str | Path) -> None:
    """Write the complete settings to TOML (atomically); :func:`load_settings` gives back an equal object.

    Parameters
    ----------
    s : Settings
        The settings.
    path : str or Path
        The file.
    """
    from ..outputs import write_text

    write_text(path, settings_to_toml(s))
