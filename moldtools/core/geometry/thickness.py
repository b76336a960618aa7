"""How thin a printed part is: the ray thickness at each face (the usual wall-thickness
analysis of moulding and printing tools). From each face's centroid a ray goes inwards, against
the face's outward normal, to where it leaves the solid; that length is the part's thickness
there. A thin web, a needle or a knife-edged wedge gives short rays; the corner of a box
does not (its rays run along the other face), which the inscribed-sphere measure would flag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh

# a ray starts on its own face: crossings closer than this are that face's neighbours at the
# start point (rounding), far below any printable wall
_MIN_T_MM = 1e-6
# faces smaller than this are the slivers of booleans (a 0.03 mm square), their normals noise
_MIN_FACE_MM2 = 1e-3


@dataclass
class Thinnest:
    """A part's thinnest place: the least ray thickness (mm) over a patch of at least the
    least face the printer makes, where it starts, and how much of the part's surface is
    thinner than the printer's least feature."""

    part: str
    thickness_mm: float
    location_mm: list[float]
    thinner_area_mm2: float
    feature_mm: float

    def to_dict(self) -> dict:
        return {"thickness_mm": round(self.thickness_mm, 3), "location_mm": self.location_mm,
                f"area_under_{self.feature_mm:g}_mm_mm2": round(self.thinner_area_mm2, 2)}


def ray_thickness(mesh: TriMesh, distance: MeshDistance | None = None) -> np.ndarray:
    """Ray thickness (mm) at each face of the closed `mesh`; inf where a ray leaves through no
    face (a crack)."""
    distance = distance or MeshDistance(mesh)
    starts = mesh.triangles.mean(axis=1)
    t, _ = distance.first_hits(starts, -mesh.face_normals(), t_min=_MIN_T_MM, skip=np.arange(mesh.n_faces))
    return t


def thinnest_place(name: str, mesh: TriMesh, edge_points: np.ndarray, edge_reach_mm: float, feature_mm: float,
                   patch_mm2: float) -> Thinnest | None:
    """The thinnest place of `mesh` away from `edge_points`: the least thickness that at
    least `patch_mm2` of its surface has (a single sliver face of a boolean, whose normal is
    noise, is no place), counting only faces of at least 1e-3 mm2 whose centroid is farther
    than `edge_reach_mm` from every edge point (where a cut meets the cavity it leaves a
    wedge as thin as the cut is oblique: exempt, as the issue has it); None if none counts."""
    t = ray_thickness(mesh)
    centroids = mesh.triangles.mean(axis=1)
    area = 0.5 * np.linalg.norm(mesh.face_normals(normalize=False), axis=1)
    counted = np.isfinite(t) & (area >= _MIN_FACE_MM2)
    if len(edge_points):
        near, _ = cKDTree(edge_points).query(centroids, distance_upper_bound=edge_reach_mm)
        counted &= ~np.isfinite(near)
    idx = np.flatnonzero(counted)
    if not len(idx):
        return None
    idx = idx[np.argsort(t[idx], kind="stable")]
    k = idx[min(int(np.searchsorted(np.cumsum(area[idx]), patch_mm2)), len(idx) - 1)]
    return Thinnest(name, float(t[k]), np.round(centroids[k], 2).tolist(), float(area[idx][t[idx] < feature_mm].sum()),
                    feature_mm)
