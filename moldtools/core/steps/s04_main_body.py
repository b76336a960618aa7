"""The main body (paper 3.2.2, 4.2) and the core plate's gross shape (paper 3.4).

The box is axis-aligned in the main frame. Paper Eq. 3 pads the centerline's bounding box by
5 mm, which the tube itself overruns (lumen radius + wall > 5 mm in the trachea); here the
box pads the TBT gross shape (offset lumen ∪ connection disk) by `margin_mm` on the sides,
the front, the back and the bottom.

The top is set by the core instead: the core plate's gross shape is the body's upper face
(local +z) inset by `plate_inset_mm`, extruded `plate_thickness_mm` down into the box, and
its bottom face lies on the disk's top face (the TBT's flat top), so the box's top is the
disk top + `plate_thickness_mm`. (The plate reaches 1 um into the disk and stands 1 um
proud of the box, so that its faces never coincide with the disk's or the loft's top.) That way the plate forms the disk's top face, the pouring
basin cut later into the plate opens straight into the disk's cavity (paper 3.4, Fig. 9),
and the complete lumen's loft, `loft_mm` above the disk top, reaches into the plate: the
core (complete lumen ∪ plate) is one solid. Both are checked here.

body = box − plate gross shape − TBT gross shape.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import manifold3d as m3d
import numpy as np

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.params import check_numbers
from moldtools.core.steps.s03_tbt_part import TBTResult

# The plate reaches this far into the disk's top face and stands this far proud of the box,
# so that none of its faces coincides with the cavity's top (body = box − plate − gross) or
# with the loft's top (core = complete lumen ∪ plate, flush when loft_mm equals
# plate_thickness_mm): coplanar faces of separate solids, a rounding error apart, leave films
# and slivers in a boolean.
_PLATE_OVERLAP_MM = 1e-3


@dataclass
class BodyParams:
    """Margin around the TBT gross shape and the core plate's size."""

    margin_mm: float = 5.0
    plate_thickness_mm: float = 5.0
    plate_inset_mm: float = 5.0
    # the pocket's rim is a mold part of its own (s08 `split_rims`), cut this far under the
    # pocket's floor: as thick as the silicone's wall, the thinnest layer the design prints
    # anyway, so the rim's floor under the plate is not the weakest place of the mold
    rim_depth_mm: float = 2.0
    # the box's twelve outer edges are chamfered this much at 45 deg (paper 3.3.2: 0.5 mm x 45
    # deg on convex edges), so every part's outside edges are; 0: sharp
    chamfer_mm: float = 0.5

    def validate(self) -> None:
        check_numbers(self, "main body", positive=("margin_mm", "plate_thickness_mm", "plate_inset_mm",
                                                    "rim_depth_mm"))
        if not 0.0 <= self.chamfer_mm < min(self.margin_mm, self.plate_inset_mm):
            raise InputError(f"main body: chamfer_mm {self.chamfer_mm:g} must be >= 0 and below the margin "
                             f"({self.margin_mm:g} mm) and the plate inset ({self.plate_inset_mm:g} mm)",
                             fix="give a chamfer of 0.5 mm (the paper's) or 0 for sharp edges")


# the name suffix of the parts cut off as the rim of the plate's pocket ("A_rim", "B_rim")
RIM = "_rim"


@dataclass
class BodyResult:
    """Main body solids (world coordinates) and the box bounds in the main frame."""

    box: TriMesh
    plate_gross: TriMesh  # the core plate's gross shape
    body: TriMesh  # box − plate gross − TBT gross
    local_min: np.ndarray  # (3,) box corner in the main frame
    local_max: np.ndarray  # (3,)
    # the same solids as double-precision manifold3d objects (see TBTResult.solids)
    solids: dict[str, m3d.Manifold] = field(default_factory=dict, repr=False, compare=False)

    def solid(self, name: str) -> m3d.Manifold:
        """The manifold3d solid of the mesh field `name` ("box", "plate_gross", "body"): the
        one kept, else made from the mesh."""
        return self.solids.get(name) or getattr(self, name).to_manifold()


def body_without(body: BodyResult, cutters: list[m3d.Manifold]) -> BodyResult:
    """The main body with holes made in the mold after the split (bolt holes, vents) taken out
    of its box and of the body solid, so that parts + cavity still fill it (check (a))."""
    if not cutters:
        return body
    cut = m3d.Manifold.batch_boolean(cutters, m3d.OpType.Add)
    solids = {"box": body.solid("box"), "body": body.solid("body")}
    solids = {name: solid - cut for name, solid in solids.items()}
    return replace(body, box=TriMesh.from_manifold(solids["box"]), body=TriMesh.from_manifold(solids["body"]),
                   solids={**body.solids, **solids})


