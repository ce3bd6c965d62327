"""Write docs/settings.md, the settings reference, from the settings' own metadata.

python scripts/settings_reference.py
"""

from pathlib import Path

from flexarm_sym.settings import settings_reference

if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "docs" / "settings.md"
    out.write_text(settings_reference())
    print(f"wrote {out}")
