"""Knife edges trimmed off the parts away from the cast (issue 9 finishing, paper 5).

Where two cutting planes, or a plane and the box's side, meet at an acute angle, the part on
the acute side ends in a wedge thinner than the printer makes (`min_mold_feature_mm`): on the
sample at 50k, all 9 parts had one, down to 0.04 mm, over up to 200 mm2. A wedge that thin prints
ragged and breaks off when the part is pulled or bolted; a broken-off tip left in the mold is a
flaw in the next cast. A technician files such edges off; here they are cut off before the
parts are printed.

What is cut is the part less its opening by a ball of the feature's diameter (the part's
places through which such a ball cannot roll), only near where a ray across the part is
shorter than the feature farther than a road from a corner (`thickness.beyond_corner`), and
never within the feature of the cast's space: the cast stays the TBT part, and silicone cannot reach the trimmed place (it
is a notch in the mold's outside, or a pocket between two parts that the parting faces around
it seal from the cavity). Where the ball rolls, a ray from the new faces crosses it, at least
the feature wide. Only material is taken away, so a part that came off still comes off and
no two parts overlap; the main body loses the same volume, so parts and cast still fill it.

The opening is computed on a grid (`_GRID_MM`) in blocks around the thin places only, and
meshed by marching cubes. The grid leaves lips a few 0.1 mm thin where the cut meets a face
tangentially or ends (measured on the sample: 61 of 751 mm2 stay thin away from the cast). A
block whose cut would split the part (a thin neck between two thick pieces) or come near the
cast is cut farther from it, then not at all (`trim_part`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np
from scipy import ndimage

from moldtools.core.cancel import checkpoint
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.thickness import sampled_thickness
from moldtools.core.steps.s13_assembly import boxes_near, solid_box

# grid of the opening: a quarter of the default feature (1 mm); the rolled ball's surface is
# found to about half of it, a printed layer on the Fortus 450mc (0.127 mm). 0.2 mm took 1.6x
# the time on the sample and left about as much thin
_GRID_MM = 0.25
# thin places are grouped into cubes this wide, each opened on a grid of its own: a wedge
# along a long diagonal edge then costs its length, not the volume of its bounding box
_BLOCK_MM = 8.0
# pieces the cut leaves apart from the part up to this (mm3) are crumbs of the wedge, taken
# away with it; a larger one means the cut would split the part
_CRUMB_MM3 = 1.0
# cuts tried on one part, each keeping farther from the cast (`trim_part`): a wedge of 15 deg
# or more whose edge runs into the cast is 1.5 mm thick (the ball) within 4 mm of it
_TRIES = 4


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
                 ) -> tuple[np.ndarray, float, np.ndarray]:
    """(ray starts thinner than the feature past a corner's road, the area they stand for, the
    thinnest one's point) farther than the feature from the cast, at both ends."""
    thin = sampled_thickness(mesh, distance, t_max=feature_mm).thin(mesh, feature_mm)
    exits = thin.points - thin.normals(mesh) * thin.thickness[:, None]
    far = np.ones(len(thin.points), dtype=bool)
    for ends in (thin.points, exits):
        far &= ~np.isfinite(cavity.query(ends, upper_bound=feature_mm)[0])
    thin = thin.take(far)
    where = thin.points[np.argmin(thin.thickness)] if len(thin.points) else np.zeros(3)
    return thin.points, float(thin.weights.sum()), where


def _far_sides(distance: MeshDistance, grid: np.ndarray, shape: tuple[int, int, int], known: np.ndarray,
               r: float) -> tuple[np.ndarray, np.ndarray]:
    """Of the `known` grid points, (those inside the part, those outside it) farther than `r`
    from its surface: the far points form regions the band within `r` of the surface
    separates, each wholly inside or outside; one signed query per region says which."""
    far = np.zeros(len(grid), dtype=bool)
    far[known] = ~np.isfinite(distance.query(grid[known], upper_bound=r)[0])
    labels, n = ndimage.label(far.reshape(shape))
    if n == 0:
        return far.reshape(shape), far.reshape(shape)
    first = ndimage.minimum_position(np.arange(labels.size).reshape(shape), labels, np.arange(1, n + 1))
    reps = grid[np.ravel_multi_index(np.array(first).T, shape)]
    side = np.concatenate([[0], np.where(distance.signed_distance(reps) < 0.0, 1, 2)])[labels]
    return side == 1, side == 2


def _cutter(points: np.ndarray, distance: MeshDistance, cavity: MeshDistance, feature_mm: float,
            clear_mm: float) -> m3d.Manifold | None:
    """The solid to take off near the thin ray starts `points` (one block): where a ball of the
    feature's diameter (plus a grid step, the grid's error) rolled inside the part does not
    reach, within the feature of a thin start, farther than `clear_mm` from the cast."""
    g = _GRID_MM
    r = 0.5 * feature_mm + g
    reach = feature_mm
    lo = points.min(axis=0) - reach - r - 3 * g
    hi = points.max(axis=0) + reach + r + 3 * g
    shape = tuple(int(k) for k in np.ceil((hi - lo) / g).astype(np.int64) + 1)
    axes = [lo[k] + g * np.arange(shape[k]) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # the distance to the thin starts, to the grid's step (it only bounds where the cut may go)
    marked = np.zeros(shape, dtype=bool)
    marked[tuple(np.round((points - lo) / g).astype(np.int64).T)] = True
    to_thin = ndimage.distance_transform_edt(~marked, sampling=g).ravel()
    near = to_thin < reach
    # the part is looked at only where the rolled ball can reach the points to cut; elsewhere
    # the grid counts as the ball's (its reach there ends outside `near`)
    known = to_thin < reach + r + g
    inside, outside = _far_sides(distance, grid, shape, known, r)
    eroded = inside | ~known.reshape(shape)
    # the rolled ball's reach (EDT to the eroded set's grid points), as a field: > 0 outside it
    opening = ndimage.distance_transform_edt(~eroded, sampling=g) - r
    to_cast = np.zeros(len(grid))
    to_cast[near] = cavity.query(grid[near], upper_bound=2.0 * clear_mm)[0]
    cast = clear_mm - np.minimum(to_cast, 2.0 * clear_mm)  # < 0 farther than clear_mm
    field = np.maximum(np.maximum(-opening, (np.minimum(to_thin, 2.0 * reach) - reach).reshape(shape)),
                       cast.reshape(shape))  # < 0: cut
    # not far outside the part: the cutter's faces there would be booleans' work for nothing
    field[outside] = np.maximum(field[outside], g)
    if field.min() >= 0.0:
        return None
    field[np.abs(field) < 1e-6 * g] = 1e-6 * g  # no sample on the level: no degenerate facets
    field[[0, -1], :, :] = field[:, [0, -1], :] = field[:, :, [0, -1]] = g  # closed at the grid's border
    from skimage.measure import marching_cubes

    verts, faces, _, _ = marching_cubes(field, 0.0, spacing=(g, g, g))
    mesh = TriMesh(verts + lo, faces)
    if mesh.volume() < 0.0:  # marching cubes winds by the field's gradient: make it outward
        mesh = TriMesh(mesh.vertices, faces[:, ::-1])
    return mesh.to_manifold()


def trim_part(name: str, mesh: TriMesh, cavity: MeshDistance, feature_mm: float
              ) -> tuple[TriMesh, m3d.Manifold | None, Trim | None]:
    """`mesh` less its knife edges away from the cast (module docstring): (the part, what was
    cut off or None, the record or None if it has no thin place there).

    Nothing cut off may come within the feature (less the grid's step) of the cast, so the
    pocket it leaves is sealed from the cavity by the parts around it; and the part must stay
    one piece. A wedge whose edge runs into the cast breaks the first (its tip kept by the cast
    is left standing apart, a crumb): the blocks whose cut made such a piece keep farther from
    the cast, by the ball's diameter each time, `_TRIES` times, and are then not cut at all."""
    checkpoint()
    distance = MeshDistance(mesh)
    points, area, where = _thin_places(mesh, distance, cavity, feature_mm)
    if not len(points):
        return mesh, None, None
    location = np.round(where, 2).tolist()
    solid = mesh.to_manifold()
    _, block = np.unique(np.floor(points / _BLOCK_MM).astype(np.int64), axis=0, return_inverse=True)
    block = block.ravel()
    clear = {k: feature_mm for k in range(block.max() + 1)}  # by block: how far from the cast it cuts
    tries = {k: 0 for k in clear}
    made: dict[tuple[int, float], m3d.Manifold | None] = {}
    while True:
        checkpoint()
        cutters = {}
        for k, c in clear.items():
            if (k, c) not in made:
                far = points[block == k]
                far = far[~np.isfinite(cavity.query(far, upper_bound=c)[0])]
                made[(k, c)] = _cutter(far, distance, cavity, feature_mm, c) if len(far) else None
            if made[(k, c)] is not None:
                cutters[k] = made[(k, c)]
        if not cutters:
            return mesh, None, Trim(name, 0.0, area, location, "left as it is: its thin places lie by the cast")
        pieces = sorted((solid - m3d.Manifold.batch_boolean(list(cutters.values()), m3d.OpType.Add)).decompose(),
                        key=lambda x: -x.volume())
        kept = pieces[0]
        removed = solid - kept
        # what was cut off, piece by piece: a piece by the cast, or a part's piece left apart
        bad = [solid_box(r) for r in removed.decompose()
               if np.isfinite(cavity.query(TriMesh.from_manifold(r).vertices,
                                           upper_bound=feature_mm - _GRID_MM)[0]).any()]
        bad += [solid_box(x) for x in pieces[1:] if x.volume() > _CRUMB_MM3]
        guilty = [k for k, c in cutters.items() if any(boxes_near(solid_box(c), b, _GRID_MM) for b in bad)]
        if not guilty:
            return TriMesh.from_manifold(kept), removed, Trim(name, solid.volume() - kept.volume(), area, location)
        for k in guilty:
            tries[k] += 1
            if tries[k] >= _TRIES:
                del clear[k]  # this block is not cut: its thin place stays (reported)
            else:
                clear[k] += feature_mm + 2.0 * _GRID_MM  # the rolled ball's diameter farther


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
