"""Knife edges trimmed off the parts away from the cast (issue 9 finishing, paper 5).

Where two cutting planes, or a plane and the box's side, meet at an acute angle, the part on
the acute side ends in a wedge thinner than the printer makes (`min_mold_feature_mm`): on the
sample at 50k, all 9 parts had one, down to 0.04 mm, over up to 200 mm2. A wedge that thin prints
ragged and breaks off when the part is pulled or bolted; a broken-off tip left in the mold is a
flaw in the next cast. A technician files such edges off; here they are cut off before the
parts are printed.

What is cut is the wedge's tip, flat, as a technician files it: a ray across the part shorter
than the feature, farther than a road from a corner (`thickness.beyond_corner`), runs from one
face to another; the planes of the two faces make a wedge, and its tip up to where it is the
feature thick (a plane across it, square to the wedge's middle) is taken off, within the box of
the rays between those two faces grown by the tip's reach. Two parallel faces (a slab) lose what
lies between them there, within the faces' own box. The cut faces are planes, exact in a B-rep
STEP, and the corners they make with the wedge's faces are obtuse: nothing thin is left where
the cut is whole; a wall left between two cuts whose boxes nearly meet goes too. Never
within the feature of the cast's space: the cast stays the TBT part, and silicone cannot reach
the trimmed place (it is a notch in the mold's outside, or a pocket between two parts that the
parting faces around it seal from the cavity). Only material is taken away, so a part that came
off still comes off and no two parts overlap; the main body loses the same volume, so parts
and cast still fill it.

A tip whose cut would split the part (a thin neck between two thick pieces) or come near the
cast is not cut (`trim_part`). Left thin: a fin between faces turned 90 deg or more apart (no
wedge), the places by the cast, and where the faces are curved (the cut follows one facet's
plane): measured on
the final parts of sample seeds 3, 4, 10 and 11 at 100k, the area the checks count thinner than
1 mm went from 395, 139, 665 and 366 mm2 to 259, 26, 56 and 84 mm2 (227 mm2 of seed 3's is one
part that is a thin plate as a whole). The cut this replaced, a ball rolled on a 0.25 mm grid,
left 287, 26, 54 and 88 mm2 in about the same time, with curved faces and lips of a few 0.1 mm
where its grid met a face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.thickness import ROAD_OF_FEATURE, SAMPLE_MM, RaySamples, sampled_thickness
from moldtools.core.steps.s13_assembly import boxes_near, solid_box

# the rays of a pair of faces are cut in cubes this wide (`_tips`): a tip that would come near the
# cast is left without the rest of that edge. Sample seeds 10 and 3 at 100k kept 52 and 320 mm2
# thin with 2 mm, 63 and 254 with 4 mm, 80 and 253 with 8 mm (smaller tips are smaller pieces
# left by the cast, but also smaller gaps where a piece of a thin plate stays)
_BLOCK_MM = 4.0
# two faces whose outward normals add up to less than this are parallel (a slab), not a wedge:
# the wedge's edge would lie a feature over this (~1 m) away, far outside any part
_SLAB = 1e-3
# pieces the cut leaves apart from the part up to this (mm3) are crumbs of the wedge, taken
# away with it; a larger one means the cut would split the part
_CRUMB_MM3 = 1.0
# cuts tried on one part, each without the tips that went wrong in the last (`trim_part`)
_TRIES = 4
# a piece cut off with less volume than this (mm3) is the booleans' rounding, not material
_NO_VOLUME_MM3 = 1e-6
# the tip is cut where the wedge is this much thicker than the feature: the ray thickness past
# the cut is then the feature or more after the float32 rounding of a part's faces
_MARGIN = 0.05
# the cut reaches this far outside the wedge's faces (mm): no face of the cut lies on one of the
# part's (a boolean leaves slivers there); far below a printed road, and outside nothing is cut
_OUTSIDE_MM = 0.02


@dataclass
class Trim:
    """What was cut off one part: volume, the area thinner than the feature before, where its
    thinnest place was."""

    part: str
    volume_mm3: float
    thin_area_mm2: float
    location_mm: list[float]
    note: str = ""  # why a part with thin places was left as it was

    def to_dict(self) -> dict:
        return {"part": self.part, "volume_mm3": round(self.volume_mm3, 3), "thin_area_mm2": round(self.thin_area_mm2, 2),
                "location_mm": self.location_mm, "note": self.note}


@dataclass
class Trimmed:
    parts: dict[str, TriMesh]  # a part with nothing cut: the same object
    removed: list[m3d.Manifold]  # what was cut off (the main body loses it too)
    trims: list[Trim] = field(default_factory=list)


def _thin_places(mesh: TriMesh, distance: MeshDistance, cavity: MeshDistance, feature_mm: float
                 ) -> tuple[RaySamples, np.ndarray, float, np.ndarray]:
    """(ray starts thinner than the feature past a corner's road, where their rays leave the part,
    the area they stand for, the thinnest one's point), farther than the feature from the cast at
    both ends."""
    thin = sampled_thickness(mesh, distance, t_max=feature_mm).thin(mesh, feature_mm)
    ends = thin.points - thin.normals(mesh) * thin.thickness[:, None]
    far = _far_from(cavity, thin.points, ends, feature_mm)
    thin, ends = thin.take(far), ends[far]
    where = thin.points[np.argmin(thin.thickness)] if len(thin.points) else np.zeros(3)
    return thin, ends, float(thin.weights.sum()), where


def _far_from(cavity: MeshDistance, starts: np.ndarray, ends: np.ndarray, mm: float) -> np.ndarray:
    """Which rays (from `starts` to `ends`) are farther than `mm` from the cast at both ends."""
    far = np.ones(len(starts), dtype=bool)
    for points in (starts, ends):
        far &= ~np.isfinite(cavity.query(points, upper_bound=mm)[0])
    return far


def _face_planes(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray]:
    """Each face's plane: unit outward normal n and offset d (n . x = d on it)."""
    normals = mesh.face_normals()
    return normals, np.einsum("ij,ij->i", normals, mesh.vertices[mesh.faces[:, 0]])


def _below(lo: np.ndarray, hi: np.ndarray, planes: list[tuple[np.ndarray, float]]) -> m3d.Manifold:
    """The box [lo, hi] on the inner side of each plane (outward normal n, offset d), reaching
    `_OUTSIDE_MM` past it."""
    solid = m3d.Manifold.cube(tuple(float(x) for x in hi - lo)).translate(tuple(float(x) for x in lo))
    for n, d in planes:
        solid = solid.trim_by_plane(tuple(-n), -float(d + _OUTSIDE_MM))
    return solid


def _tips(mesh: TriMesh, thin: RaySamples, ends: np.ndarray, feature_mm: float) -> list[m3d.Manifold]:
    """The solids to take off at the thin ray starts `thin` (their rays leave at `ends`): for
    each pair of faces a ray runs between and each block (`_BLOCK_MM`), the tip of the wedge the
    faces' planes make where it is thinner than the feature (module docstring), in the box of
    those rays grown by the tip's reach.
    With outward normals n1, n2 and a point's depths below the two planes h1, h2, the wedge is
    h1, h2 >= 0; a ray from face 1 at h2 crosses it in h2 / cos(a) (cos a = -n1 . n2), so the
    tip to cut is h1 + h2 < the feature times cos(a): a plane square to n1 + n2, the wedge's
    middle. For parallel faces (n1 = -n2) h1 + h2 is the slab's thickness, and the piece cut
    lies within the two faces' box too."""
    normals, offsets = _face_planes(mesh)
    block = np.floor(thin.points / _BLOCK_MM).astype(np.int64)
    keys, of_tip = np.unique(np.column_stack([thin.faces, thin.exits, block]), axis=0, return_inverse=True)
    of_tip = of_tip.ravel()
    # the rays are a sample apart, and start a road from a wedge's edge (`beyond_corner`): its
    # tip reaches that far past them; a slab's no farther than its faces: past them, where it
    # joins a thicker piece, the cut would be a notch in that piece
    reach = ROAD_OF_FEATURE * feature_mm + SAMPLE_MM
    tips = []
    for k, (a, b) in enumerate(keys[:, :2]):
        n1, n2 = normals[a], normals[b]
        cos_a = -float(n1 @ n2)
        if cos_a <= 0.0:
            continue  # faces turned 90 deg or more apart make no wedge: a fin, left as it is
        width = feature_mm * cos_a * (1.0 + _MARGIN)
        middle = n1 + n2
        along = float(np.linalg.norm(middle))
        rays = np.vstack([thin.points[of_tip == k], ends[of_tip == k]])
        lo, hi = rays.min(axis=0) - reach, rays.max(axis=0) + reach
        if along < _SLAB:
            if offsets[a] + offsets[b] >= width:
                continue  # a slab as thick as the feature
            faces = mesh.triangles[[a, b]].reshape(-1, 3)
            lo, hi = np.maximum(lo, faces.min(axis=0)), np.minimum(hi, faces.max(axis=0))
            if np.any(hi <= lo):
                continue
        tip = _below(lo, hi, [(n1, offsets[a]), (n2, offsets[b])])
        if along >= _SLAB:
            tip = tip.trim_by_plane(tuple(middle / along), float(offsets[a] + offsets[b] - width) / along)
        if not tip.is_empty():
            tips.append(tip)
    return tips


def _walls_between(boxes: list[tuple[np.ndarray, np.ndarray]], feature_mm: float) -> bool:
    """Whether two of the tips' boxes (lo, hi) face each other across a gap thinner than the
    feature (and overlap across it): where the part between them may stay as a wall."""
    if len(boxes) < 2:
        return False
    lo, hi = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
    i, j = np.triu_indices(len(boxes), 1)
    gap = np.maximum(lo[j] - hi[i], lo[i] - hi[j])  # per axis: > 0 apart, < 0 overlapping
    apart = (gap > 0.0) & (gap < feature_mm)
    overlap = gap <= 0.0
    return bool(np.any(apart & (overlap.sum(axis=1, keepdims=True) == 2)))


def _without_walls(kept: m3d.Manifold, before: MeshDistance, feature_mm: float) -> m3d.Manifold:
    """`kept` (the part less its tips) less the walls thinner than the feature left between two
    tips: where the boxes of two tips nearly meet, the part between their faces stays as a wall
    (on sample seed 3 at 100k, 0.002 mm thick). A wall is a slab both of whose faces are the cut's
    (farther than `_OUTSIDE_MM` from the part as it was, `before`); it goes, between its two
    faces' planes within their box."""
    mesh = TriMesh.from_manifold(kept)
    normals, offsets = _face_planes(mesh)
    centroids = mesh.triangles.mean(axis=1)
    new = np.flatnonzero(~np.isfinite(before.query(centroids, upper_bound=_OUTSIDE_MM)[0]))
    if not len(new):
        return kept
    # one ray from each of the cut's faces: a wall's faces are whole faces of the tips' boxes
    t, exits = MeshDistance(mesh).first_hits(centroids[new], -normals[new], t_max=feature_mm, t_min=1e-6, skip=new)
    fresh = np.zeros(mesh.n_faces, dtype=bool)
    fresh[new] = True
    hit = (exits >= 0) & np.isfinite(t)
    starts, exits = new[hit], exits[hit]
    wall = fresh[exits] & (np.linalg.norm(normals[starts] + normals[exits], axis=1) < _SLAB)
    starts, exits = starts[wall], exits[wall]
    if not len(starts):
        return kept
    walls = []
    for a, b in sorted({(int(a), int(b)) for a, b in zip(starts, exits)}):
        faces = mesh.triangles[[a, b]].reshape(-1, 3)
        # no farther than the two faces: the wall's ends are the part's
        walls.append(_below(faces.min(axis=0), faces.max(axis=0), [(normals[a], offsets[a]), (normals[b], offsets[b])]))
    return max((kept - m3d.Manifold.batch_boolean(walls, m3d.OpType.Add)).decompose(), key=lambda x: x.volume())


def trim_part(name: str, mesh: TriMesh, cavity: MeshDistance, feature_mm: float
              ) -> tuple[TriMesh, m3d.Manifold | None, Trim | None]:
    """`mesh` less its knife edges away from the cast (module docstring): (the part, what was
    cut off or None, the record or None if it has no thin place there).

    Nothing cut off may come within the feature (less the rays' spacing, `SAMPLE_MM`) of the
    cast, so the pocket it leaves is sealed from the cavity by the parts around it; and the part
    must stay one piece. A wedge whose edge runs into the cast breaks the first (its tip kept by
    the cast is left standing apart, a crumb): the tips that reach where a cut came near the
    cast, or next to a piece left apart, are not cut, and the rest is cut again, `_TRIES` times
    at most; then the part is left as it is."""
    checkpoint()
    distance = MeshDistance(mesh)
    thin, ends, area, where = _thin_places(mesh, distance, cavity, feature_mm)
    if not len(thin.points):
        return mesh, None, None
    location = np.round(where, 2).tolist()
    solid = mesh.to_manifold()
    tips = _tips(mesh, thin, ends, feature_mm)
    for _ in range(_TRIES):
        checkpoint()
        if not tips:
            break
        pieces = sorted((solid - m3d.Manifold.batch_boolean(tips, m3d.OpType.Add)).decompose(), key=lambda x: -x.volume())
        kept = pieces[0]
        removed = solid - kept
        # where what is cut off comes near the cast (a piece of no volume is the booleans'
        # rounding where a cut face meets one of the part's), and the part's pieces left apart
        near = [v[np.isfinite(cavity.query(v, upper_bound=feature_mm - SAMPLE_MM)[0])]
                for v in (TriMesh.from_manifold(r).vertices for r in removed.decompose() if r.volume() > _NO_VOLUME_MM3)]
        near = np.vstack(near) if near else np.zeros((0, 3))
        apart = [solid_box(x) for x in pieces[1:] if x.volume() > _CRUMB_MM3]
        boxes = [solid_box(t) for t in tips]
        guilty = {i for i, (lo, hi) in enumerate(boxes)
                  if np.any(np.all((near >= lo - SAMPLE_MM) & (near <= hi + SAMPLE_MM), axis=1))
                  or any(boxes_near((lo, hi), b, SAMPLE_MM) for b in apart)}
        if not guilty:
            if _walls_between(boxes, feature_mm):
                kept = _without_walls(kept, distance, feature_mm)
                removed = solid - kept
            return TriMesh.from_manifold(kept), removed, Trim(name, solid.volume() - kept.volume(), area, location)
        tips = [t for i, t in enumerate(tips) if i not in guilty]
    return mesh, None, Trim(name, 0.0, area, location,
                            "left as it is: cutting its thin places would come by the cast or split it")


def trim_parts(parts: dict[str, TriMesh], cavity: MeshDistance, feature_mm: float, memo: dict | None = None
               ) -> Trimmed:
    """Each part trimmed (`trim_part`); `memo` (the caller's, by part content) keeps a part's
    answer for a later run in which it is the same (a plane edit elsewhere)."""
    from moldtools.core.steps.s10_refine import AssessmentCache  # s10_refine imports the params

    memo = {} if memo is None else memo
    known, now = memo.get("trims", {}), {}
    out = Trimmed({}, [])
    for name, mesh in parts.items():
        key = (name, AssessmentCache.digest(mesh), feature_mm)
        got = known.get(key) or (trim_part(name, mesh, cavity, feature_mm) if feature_mm > 0.0 else (mesh, None, None))
        now[key] = got
        out.parts[name] = got[0]
        if got[1] is not None:
            out.removed.append(got[1])
        if got[2] is not None:
            out.trims.append(got[2])
    memo["trims"] = now  # this run's only: an edit loop does not grow it
    return out


def trim_notes(trims: list[Trim]) -> list[str]:
    """One line for the knife edges cut off, one for each part left as it was."""
    cut = [t for t in trims if t.volume_mm3 > 0.0]
    lines = []
    if cut:
        lines.append(f"knife edges: {len(cut)} part(s) had places thinner than the printer makes away from the "
                     f"cast, cut off ({sum(t.volume_mm3 for t in cut):.1f} mm3 in all): "
                     + ", ".join(f"{t.part} {t.volume_mm3:.1f} mm3 ({t.thin_area_mm2:.1f} mm2 thin)" for t in cut))
    lines += [f"knife edges: part {t.part} {t.note}" for t in trims if t.note]
    return lines
