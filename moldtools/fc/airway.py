"""Import an airway case (lumen mesh + centerline) into a FreeCAD document."""

from __future__ import annotations

from moldtools.core.case import load_case
from moldtools.fc.centerline import make_centerline
from moldtools.fc.lumen import make_lumen


def make_airway(doc, lumen_path: str, centerline_path: str, units: str | None = None,
                root_mm: tuple[float, float, float] | None = None, centerline_lps: bool = False):
    """Load and validate both files (InputError on bad input, before anything is added),
    then add a Lumen and a Centerline object to `doc`. Returns (lumen, centerline).
    `centerline_lps`: negate the centerline's x and y (an LPS centerline with an RAS lumen)."""
    case = load_case(lumen_path, centerline_path, units=units, root_mm=root_mm, centerline_lps=centerline_lps)
    lumen = make_lumen(doc, case.lumen, case.lumen_report, lumen_path, case.origin_mm)
    centerline = make_centerline(doc, case.tree, centerline_path, lumen=lumen)
    return lumen, centerline
