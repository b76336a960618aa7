"""The TBT part (paper 2.2): gross shape, complete lumen and the silicone piece.

- The trachea top is cut square: the plane P is perpendicular to the main frame's +z (the
  trachea axis of paper 4.2, the axis the mold body, the core plate and the casting are
  aligned with) at the highest height where the lumen's cross-section is still whole (the
  lowest, over 10 deg sectors around the trachea, of the wall's top, less 0.1 mm). A lumen
  cut square to +z loses the 0.1 mm; the sample, cut square to its trachea's tangent 2-3 deg
  off +z, 0.5-0.9 mm; LIDC0066 x 0.6, whose CT top slice is ~16 deg off +z, 3.0 mm. The lumen
  above P is dropped: it cannot be flush with a disk perpendicular to the trachea.
- offset = the cut lumen offset outwards by the wall (`offset_surface`).
- disk = the connection disk: a cylinder on the frame's +z axis, centred on the cut's
  cross-section, its top face in P, `disk_thickness_mm` thick, going down.
- gross = (offset ∪ disk) trimmed at P: the offset closes over the cut by one wall; trimming
  leaves a flat top, so the core plate sits flat on the disk (paper 3.4, Fig. 9). The disk
  enters the union 1 mm taller, so that the trim alone makes the top face.
- complete lumen = cut lumen ∪ loft: the cut's cross-section (taken 0.02 mm below P, so the
  union overlaps in volume and fuses into one solid) extruded `loft_mm` above P.
- part = gross − complete lumen: the silicone piece, open at the top through the disk.

Why the disk axis is the frame's +z and not the trachea's tangent near its top: the body box,
its core plate pocket and the casting direction are all aligned with +z; a disk tilted
against them leaves a wedge of mold between the disk top and the plate and can leave the
loft short of the plate (the core in two pieces). The tangent's angle to +z is reported as
`top_tilt_deg` (LIDC0066 at 0.6: ~20 deg, mostly out of the main plane).

Everything is built in the main frame's local coordinates with manifold3d and transformed
back to world coordinates once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.steps.s02_main_plane import MainFrame, brep_to_world
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.offset import offset_surface
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.geometry.tree import CenterlineTree

# The cut plane sits this far below the lowest top of the trachea wall (whole section).
_CUT_CLEARANCE_MM = 0.1
# The loft starts this far inside the lumen so that the union overlaps in volume.
_LOFT_OVERLAP_MM = 0.02
# Faces whose normal is within 60 deg of perpendicular to +z count as the trachea wall.
_WALL_NZ = 0.5
_SECTORS = 36
# Chord error of the disk's polygon.
_DISK_CHORD_MM = 0.01
# Length of trachea centerline whose direction is the tangent near the top.
_TOP_TANGENT_MM = 15.0


@dataclass
class TBTParams:
    """Wall, connection disk and loft.

    disk_diameter_mm: the locking system fixes it (paper 2.2 gives no figure). 30 mm leaves
    an ~8 mm flange around a child's trachea (inner diameter 8-10 mm, outer 12-14 mm with
    2 mm walls) and still covers an adult one (outer ~20-24 mm)."""

    disk_thickness_mm: float = 5.0
    disk_diameter_mm: float = 30.0
    loft_mm: float = 5.0
    offset_voxel_mm: float | None = None  # grid of the wall offset; None: offset_surface's default

    def validate(self) -> None:
        check_numbers(self, "TBT", positive=("disk_thickness_mm", "disk_diameter_mm", "loft_mm", "offset_voxel_mm"))


@dataclass
class TBTResult:
    """TBT solids in world coordinates, and where the top is."""

    lumen: TriMesh  # the lumen cut square at the trachea top
    offset: TriMesh  # lumen offset outwards by the wall
    disk: TriMesh
    gross: TriMesh  # (offset ∪ disk) trimmed at the top plane
    complete_lumen: TriMesh  # lumen ∪ loft
    part: TriMesh  # gross − complete lumen (the silicone piece)
    top_point: np.ndarray  # centre of the cut's cross-section, in the top plane (world)
    top_axis: np.ndarray  # unit, up: the disk axis = the frame's +z (world)
    top_radius_mm: float  # largest distance from top_point to the cut's outline
    top_trim_mm: float  # how much of the lumen's top was cut off (at its highest point)
    top_tilt_deg: float  # angle between the trachea's tangent near the top and top_axis
    params: TBTParams
    wall: WallParams  # the wall the offset was made with
    warnings: list[str] = field(default_factory=list)
    # each change made to the cast after the offset (paper 5: the procedure never alters the
    # cavity, so each is reported): a dict of kind, volume_mm3, thickness_mm, location_mm, why
    cast_changes: list[dict] = field(default_factory=list)
    # The same solids as manifold3d objects (keys: the field names above): later booleans
    # skip the mesh -> manifold conversion (~0.3-1 s per 200k triangles here) and keep
    # double precision (a TriMesh round trip rounds to float32: ~3e-5 mm at 300 mm).
    solids: dict[str, m3d.Manifold] = field(default_factory=dict, repr=False, compare=False)

    @property
    def loft_top(self) -> np.ndarray:
        """Centre of the loft's top face (world)."""
        return self.top_point + self.params.loft_mm * self.top_axis