def _local_box(lo: np.ndarray, hi: np.ndarray, to_world: np.ndarray, chamfer_mm: float = 0.0) -> m3d.Manifold:
    """The box lo-hi of the main frame in world coordinates; with `chamfer_mm`, its edges cut
    at 45 deg that far along both faces (the hull of the six faces, each inset by it at its
    edges: 6 faces, 12 chamfers, 8 corner triangles)."""
    if chamfer_mm <= 0.0:
        size = tuple(float(s) for s in hi - lo)
        return m3d.Manifold.cube(size).translate(tuple(float(c) for c in lo)).transform(to_world[:3, :])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    inward = np.where(corners == lo, 1.0, -1.0) * chamfer_mm
    points = np.vstack([corners + (1.0 - np.eye(3)[k]) * inward for k in range(3)])  # on the face across k
    return m3d.Manifold.hull_points(points).transform(to_world[:3, :])


def build_main_body(tbt: TBTResult, frame: MainFrame, params: BodyParams = BodyParams()) -> BodyResult:
    """Box around the TBT gross shape with the core plate pocket and the cavity cut out."""
    params.validate()
    gross_local = frame.to_local(tbt.gross.vertices)
    lo, hi = gross_local.min(axis=0), gross_local.max(axis=0)
    top = frame.to_local(tbt.top_point)  # centre of the disk's top face
    if np.linalg.norm(np.cross(tbt.top_axis, frame.axis(2))) > 1e-9 or hi[2] > top[2] + 1e-3:
        raise GeometryError("main body: the TBT was built in another main frame (its top is "
                            "not square to this frame's +z)")
    m = params.margin_mm
    local_min = lo - m
    local_max = np.array([hi[0] + m, hi[1] + m, top[2] + params.plate_thickness_mm])

    inset = params.plate_inset_mm
    plate_lo = np.array([local_min[0] + inset, local_min[1] + inset,
                         local_max[2] - params.plate_thickness_mm - _PLATE_OVERLAP_MM])
    plate_hi = np.array([local_max[0] - inset, local_max[1] - inset, local_max[2] + _PLATE_OVERLAP_MM])
    if np.any(plate_hi[:2] <= plate_lo[:2]):
        raise InputError(f"the core plate inset ({inset:g} mm) leaves no plate on a "
                         f"{local_max[0] - local_min[0]:.1f} x {local_max[1] - local_min[1]:.1f} mm body",
                         fix="give a smaller plate_inset_mm")

    # The core is one piece when the plate sits on the disk top and covers the opening:
    # the loft (in the opening, `loft_mm` up from the disk top) then runs into the plate.
    r = tbt.top_radius_mm
    if np.any(top[:2] - r < plate_lo[:2]) or np.any(top[:2] + r > plate_hi[:2]):
        raise InputError(
            f"the core plate (inset {inset:g} mm) does not cover the trachea's opening: the "
            "core's loft would run into the mold", fix="give a plate_inset_mm no larger than margin_mm")

    to_world = frame.local_to_world()
    box_m = _local_box(local_min, local_max, to_world, params.chamfer_mm)
    plate_m = _local_box(plate_lo, plate_hi, to_world)
    # the pocket is cut with a plate standing 1 mm proud of the box: no coinciding faces there
    pocket_m = _local_box(plate_lo, plate_hi + [0.0, 0.0, 1.0], to_world)
    gross_m = tbt.solids.get("gross")
    if gross_m is None:
        try:
            gross_m = tbt.gross.to_manifold()
        except ValueError as exc:
            raise GeometryError(f"main body: the TBT gross shape is not a closed solid ({exc})") from exc
    body_m = box_m - m3d.Manifold.batch_boolean([pocket_m, gross_m], m3d.OpType.Add)
    if body_m.status() != m3d.Error.NoError or body_m.is_empty():
        raise GeometryError(f"main body: the box minus plate and cavity is not a valid solid ({body_m.status()})")
    return BodyResult(
        box=TriMesh.from_manifold(box_m),
        plate_gross=TriMesh.from_manifold(plate_m),
        body=TriMesh.from_manifold(body_m),
        local_min=local_min,
        local_max=local_max,
        solids={"box": box_m, "plate_gross": plate_m, "body": body_m},
    )
