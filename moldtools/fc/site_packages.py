"""Make the project's `.venv` packages importable inside FreeCAD.

`freecadcmd` and `freecad` run their embedded Python with the environment ignored, so
PYTHONPATH does not reach them; the workbench's `Init.py` calls `activate_venv` instead.
The venv's site-packages go FIRST on sys.path: the venv holds numpy 2.x with scipy built
against it, and Debian's system numpy (1.24 on Debian 12) must not shadow it.
This module imports nothing but the standard library (it runs before numpy may be imported).
"""

from __future__ import annotations

import re
import site
import sys
from pathlib import Path

MARKER = Path("moldtools") / "fc" / "site_packages.py"


def find_checkout(candidates: list[str | Path]) -> Path | None:
    """The first candidate folder (resolved through symlinks) that holds this workbench."""
    for c in candidates:
        p = Path(c)
        if (p / "Init.py").is_file() and (p / MARKER).is_file():
            return p.resolve()
    return None


def venv_python_version(venv: Path) -> tuple[int, ...] | None:
    """The Python version a venv was made with, from its pyvenv.cfg, as a tuple of ints."""
    cfg = venv / "pyvenv.cfg"
    if not cfg.is_file():
        return None
    for line in cfg.read_text(encoding="utf-8", errors="replace").splitlines():
        key, _, value = line.partition("=")
        if key.strip() in ("version", "version_info"):
            return tuple(int(n) for n in re.findall(r"\d+", value)[:3])
    return None


def activate_venv(checkout: Path, python: tuple[int, ...] | None = None) -> tuple[bool, str]:
    """Put `<checkout>/.venv/lib/pythonX.Y/site-packages` (and its .pth entries) first on
    sys.path. Returns (ok, message); ok is False when the venv is missing or was made for
    another Python than the running one (FreeCAD's), with the fix in the message."""
    running = tuple(python or sys.version_info[:2])[:2]
    venv = checkout / ".venv"
    made_for = venv_python_version(venv)
    if made_for is None:
        return False, (f"MoldTools: no virtual environment at {venv}; using the system's Python "
                       f"packages (fix: run 'bash {checkout}/tools/setup.sh')")
    if made_for[:2] != running:
        return False, (f"MoldTools: {venv} was made for Python {'.'.join(map(str, made_for))} but "
                       f"FreeCAD runs Python {'.'.join(map(str, running))}; its packages are not used "
                       f"(fix: run 'bash {checkout}/tools/setup.sh', which rebuilds it)")
    sp = venv / "lib" / f"python{running[0]}.{running[1]}" / "site-packages"
    if not sp.is_dir():
        return False, f"MoldTools: {sp} is missing (fix: run 'bash {checkout}/tools/setup.sh')"
    before = list(sys.path)
    site.addsitedir(str(sp))  # also runs the .pth files (editable install, etc.)
    added = [p for p in sys.path if p not in before]
    first = [str(sp)] + [p for p in added if p != str(sp)]
    sys.path[:] = first + [p for p in sys.path if p not in first]
    message = f"MoldTools: using packages from {sp}"
    numpy = sys.modules.get("numpy")
    numpy_file = getattr(numpy, "__file__", None) or ""
    if numpy is not None and not numpy_file.startswith(str(sp)):
        return False, (f"{message}, but numpy was already imported from {numpy_file} by another "
                       f"add-on; scipy and manifold3d may fail (fix: restart FreeCAD, or disable "
                       f"the add-on that imports numpy at start-up)")
    return True, message
