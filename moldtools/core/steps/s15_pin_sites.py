"""Where a registration pin or key can stand on the face two mold parts share (paper 3.3.2: on
the parting faces, away from the cavity, with a wall around it).

The shared face of parts P and Q is P's faces that lie on Q facing it (`contact_faces`, as
the assembly finds them). It is sampled at points. A point is a site for a pin along P's pull
d when d leaves the face into P steeply enough (`min_cos`: the pin's tilt from the face normal),
and for a key (a pin along d lying in the face, half in each part) when d runs along the face
closely enough (`max_sin`). The hole or groove with its wall (radius `reach_mm`, and a key's
half length about its site) must keep clear of the face's edge (where P and Q stop touching: the
cavity, another part or the outside) and of the cavity. A site's margin is how much room is
left beyond that; `s15_pins` checks the whole pin or key on the solids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s13_assembly import contact_faces

# points of the face tried as sites: one per this square (mm) on average, a third of the
# default pin's diameter, so a site is within ~0.3 mm of the best place on any face that fits one
SITE_SPACING_MM = 1.0
# the face's edge is sampled this finely: the distance to it is then within 0.05 mm
_EDGE_STEP_MM = 0.1
# the R2 sequence's steps (the plastic number's powers): evenly spread points in a triangle
_R2 = (0.7548776662466927, 0.5698402909980532)


@dataclass
class SharedFace:
    """P's faces on Q, their area, points along the face's edge, and the points sampled over
    it (every site of a pin or key of any size is one of them) with the face each is on and
    its distance to the edge."""

    faces: np.ndarray
    area_mm2: float
    edge: np.ndarray  # (m, 3)
    points: np.ndarray  # (k, 3)
    point_faces: np.ndarray  # (k,)
    edge_mm: np.ndarray  # (k,)


@dataclass
class Site:
    """A point of the shared face, P's outward normal there, the cosine of the pin's tilt from
    it (-normal . d), and the room left (mm) beyond the hole's wall to the face's edge and the
    cavity."""

    point: np.ndarray
    normal: np.ndarray
    cos_tilt: float
    margin_mm: float


def shared_face(part: TriMesh, other: MeshDistance) -> SharedFace:
    """The face `part` shares with the part whose distance is `other`."""
    faces = contact_faces(part, other)
    edge = _edge_points(part, faces)
    points, on = _sample(part, faces, SITE_SPACING_MM)
    edge_mm = cKDTree(edge).query(points)[0] if len(edge) else np.full(len(points), np.inf)
    return SharedFace(faces, float(part.face_areas()[faces].sum()), edge, points, on, edge_mm)


def _edge_points(part: TriMesh, faces: np.ndarray) -> np.ndarray:
    """Points every `_EDGE_STEP_MM` along the edges of the face (its triangles' edges used once
    within it: where its neighbour across is not on the shared face)."""
    if len(faces) == 0:
        return np.zeros((0, 3))
    tri = part.faces[faces]
    edges = np.sort(tri[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    rim = uniq[count == 1]
    a, b = part.vertices[rim[:, 0]], part.vertices[rim[:, 1]]
    steps = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / _EDGE_STEP_MM).astype(int), 1)
    which = np.repeat(np.arange(len(rim)), steps + 1)
    s = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in steps])
    return a[which] + s[:, None] * (b - a)[which]


def _sample(part: TriMesh, faces: np.ndarray, spacing_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Points spread over the faces (about one per spacing^2) and the face each is on: each
    triangle on its own, its centroid first, then a low-discrepancy sequence (R2) in it up to
    ceil(area / spacing^2) points. A triangle's points depend on it alone, so a face
    triangulated a little differently elsewhere (the booleans' rounding, e.g. at the scanner's
    coordinates) keeps the sites of the triangles it shares."""
    tri = part.triangles[faces]
    count = np.maximum(np.ceil(part.face_areas()[faces] / spacing_mm**2).astype(np.int64), 1)
    which = np.repeat(np.arange(len(faces)), count)
    j = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)  # index within its triangle
    u, v = (1.0 / 3.0 + j * _R2[0]) % 1.0, (1.0 / 3.0 + j * _R2[1]) % 1.0
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    t = tri[which]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), faces[which]


