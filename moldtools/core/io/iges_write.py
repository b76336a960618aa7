"""Write polylines as IGES curves (entity 126, rational B-spline curve) with OCCT (cadquery's OCP).

`kind="linear"` keeps every point exactly (degree-1 B-spline); `kind="cubic"` interpolates a C2
cubic through the points, as segmentation software (Mimics, 3-matic) exports centerlines.
The file is deterministic: the IGES global section's dates are fixed, not the clock time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from moldtools.core.errors import GeometryError

_FIXED_DATE = "20000101.000000"  # IGES global-section date format YYYYMMDD.HHNNSS


def _bspline(points: np.ndarray, kind: str):
    from OCP.GeomAPI import GeomAPI_Interpolate
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt, TColgp_HArray1OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    n = len(points)
    if kind == "cubic" and n >= 3:
        arr = TColgp_HArray1OfPnt(1, n)
        for i, (x, y, z) in enumerate(points, start=1):
            arr.SetValue(i, gp_Pnt(float(x), float(y), float(z)))
        interp = GeomAPI_Interpolate(arr, False, 1e-7)
        interp.Perform()
        if not interp.IsDone():
            raise GeometryError("IGES: cubic interpolation of a centerline polyline failed")
        return interp.Curve()
    poles = TColgp_Array1OfPnt(1, n)
    for i, (x, y, z) in enumerate(points, start=1):
        poles.SetValue(i, gp_Pnt(float(x), float(y), float(z)))
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    knots = TColStd_Array1OfReal(1, n)
    mults = TColStd_Array1OfInteger(1, n)
    for i in range(n):
        knots.SetValue(i + 1, float(chord[i]))
        mults.SetValue(i + 1, 2 if i in (0, n - 1) else 1)
    return Geom_BSplineCurve(poles, knots, mults, 1)


def write_iges_curves(path: str | Path, polylines: list[np.ndarray], kind: str = "cubic") -> None:
    """One IGES 126 curve per (n, 3) polyline (mm), in the given order."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.IGESControl import IGESControl_Writer
    from OCP.TCollection import TCollection_HAsciiString

    if kind not in ("linear", "cubic"):
        raise ValueError(f"kind must be 'linear' or 'cubic', not {kind!r}")
    writer = IGESControl_Writer("MM", 0)
    for pl in polylines:
        pts = np.asarray(pl, dtype=np.float64).reshape(-1, 3)
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
        pts = pts[keep]
        if len(pts) < 2:
            raise GeometryError("IGES: a centerline polyline has fewer than 2 distinct points")
        if not writer.AddShape(BRepBuilderAPI_MakeEdge(_bspline(pts, kind)).Edge()):
            raise GeometryError("IGES: OCCT refused a centerline curve")
    writer.ComputeModel()
    model = writer.Model()
    gs = model.GlobalSection()
    gs.SetDate(TCollection_HAsciiString(_FIXED_DATE))
    gs.SetLastChangeDate(TCollection_HAsciiString(_FIXED_DATE))
    gs.SetAuthorName(TCollection_HAsciiString("moldtools"))
    model.SetGlobalSection(gs)
    if not writer.Write(str(path)):
        raise GeometryError(f"IGES: OCCT could not write {path}")
