"""The settings reference page (docs/settings.md), generated from the fields' own metadata."""

from __future__ import annotations

from dataclasses import fields

from .coercion import _toml_value
from .schema import SECTIONS, Settings


def describe_schema() -> list[tuple[str, str, str, str, str]]:
    """Rows (setting, paper default, unit, source, meaning) of every setting, from the fields' metadata.

    Returns
    -------
    list of tuple of str
        One row per setting, in the order of the sections and their fields.
    """
    s = Settings()
    rows = []
    for section, cls in SECTIONS.items():
        for f in fields(cls):
            rows.append(
                (
                    f"{section}.{f.name}",
                    repr(_toml_value(getattr(getattr(s, section), f.name))),
                    f.metadata["unit"],
                    f.metadata["source"],
                    f.metadata["doc"],
                )
            )
    return rows


def settings_reference() -> str:
    """The settings reference page (docs/settings.md), generated from the settings' own metadata.

    ``tests/test_docs.py`` fails when the committed page differs: regenerate it with
    ``python scripts/settings_reference.py``.

    Returns
    -------
    str
        The page's Markdown.
    """

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    out = [
        "# Settings reference",
        "",
        "Generated from the settings' own metadata by `python scripts/settings_reference.py`; "
        "a test fails when this page is stale.",
        "",
        'A TOML file names its base preset (`preset = "designed"`) and overrides any field below in its '
        "section's table; the CLI takes `--config FILE` and any number of `--set section.key=value` (values "
        "are TOML). Source legend: *Table 1*, *Section 5* and equation numbers are the paper's; *[default]* "
        "is a value the paper never gives; *[design]* is an instrument the paper does not have (its paper "
        "value switches it off). The paper value is the `paper` preset's; `preset(name)` gives the others.",
        "",
    ]
    for section, cls in SECTIONS.items():
        out += [
            f"## `[{section}]`",
            "",
            " ".join((cls.__doc__ or "").split()),
            "",
            "| setting | paper value | unit | source | meaning |",
            "|---|---|---|---|---|",
        ]
        for name, value, unit, source, doc in describe_schema():
            if name.split(".")[0] == section:
                out.append(f"| `{name}` | {cell(value)} | {cell(unit)} | {source} | {cell(doc)} |")
        out.append("")
    return "\n".join(out)