def _ranked(pts: np.ndarray, normals: np.ndarray, cos_tilt: np.ndarray, fits: np.ndarray, edge_room: np.ndarray,
            cavity: MeshDistance, reach_mm: float) -> tuple[list[Site], dict[str, int]]:
    """The points whose tilt `fits` with room to the edge and the cavity, best margin first, and
    how many each test ruled out."""
    cav_room = np.full(len(pts), -np.inf)
    cav_room[fits] = cavity.closest_points(pts[fits])[0] - reach_mm
    margin = np.minimum(edge_room, cav_room)
    ok = fits & (margin >= 0.0)
    why = {"tilt": int((~fits).sum()), "edge": int((fits & (edge_room < 0)).sum()),
           "cavity": int((fits & (edge_room >= 0) & (cav_room < 0)).sum())}
    keep = np.flatnonzero(ok)[np.argsort(-margin[ok], kind="stable")]
    return [Site(pts[k], normals[k], float(cos_tilt[k]), float(margin[k])) for k in keep], why


def _face_points(part: TriMesh, face: SharedFace, d: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points of the face, P's outward normal at each, the cosine of d's tilt from it, and
    each point's distance to the face's edge."""
    normals = part.face_normals()[face.point_faces]
    return face.points, normals, -(normals @ d), face.edge_mm


def pin_sites(part: TriMesh, face: SharedFace, d: np.ndarray, cavity: MeshDistance, reach_mm: float,
              min_cos: float) -> tuple[list[Site], dict[str, int]]:
    """The sites of the shared face for a pin along unit d (into `part`) whose hole with its
    wall has radius `reach_mm`, best margin first; and how many sampled points each test ruled
    out ("tilt", "edge", "cavity"), to say why when none is left."""
    if len(face.faces) == 0:
        return [], {}
    pts, normals, cos_tilt, edge_d = _face_points(part, face, d)
    # the hole's wall meets the (locally flat) face in an ellipse: reach / cos along the tilt
    edge_room = edge_d * np.maximum(cos_tilt, 1e-9) - reach_mm
    return _ranked(pts, normals, cos_tilt, cos_tilt >= min_cos, edge_room, cavity, reach_mm)


def key_sites(part: TriMesh, face: SharedFace, d: np.ndarray, cavity: MeshDistance, reach_mm: float,
              behind_mm: float, ahead_mm: float, max_sin: float) -> tuple[list[Site], dict[str, int]]:
    """The sites of the shared face for a key along unit d from `behind_mm` before the site to
    `ahead_mm` past it: d within `max_sin` of the face (cos_tilt is then the sine of d's angle
    to it), and no point of the face's edge within `reach_mm` (the groove's wall) of the key's
    line over that length. The edge farther along d is where the groove runs out (`s15_pins`
    checks that it is the mold's outside). Ranked as `pin_sites`."""
    if len(face.faces) == 0:
        return [], {}
    pts, normals, cos_tilt, _ = _face_points(part, face, d)
    fits = np.abs(cos_tilt) <= max_sin
    edge_room = np.full(len(pts), np.inf)
    if len(face.edge) and fits.any():
        near = cKDTree(face.edge).query_ball_point(pts[fits], math.hypot(reach_mm, max(behind_mm, ahead_mm)))
        # every (site, edge point) pair near it, flat: the edge point's place along the key's
        # line and its distance across the line within the face
        k = np.repeat(np.flatnonzero(fits), [len(idx) for idx in near])
        e = np.fromiter((i for idx in near for i in idx), dtype=np.int64, count=len(k))
        rel = face.edge[e] - pts[k]
        along = rel @ d
        beside = rel - along[:, None] * d
        across = np.linalg.norm(beside - np.einsum("ij,ij->i", beside, normals[k])[:, None] * normals[k], axis=1)
        window = (along >= -behind_mm) & (along <= ahead_mm)
        closest = np.full(len(pts), np.inf)
        np.minimum.at(closest, k[window], across[window])
        edge_room = closest - reach_mm
    return _ranked(pts, normals, cos_tilt, fits, edge_room, cavity, reach_mm)
