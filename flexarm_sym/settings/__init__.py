"""Settings: every number of the closed loop, with its unit and its source.

One frozen dataclass per TOML section; each field's metadata carries ``unit``, ``source``
(Table 1, Section 5, [default] = chosen here because the paper gives none, or
[design] = a design instrument that the paper does not have) and ``doc``. A preset is a
function returning a complete :class:`Settings`; a TOML file names its base preset and
overrides fields of it. Validation runs on every construction path
(:func:`validate`) and raises :class:`~flexarm_sym.errors.SettingsError` naming the
setting, the value and what is allowed.

Where each job lives (every name is re-exported here):

- :mod:`~flexarm_sym.settings.schema`: the sections' fields, units and sources, :class:`Settings`;
- :mod:`~flexarm_sym.settings.coercion`: one value to its field's type;
- :mod:`~flexarm_sym.settings.validation`: one small validator per section, :func:`validate`;
- :mod:`~flexarm_sym.settings.overrides`: :func:`apply_overrides`, ``--set`` parsing;
- :mod:`~flexarm_sym.settings.presets`: the named presets, :func:`preset`;
- :mod:`~flexarm_sym.settings.files`: TOML reading and writing, :func:`settings_hash`;
- :mod:`~flexarm_sym.settings.reference`: the generated settings reference page.
"""

from __future__ import annotations

from .files import (
    MAX_SETTINGS_BYTES,
    load_settings,
    read_settings_text,
    save_settings,
    settings_hash,
    settings_to_dict,
    settings_to_toml,
)
from .overrides import apply_overrides, parse_override
from .presets import (
    DEPLOYABLE_OVERRIDES,
    DEPLOYABLE_PROVENANCE,
    DESIGNED_JOIN_COEFFICIENTS,
    DESIGNED_OVERRIDES,
    PRESETS,
    ROBUST_OVERRIDES,
    consistent_settings,
    deployable_settings,
    designed_settings,
    paper_settings,
    preset,
    robust_settings,
)
from .reference import describe_schema, settings_reference
from .schema import (
    NOMINAL_SOURCE,
    SECTIONS,
    Arm,
    Controller,
    DeadZone,
    Filter,
    Fuzzy,
    Initial,
    MonteCarlo,
    Nominal,
    Observer,
    Probe,
    Reference,
    Sensor,
    Settings,
    Simulation,
    Stability,
)
from .validation import (
    IDENTIFICATION_RANGES,
    JOIN_TIME_RANGE,
    SAMPLE_PERIOD_RANGE,
    VALIDATORS,
    check_sampling,
    check_simulation_size,
    is_validated,
    revalidate,
    validate,
)

__all__ = [
    "MAX_SETTINGS_BYTES",
    "load_settings",
    "read_settings_text",
    "save_settings",
    "settings_hash",
    "settings_to_dict",
    "settings_to_toml",
    "apply_overrides",
    "parse_override",
    "DEPLOYABLE_OVERRIDES",
    "DEPLOYABLE_PROVENANCE",
    "DESIGNED_JOIN_COEFFICIENTS",
    "DESIGNED_OVERRIDES",
    "PRESETS",
    "ROBUST_OVERRIDES",
    "consistent_settings",
    "deployable_settings",
    "designed_settings",
    "paper_settings",
    "preset",
    "robust_settings",
    "describe_schema",
    "settings_reference",
    "NOMINAL_SOURCE",
    "SECTIONS",
    "Arm",
    "Controller",
    "DeadZone",
    "Filter",
    "Fuzzy",
    "Initial",
    "MonteCarlo",
    "Nominal",
    "Observer",
    "Probe",
    "Reference",
    "Sensor",
    "Settings",
    "Simulation",
    "Stability",
    "IDENTIFICATION_RANGES",
    "JOIN_TIME_RANGE",
    "SAMPLE_PERIOD_RANGE",
    "VALIDATORS",
    "check_sampling",
    "check_simulation_size",
    "is_validated",
    "revalidate",
    "validate",
]
