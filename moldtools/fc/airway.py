"""Import an airway case (lumen mesh + centerline) into a FreeCAD document."""

from __future__ import annotations

import os

from moldtools.core.case import AirwayCase, load_case
from moldtools.fc.centerline import make_centerline
from moldtools.fc.lumen import make_lumen

# cases loaded ahead (`preload`: the workbench reads the files in a worker thread, with
# progress and Cancel), by what they were loaded from: `make_airway` takes its case from here
# instead of reading the files again; a macro replaying the import reads them itself
_PRELOADED: dict[tuple, AirwayCase] = {}


def _key(lumen_path: str, centerline_path: str, *options) -> tuple:
    """The arguments and both files as they are now (a file changed since is read again; one
    that cannot be read is `load_case`'s to report)."""
    def state(path: str) -> tuple:
        try:
            st = os.stat(path)
        except OSError:
            return (path, None, None)
        return (os.path.abspath(path), st.st_mtime_ns, st.st_size)

    return (state(lumen_path), state(centerline_path)) + options


def preload(lumen_path: str, centerline_path: str, units: str | None = None,
            root_mm: tuple[float, float, float] | None = None, centerline_lps: bool = False,
            scale: float = 1.0) -> None:
    """`load_case` now (InputError on bad input), kept for the `make_airway` of the same
    arguments; touches no document (it may run in a worker thread)."""
    case = load_case(lumen_path, centerline_path, units=units, root_mm=root_mm, centerline_lps=centerline_lps,
                     scale=scale)
    _PRELOADED.clear()  # one import at a time: an abandoned one is not kept
    _PRELOADED[_key(lumen_path, centerline_path, units, root_mm, centerline_lps, scale)] = case


def make_airway(doc, lumen_path: str, centerline_path: str, units: str | None = None,
                root_mm: tuple[float, float, float] | None = None, centerline_lps: bool = False,
                scale: float = 1.0):
    """Load and validate both files (InputError on bad input, before anything is added;
    the case `preload` made of them if it did), then add a Lumen and a Centerline object to
    `doc`. Returns (lumen, centerline). `centerline_lps`: negate the centerline's x and y (an
    LPS centerline with an RAS lumen); `scale`: size both about the files' origin (0.6: an
    adult CT child-sized), as the CLI's --scale; `root_mm` is read off the files, before the
    scale."""
    key = _key(lumen_path, centerline_path, units, root_mm, centerline_lps, scale)
    case = _PRELOADED.pop(key, None)
    if case is None:
        case = load_case(lumen_path, centerline_path, units=units, root_mm=root_mm, centerline_lps=centerline_lps,
                         scale=scale)
    lumen = make_lumen(doc, case.lumen, case.lumen_report, lumen_path, case.origin_mm, scale=scale)
    centerline = make_centerline(doc, case.tree, centerline_path, lumen=lumen)
    return lumen, centerline
