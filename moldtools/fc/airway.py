"""Import an airway case (lumen mesh + centerline) into a FreeCAD document."""

from __future__ import annotations

from moldtools.core.case import load_case
from moldtools.fc.centerline import make_centerline
from moldtools.fc.lumen import make_lumen


def make_airway(doc, lumen_path: str, centerline_path: str, units: str | None = None,
                root_mm: tuple[float, float, float] | None = None, centerline_lps: bool = False,
                scale: float = 1.0):
    """Load and validate both files (InputError on bad input, before anything is added),
    then add a Lumen and a Centerline object to `doc`. Returns (lumen, centerline).
    `centerline_lps`: negate the centerline's x and y (an LPS centerline with an RAS lumen);
    `scale`: size both about the files' origin (0.6: an adult CT child-sized), as the CLI's
    --scale; `root_mm` is read off the files, before the scale."""
    case = load_case(lumen_path, centerline_path, units=units, root_mm=root_mm, centerline_lps=centerline_lps,
                     scale=scale)
    lumen = make_lumen(doc, case.lumen, case.lumen_report, lumen_path, case.origin_mm, scale=scale)
    centerline = make_centerline(doc, case.tree, centerline_path, lumen=lumen)
    return lumen, centerline
