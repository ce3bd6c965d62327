"""Overrides: ``{"section.key": value}`` applied to a Settings, and ``--set section.key=value`` parsed."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import fields
from typing import Any

from ..errors import SettingsError
from .coercion import _coerce, _did_you_mean, _short
from .schema import SECTIONS, Settings
from .validation import revalidate


def apply_overrides(base: Settings, overrides: dict[str, Any]) -> Settings:
    """Apply ``{"section.key": value}`` (or ``{"preset": name}``) to ``base`` and validate.

    A ``preset`` entry replaces the base first. Giving ``observer.poles`` clears the
    base's ``observer.k`` and vice versa; giving both at once is an error.

    Parameters
    ----------
    base : Settings
        The settings to start from.
    overrides : dict
        ``{"section.key": value}``; values are coerced to the field's type (lists to tuples,
        pole strings to complex numbers).

    Returns
    -------
    Settings
        The new, validated settings (when ``base`` is validated, only by the validators
        that read a changed section: :func:`~flexarm_sym.settings.validation.revalidate`).

    Raises
    ------
    SettingsError
        For an unknown section or key (with a "did you mean"), a value of the wrong type or
        out of range, or both ``observer.k`` and ``observer.poles``.
    """
    overrides = dict(overrides)
    if "preset" in overrides:
        from .presets import PRESETS, preset

        name = overrides.pop("preset")
        if not isinstance(name, str):
            raise SettingsError(f"preset = {_short(name)}: must be a name, one of {', '.join(PRESETS)}")
        base = preset(name)
    per_section: dict[str, dict[str, Any]] = {}
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        if section not in SECTIONS:
            raise SettingsError(
                f"unknown section {section!r} in {dotted!r}; {_did_you_mean(section, ['preset', *SECTIONS])}"
            )
        names = [f.name for f in fields(SECTIONS[section])]
        if key not in names:
            raise SettingsError(f"unknown setting {dotted!r}; {_did_you_mean(key, names)}")
        per_section.setdefault(section, {})[key] = _coerce(section, key, value)
    changes = {}
    for section, values in per_section.items():
        if section == "observer":
            if values.get("k") is not None and values.get("poles") is not None:
                raise SettingsError("observer.k and observer.poles are both given: give one (gains, or poles to place)")
            if "poles" in values and values["poles"] is not None:
                values.setdefault("k", None)
            if "k" in values and values["k"] is not None:
                values.setdefault("poles", None)
        changes[section] = dataclasses.replace(getattr(base, section), **values)
    out = dataclasses.replace(base, **changes)
    return revalidate(out, base, changes)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``section.key=value`` from the CLI; the value is read as TOML, else a string.

    Parameters
    ----------
    text : str
        The argument of ``--set``.

    Returns
    -------
    key : str
        ``section.key`` (or ``preset``).
    value : object
        The value: TOML (numbers, lists, booleans, quoted strings), else the raw text.

    Raises
    ------
    SettingsError
        If ``text`` has no ``=`` or no key.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SettingsError(f"--set {text!r}: write it as section.key=value (e.g. controller.omega_n=300)")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:
        raise SettingsError(
            f"--set {key}=...: the value is nested too deeply ({len(raw)} characters): give a number, a string or "
            "a list of numbers"
        ) from None
    return key, value
