"""The one meeting point of cadquery (OCP, a newer OCCT) and FreeCAD's Part (its own OCCT).

The two OCCT builds cannot share objects; shapes cross as BREP text, which both read.
cadquery is imported inside the functions (importing it costs ~2 s).
"""

from __future__ import annotations

import io


def cq_to_part(shape):
    """A `Part.Shape` from a cadquery `Shape` (for a `Workplane`, pass `wp.val()`)."""
    import Part

    buf = io.BytesIO()
    shape.exportBrep(buf)
    out = Part.Shape()
    out.importBrepFromString(buf.getvalue().decode("ascii"), False)
    return out


def part_to_cq(shape):
    """A cadquery `Shape` from a `Part.Shape`."""
    import cadquery as cq

    return cq.Shape.importBrep(io.BytesIO(shape.exportBrepToString().encode("ascii")))
