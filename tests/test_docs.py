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


def test_numbers_from_result_files_are_current():
    """Every number between <!--n:key--> markers in the README and docs is what its committed result
    file holds (the bench JSON, the Monte Carlo summaries, generated/cost.json): regenerate with
    `python scripts/readme_numbers.py`. The README quotes each kind of file, so this cannot pass on
    pages without markers."""
    from flexarm_sym.report import numbers

    assert numbers.update(ROOT, write=False) == [], "stale numbers: run python scripts/readme_numbers.py"
    used = numbers.keys_used((ROOT / "README.md").read_text())
    for prefix in ("bench.", "mc.", "cost."):
        assert any(k.startswith(prefix) for k in used), prefix
    assert "bench.table" in numbers.keys_used((ROOT / "docs" / "speed.md").read_text())


def test_a_stale_or_unknown_number_is_caught():
    """render rewrites a wrong value from the file and refuses a key no file gives."""
    import pytest

    from flexarm_sym.report import numbers

    vals = numbers.values(ROOT)
    wrong = "C rollout <!--n:bench.scipy-->99.9<!--/n-->x SciPy"
    right = f"C rollout <!--n:bench.scipy-->{vals['bench.scipy']}<!--/n-->x SciPy"
    assert numbers.render(wrong, vals) == right != wrong
    with pytest.raises(KeyError, match="no.such"):
        numbers.render("<!--n:no.such-->1<!--/n-->", vals)


def test_readme_front_page_stays_under_8_kB():
    """The README is a front page: under 8 kB (8000 bytes, markers included); detail goes to docs/."""
    assert len((ROOT / "README.md").read_bytes()) < 8000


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
