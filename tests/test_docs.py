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


def _nav_pages(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict):
        return [p for v in node.values() for p in _nav_pages(v)]
    return [p for item in node for p in _nav_pages(item)]


def test_readme_links_every_page_of_the_site():
    """The README (the site's front page) links every page of the site's navigation (the API
    reference by its overview) and the examples."""
    import pytest

    yaml = pytest.importorskip("yaml")
    nav = _nav_pages(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"])
    pages = [p for p in nav if p != "index.md" and not (p.startswith("api/") and p != "api/index.md")]
    readme = (ROOT / "README.md").read_text()
    missing = [p for p in pages if f"](docs/{p}" not in readme]
    assert not missing, f"README.md does not link {missing}"
    assert "](docs/examples.md)" in readme and "`examples/`" in readme


def test_readme_stays_short():
    """A ceiling on the README's size. The aim is under 8 kB; it was 8539 bytes before the
    links to the examples, the model page and the API reference (issue 25) were added, and
    getting under 8 kB means cutting text, which is for the README's owner to decide."""
    size = len((ROOT / "README.md").read_bytes())
    assert size < 8800, f"README.md is {size} bytes"