def _checked(solid: m3d.Manifold, what: str) -> m3d.Manifold:
    if solid.status() != m3d.Error.NoError or solid.is_empty():
        raise GeometryError(f"TBT: the {what} is not a valid solid ({solid.status()})")
    return solid


def _wall_top_height(tri: np.ndarray, centre_xy: np.ndarray, search_mm: float) -> float:
    """Lowest, over angular sectors around the trachea, of the highest trachea-wall point:
    below it every cross-section of the trachea is whole. `tri`: (m, 3, 3) local corners of
    the faces near the top."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = np.cross(e1, e2)
    nz = n[:, 2] / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    rel = tri.mean(axis=1)[:, :2] - centre_xy
    near = (np.abs(nz) < _WALL_NZ) & (np.hypot(rel[:, 0], rel[:, 1]) < search_mm)
    sector = ((np.arctan2(rel[near, 1], rel[near, 0]) + np.pi) / (2 * np.pi) * _SECTORS).astype(int)
    sector = np.minimum(sector, _SECTORS - 1)
    tops = np.full(_SECTORS, -np.inf)
    np.maximum.at(tops, sector, tri[near][:, :, 2].max(axis=1))
    if not np.isfinite(tops).all():
        raise GeometryError("TBT: no trachea wall all around the lumen's top within half the "
                            "trachea's length: the lumen's top is not a cut trachea")
    return float(tops.min())


def _section_centre(section: m3d.CrossSection) -> tuple[np.ndarray, float]:
    """Area centroid of a cross-section and the largest distance from it to the outline."""
    polys = [np.asarray(p, dtype=np.float64) for p in section.to_polygons()]
    area = 0.0
    moment = np.zeros(2)
    for p in polys:
        q = np.roll(p, -1, axis=0)
        cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        area += cross.sum() / 2
        moment += ((p + q) * cross[:, None]).sum(axis=0) / 6
    if not area > 0:
        raise GeometryError("TBT: the lumen has no cross-section at the trachea top")
    centre = moment / area
    radius = max(float(np.linalg.norm(p - centre, axis=1).max()) for p in polys)
    return centre, radius


def _trachea_head(tree: CenterlineTree, frame: MainFrame) -> tuple[np.ndarray, np.ndarray]:
    """Mean point and upward unit direction (local) of the trachea's first 15 mm."""
    pts = frame.to_local(tree.root_branch.points)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    k = min(max(int(np.searchsorted(arc, _TOP_TANGENT_MM)), 1), len(pts) - 1)
    head = pts[: k + 1]
    mean = head.mean(axis=0)
    d = np.linalg.svd(head - mean, full_matrices=False)[2][0]
    return mean, (d if d[2] >= 0 else -d)


