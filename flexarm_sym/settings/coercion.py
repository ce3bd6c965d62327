"""Coercion of one value to its field's type: lists to tuples, pole strings to complex numbers.

Shared by the TOML and ``--set`` path (:func:`~flexarm_sym.settings.overrides.apply_overrides`)
and by validation of settings built directly as dataclasses.
"""

from __future__ import annotations

import difflib
from typing import Any

from ..errors import SettingsError
from .schema import SECTIONS

_LENGTHS = {
    ("observer", "k"): 5,
    ("observer", "poles"): 5,
    ("controller", "c"): 5,
    ("controller", "sigma"): 3,
    ("reference", "join_coefficients"): 6,
    ("fuzzy", "centres"): 5,
    ("initial", "x"): 5,
    ("initial", "xhat"): 5,
    ("montecarlo", "x0_spread"): 5,
}
_CHOICES = {
    ("observer", "input"): ("u", "v"),
    ("observer", "input_direction"): ("nominal", "nussbaum"),
    ("observer", "scaling"): ("none", "unit_chain"),
    ("fuzzy", "prior"): ("none", "nominal"),
    ("controller", "law"): ("backstepping", "flatness"),
    ("observer", "start"): ("given", "matched"),
    ("controller", "consistent_init"): ("none", "rate", "rate_acceleration"),
    ("controller", "nussbaum_evidence"): ("r5", "z5"),
    ("controller", "direction"): ("nussbaum", "identified"),
    ("simulation", "integrator"): ("cvodes", "idas", "rk", "collocation"),
    ("simulation", "linear_solver"): ("csparse", "qr"),
    ("simulation", "fallback"): ("rk", "none"),
    ("simulation", "rhs"): ("compiled", "vm"),
    ("montecarlo", "nominal"): ("pinned", "arm", "identified"),
    ("montecarlo", "c_method"): ("adams", "dp54", "dop853"),
    ("probe", "signs"): ("known", "both"),
}
# Lists of any length from 1 to 32 (checked against each other in validation).
_ANY_LENGTH = {("probe", "frequencies"), ("probe", "amplitudes")}


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{name} = {_short(value)}: must be a number")
    try:
        return float(value)
    except OverflowError:
        raise SettingsError(f"{name} = {_short(value)}: too large for a double (|x| < 1.8e308)") from None


def _short(value: Any, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _pole(name: str, value: Any) -> complex:
    if isinstance(value, str):
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            raise SettingsError(f'{name} = {value!r}: a complex pole is written like "-2+1j"') from None
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return complex(_number(name, value[0]), _number(name, value[1]))
    if isinstance(value, complex):
        return value
    return complex(_number(name, value), 0.0)


def _coerce(section: str, key: str, value: Any) -> Any:
    name = f"{section}.{key}"
    default = getattr(SECTIONS[section](), key)
    if (section, key) == ("stability", "Q"):
        if value is None:
            return None
        if not (
            isinstance(value, (list, tuple))
            and len(value) == 5
            and all(isinstance(r, (list, tuple)) and len(r) == 5 for r in value)
        ):
            raise SettingsError(f"{name}: must be a 5x5 matrix written as 5 lists of 5 numbers")
        return tuple(tuple(_number(f"{name}[{i}][{j}]", v) for j, v in enumerate(r)) for i, r in enumerate(value))
    if (section, key) in _LENGTHS:
        if value is None and key in ("k", "poles"):
            return None
        if not isinstance(value, (list, tuple)):
            hint = ' (a complex pole as a quoted string: ["-1+1j", "-1-1j", -2, -3, -4])' if key == "poles" else ""
            raise SettingsError(f"{name} = {value!r}: must be a list of {_LENGTHS[section, key]} values{hint}")
        n = _LENGTHS[section, key]
        if len(value) != n:
            raise SettingsError(f"{name} has {len(value)} entries: must have exactly {n}")
        conv = _pole if key == "poles" else _number
        return tuple(conv(f"{name}[{i}]", v) for i, v in enumerate(value))
    if (section, key) in _ANY_LENGTH:
        if not (isinstance(value, (list, tuple)) and 1 <= len(value) <= 32):
            raise SettingsError(f"{name} = {_short(value)}: must be a list of 1 to 32 numbers")
        return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(value))
    if section == "nominal" and value is None:
        return None
    if (section, key) in _CHOICES:
        allowed = _CHOICES[section, key]
        if value not in allowed:
            raise SettingsError(f"{name} = {value!r}: must be one of {', '.join(map(repr, allowed))}")
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SettingsError(f"{name} = {value!r}: must be true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{name} = {value!r}: must be a whole number")
        return value
    return _number(name, value)


def _did_you_mean(word: str, known) -> str:
    close = difflib.get_close_matches(word, list(known), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"known: {', '.join(known)}{hint}"


def _toml_value(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_toml_value(x) for x in v]
    if isinstance(v, complex):
        if v.imag == 0:
            return v.real
        return f"{v.real!r}{'+' if v.imag >= 0 else '-'}{abs(v.imag)!r}j"
    return v
