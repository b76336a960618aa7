"""How thin a printed part is: the ray thickness at each face (the usual wall-thickness
analysis of moulding and printing tools). From each face's centroid a ray goes inwards, against
the face's outward normal, to where it leaves the solid; that length is the part's thickness
there. A thin web, a needle or a knife-edged wedge gives short rays; the corner of a box
does not (its rays run along the other face), which the inscribed-sphere measure would flag.

`sampled_thickness` starts the rays at points spread over the faces (`surface_samples`, about
one per `SAMPLE_MM` square), not at the centroids: a part's planar faces are a few large
triangles, and a wedge under one corner of a 600 mm2 triangle has no centroid on it.

Every corner sharper than 90 deg has short rays next to its edge: from a face at a distance s
from the edge of a corner of angle a, the ray crosses s tan(a). Within one printed road of the
edge that is the corner itself, not a thin wall: the printer lays its outline road round the
corner, and the tip it makes is that road, solid. A thin place is where the part is thinner than
the feature farther than one road from such an edge (`beyond_corner`): a web, a fin, a sliver, a
wedge sharper than atan(2) = 63 deg (with the feature two roads, as `ChecksParams` has it), not
the 60-90 deg corners where cutting planes meet each other and the box (on the sample at 200k
they were most of the thin surface counted: every part but one had some, down to 0.04 mm).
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
# a road of the printer, as a part of the least feature: the feature is two roads (ChecksParams)
ROAD_OF_FEATURE = 0.5
# ray starts about this far apart: a quarter of the printer's least feature (1 mm), so a
# wedge's thin band (as wide as the feature over the wedge angle's tangent) gets several
SAMPLE_MM = 0.25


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


def ray_thickness(mesh: TriMesh, distance: MeshDistance | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ray thickness (mm) at each face of the closed `mesh`, inf where a ray leaves through no
    face (a crack), and the face it leaves through (-1)."""
    distance = distance or MeshDistance(mesh)
    starts = mesh.triangles.mean(axis=1)
    return distance.first_hits(starts, -mesh.face_normals(), t_min=_MIN_T_MM, skip=np.arange(mesh.n_faces))


def beyond_corner(mesh: TriMesh, t: np.ndarray, start_faces: np.ndarray, exit_faces: np.ndarray,
                  feature_mm: float) -> np.ndarray:
    """Which rays (thickness t from `start_faces` out through `exit_faces`, -1: none) find the
    part thinner than the feature farther than a road from the edge of the corner the two faces
    make (module docstring): t < feature and t > road tan(a), the faces' angle a from their
    normals (cos a = -n_start . n_exit); a ray out through a face turned 90 deg or more from
    its own (no corner of the two) counts wherever it is shorter than the feature."""
    out = np.zeros(len(t), dtype=bool)
    short = np.flatnonzero((exit_faces >= 0) & (t < feature_mm))
    n = mesh.face_normals()
    cos_a = -np.einsum("ij,ij->i", n[start_faces[short]], n[exit_faces[short]])
    # t > road tan(a), as t cos(a) > road sin(a) for the corners (cos a > 0)
    road = ROAD_OF_FEATURE * feature_mm
    out[short] = (cos_a <= 0.0) | (t[short] * cos_a > road * np.sqrt(np.maximum(1.0 - cos_a**2, 0.0)))
    return out


@dataclass
class RaySamples:
    """Ray starts spread over a mesh's faces: point, face, the surface area each stands for,
    and the ray thickness there (mm, inf where the ray leaves through no face)."""

    points: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    thickness: np.ndarray
    exits: np.ndarray  # the face each ray leaves through (-1: none)

    def normals(self, mesh: TriMesh) -> np.ndarray:
        return mesh.face_normals()[self.faces]

    def take(self, keep: np.ndarray) -> "RaySamples":
        return RaySamples(self.points[keep], self.faces[keep], self.weights[keep], self.thickness[keep],
                          self.exits[keep])

    def thin(self, mesh: TriMesh, feature_mm: float) -> "RaySamples":
        """The samples where the part is thinner than the feature past a corner's road."""
        return self.take(beyond_corner(mesh, self.thickness, self.faces, self.exits, feature_mm))


def surface_samples(mesh: TriMesh, spacing_mm: float = SAMPLE_MM) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, face of each, area each stands for): about one point per `spacing_mm` square
    of each face of at least `_MIN_FACE_MM2` (at least one each), uniform on the face; the
    same points for the same mesh (a fixed seed: the design replays)."""
    area = mesh.face_areas()
    faces = np.flatnonzero(area >= _MIN_FACE_MM2)
    n = np.maximum(1, np.ceil(area[faces] / spacing_mm ** 2)).astype(np.int64)
    face = np.repeat(faces, n)
    rng = np.random.default_rng(0)
    u, v = rng.random(len(face)), rng.random(len(face))
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.triangles[face]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, face, np.repeat(area[faces] / n, n)


def sampled_thickness(mesh: TriMesh, distance: MeshDistance | None = None, spacing_mm: float = SAMPLE_MM,
                      t_max: float = np.inf) -> RaySamples:
    """The ray thickness at `surface_samples` of the closed `mesh` (below `t_max`, else inf)."""
    distance = distance or MeshDistance(mesh)
    points, face, weight = surface_samples(mesh, spacing_mm)
    t, exits = distance.first_hits(points, -mesh.face_normals()[face], t_max=t_max, t_min=_MIN_T_MM, skip=face)
    return RaySamples(points, face, weight, t, exits)


def thinnest_place(name: str, mesh: TriMesh, edge_points: np.ndarray, edge_reach_mm: float, feature_mm: float,
                   patch_mm2: float) -> Thinnest | None:
    """The thinnest place of `mesh` away from `edge_points`: the least thickness that at
    least `patch_mm2` of its surface has (a single sliver face of a boolean, whose normal is
    noise, is no place), counting only faces of at least 1e-3 mm2 whose centroid is farther
    than `edge_reach_mm` from every edge point (where a cut meets the cavity it leaves a
    wedge as thin as the cut is oblique: exempt, as the issue has it), and of the rays
    shorter than the feature only those past a corner's road (`beyond_corner`); None if none
    counts.
    One ray per face: the checks' measure, cheap on every part of every design; the knife
    edges' trim (`sampled_thickness`) looks closer, one ray per `SAMPLE_MM` square."""
    t, exits = ray_thickness(mesh)
    centroids = mesh.triangles.mean(axis=1)
    area = 0.5 * np.linalg.norm(mesh.face_normals(normalize=False), axis=1)
    corner = (t < feature_mm) & ~beyond_corner(mesh, t, np.arange(mesh.n_faces), exits, feature_mm)
    counted = np.isfinite(t) & (area >= _MIN_FACE_MM2) & ~corner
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