def build_tbt(lumen: TriMesh, tree: CenterlineTree, frame: MainFrame,
              params: TBTParams = TBTParams(), wall: WallParams = WallParams()) -> TBTResult:
    """Gross shape, complete lumen and TBT part of a closed lumen (world coordinates, mm)."""
    params.validate()
    wall.validate()
    try:
        lumen_m = lumen.to_manifold().transform(frame.world_to_local()[:3, :])
    except ValueError as exc:
        raise GeometryError(f"TBT: the lumen is not a closed manifold solid ({exc})") from exc
    v = frame.to_local(lumen.vertices)
    h_top = float(v[:, 2].max())
    # only faces within half the trachea's length of the top can be the trachea's top
    high = v[:, 2] > h_top - 0.5 * tree.root_branch.length_mm
    tri = v[lumen.faces[high[lumen.faces].any(axis=1)]]

    # The trachea's axis near the top, extended up to the lumen's top, is inside the cut's
    # section; a second pass centres the sectors on the section's centroid.
    head_mean, head_dir = _trachea_head(tree, frame)
    if head_dir[2] < 0.5:
        raise GeometryError("TBT: the trachea's upper end runs more than 60 deg off the main "
                            "frame's trachea axis; the centerline's root is not the trachea top")
    centre_xy = (head_mean + head_dir * (h_top - head_mean[2]) / head_dir[2])[:2]
    band = v[v[:, 2] > h_top - 1.0, :2]
    search = 2.0 * float(np.linalg.norm(band - centre_xy, axis=1).max()) + 2.0
    h_cut = _wall_top_height(tri, centre_xy, search) - _CUT_CLEARANCE_MM
    centre_xy, _ = _section_centre(lumen_m.slice(h_cut))
    h_cut = _wall_top_height(tri, centre_xy, search) - _CUT_CLEARANCE_MM

    cut_m = _checked(lumen_m.trim_by_plane((0.0, 0.0, -1.0), -h_cut), "cut lumen")
    section = cut_m.slice(h_cut - _LOFT_OVERLAP_MM)
    centre, top_radius = _section_centre(section)
    disk_r = params.disk_diameter_mm / 2
    if disk_r <= top_radius + wall.wall_mm:
        need = 2 * (top_radius + wall.wall_mm)
        raise InputError(
            f"the connection disk ({params.disk_diameter_mm:g} mm) does not cover the trachea's "
            f"outer wall at the top ({need:.1f} mm across)",
            fix=f"give a disk diameter larger than {need:.1f} mm (disk_diameter_mm)")

    segments = max(64, 4 * math.ceil(math.pi / math.acos(1 - _DISK_CHORD_MM / disk_r) / 4))
    disk_bottom = (float(centre[0]), float(centre[1]), h_cut - params.disk_thickness_mm)
    disk_m = m3d.Manifold.cylinder(params.disk_thickness_mm, disk_r, disk_r, segments).translate(disk_bottom)
    # merged 1 mm taller and trimmed with the offset: the top face comes from the trim alone
    # (a disk top a rounding error off the trim plane would leave slivers)
    tall_disk_m = m3d.Manifold.cylinder(params.disk_thickness_mm + 1.0, disk_r, disk_r, segments
                                        ).translate(disk_bottom)
    loft_m = m3d.Manifold.extrude(section, params.loft_mm + _LOFT_OVERLAP_MM).translate(
        (0.0, 0.0, h_cut - _LOFT_OVERLAP_MM))
    complete_m = _checked(cut_m + loft_m, "complete lumen")

    cut_mesh = TriMesh.from_manifold(cut_m)
    try:
        offset_m = offset_surface(cut_mesh, wall.wall_mm, params.offset_voxel_mm).to_manifold()
    except ValueError as exc:
        raise GeometryError(f"TBT: the lumen's offset is not a closed manifold solid ({exc})") from exc
    gross_m = _checked((offset_m + tall_disk_m).trim_by_plane((0.0, 0.0, -1.0), -h_cut), "gross shape")
    part_m = _checked(gross_m - complete_m, "TBT part")

    to_world = frame.local_to_world()[:3, :]
    solids = {name: solid.transform(to_world) for name, solid in (
        ("lumen", cut_m), ("offset", offset_m), ("disk", disk_m), ("gross", gross_m),
        ("complete_lumen", complete_m), ("part", part_m))}
    meshes = {name: TriMesh.from_manifold(solid) for name, solid in solids.items()}

    tilt = float(np.degrees(np.arccos(min(head_dir[2], 1.0))))
    warnings = []
    if h_top - h_cut > 1.0:
        warnings.append(f"the trachea top was cut square to the trachea axis: {h_top - h_cut:.1f} mm "
                        "of the lumen's oblique top removed")
    if tilt > 15.0:
        warnings.append(f"the trachea near its top runs {tilt:.0f} deg off the disk axis "
                        "(the main frame's trachea axis)")
    return TBTResult(
        **meshes,
        top_point=frame.to_world(np.array([centre[0], centre[1], h_cut])),
        top_axis=frame.axis(2),
        top_radius_mm=top_radius,
        top_trim_mm=h_top - h_cut,
        top_tilt_deg=tilt,
        params=params,
        wall=wall,
        warnings=warnings,
        solids=solids,
    )


def disk_brep(tbt: TBTResult, frame: MainFrame):
    """The connection disk as an exact B-rep (a cadquery Solid, world mm): the cylinder
    `build_tbt` makes as a polygon, its top face in the top plane P, centred on `top_point`."""
    import cadquery as cq

    top = frame.to_local(tbt.top_point)
    r, t = tbt.params.disk_diameter_mm / 2, tbt.params.disk_thickness_mm
    disk = cq.Solid.makeCylinder(r, t, cq.Vector(float(top[0]), float(top[1]), float(top[2] - t)), cq.Vector(0, 0, 1))
    return brep_to_world(disk, frame)
