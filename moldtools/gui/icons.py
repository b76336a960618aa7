"""Paths of the SVG icons in `resources/icons/` of the checkout."""

from __future__ import annotations

from pathlib import Path

ICON_DIR = Path(__file__).resolve().parents[2] / "resources" / "icons"


def icon_path(name: str) -> str:
    """Absolute path of `resources/icons/<name>.svg` (FreeCAD wants a str)."""
    path = ICON_DIR / f"{name}.svg"
    if not path.is_file():
        raise FileNotFoundError(path)
    return str(path)
