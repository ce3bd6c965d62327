"""The documentation that is generated from the code is current."""

from pathlib import Path

from flexarm_sym.settings import SECTIONS, settings_reference

ROOT = Path(__file__).resolve().parents[1]


def test_settings_reference_is_current():
    """docs/settings.md is settings_reference(): regenerate with `python scripts/settings_reference.py`."""
    page = (ROOT / "docs" / "settings.md").read_text()
    assert page == settings_reference(), "docs/settings.md is stale: run python scripts/settings_reference.py"


def test_every_setting_has_unit_source_and_meaning():
    from dataclasses import fields

    for section, cls in SECTIONS.items():
        for f in fields(cls):
            for key in ("unit", "source", "doc"):
                assert f.metadata.get(key), f"{section}.{f.name} has no {key}"


def test_site_front_page_is_the_readme():
    """docs/index.md is README.md with its links made relative to docs/ (one front page, two places)."""
    readme = (ROOT / "README.md").read_text().replace("docs/", "")
    assert (ROOT / "docs" / "index.md").read_text() == readme, "docs/index.md differs from README.md"
