"""Small Part shapes drawn for the steps: a square of a plane, line segments, cylinders."""

from __future__ import annotations

import numpy as np


def plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of `normal` (u, v, normal right-handed)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def square(center: np.ndarray, normal: np.ndarray, size_mm: float, u: np.ndarray | None = None):
    """A square face of side `size_mm` centred on `center` in the plane of `normal`; `u`
    (in the plane) orients one pair of its sides."""
    import FreeCAD
    import Part

    n = np.asarray(normal, float) / np.linalg.norm(normal)
    if u is None or np.linalg.norm(np.cross(u, n)) < 1e-9:
        u, v = plane_axes(n)
    else:
        u = np.asarray(u, float) - (np.asarray(u, float) @ n) * n
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
    h = 0.5 * size_mm
    c = np.asarray(center, float)
    corners = [c + h * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))]
    return Part.Face(Part.makePolygon([FreeCAD.Vector(*p.tolist()) for p in corners]))


def segments(pairs: list[tuple[np.ndarray, np.ndarray]]):
    """A compound of line segments (a null shape when there are none)."""
    import FreeCAD
    import Part

    edges = [Part.makeLine(FreeCAD.Vector(*np.asarray(a, float).tolist()), FreeCAD.Vector(*np.asarray(b, float).tolist()))
             for a, b in pairs if np.linalg.norm(np.subtract(b, a)) > 1e-9]
    return Part.makeCompound(edges) if edges else Part.Shape()


def cylinders(axes: list[tuple[np.ndarray, np.ndarray, float]]):
    """A compound of solid cylinders, each (start, end, radius) of its axis (a null shape when
    there are none): pins, keys, bolt holes as exact solids."""
    import FreeCAD
    import Part

    solids = []
    for start, end, radius in axes:
        axis = np.subtract(end, start)
        length = float(np.linalg.norm(axis))
        if length > 1e-9 and radius > 0:
            solids.append(Part.makeCylinder(float(radius), length, FreeCAD.Vector(*np.asarray(start, float).tolist()),
                                            FreeCAD.Vector(*(axis / length).tolist())))
    return Part.makeCompound(solids) if solids else Part.Shape()
