"""The core plate's pouring basin and the bolts that hold the plate on the mold (paper 3.4, Fig. 9).

Built in the main frame (local z = the trachea axis, up; the plate lies between the disk top
P and P + plate thickness), then moved to world coordinates:

- Basin: the silicone is poured through the plate into the connection disk's cavity, the
  annulus between the loft (the lumen's opening) and the disk's rim. The basin is that annulus
  cut through the plate, from `top_radius + basin_wall_mm` (a wall of plate around the loft,
  which carries the lumen) out to the disk radius (so no silicone lands on the mold's top) or
  a wall short of the plate's edge, whichever is nearer,
  less a bridge `basin_bridge_mm` wide along local +x that ties the plate's centre, and with
  it the lumen, to the rest of the plate: a C. It is never over the lumen, and poured silicone
  falls straight into the cast.
- Bolts: a hole near each of the plate's four corners, `bolt_edge_mm` in from both edges
  (a corner within reach of the disk, or over the cavity, takes none: warned), clearance
  `bolt_clearance_mm` through the plate, continued `bolt_depth_mm` into the mold parts below
  at the tap diameter `bolt_tap_mm` (the bolt cuts its thread in the printed part). A hole
  that would come nearer than the wall to the cavity is made shorter, and that is reported.

The cutters are manifold3d polygons fine enough (chord error 0.01 mm) to be exact for print.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import manifold3d as m3d
import numpy as np

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.solids import circle_segments
from moldtools.core.steps.s02_main_plane import MainFrame, brep_to_world
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.geometry.placement import point_text

# cutters stand this far beyond the faces they open, so no face of a cutter coincides with one
# of the solid it is cut from (coplanar faces leave films)
_PROUD_MM = 0.5


@dataclass
class Bolt:
    """One bolt: where its axis meets the plate's underside (world, mm), how deep its tapped
    hole goes into the parts, and the parts it enters."""

    at: np.ndarray
    depth_mm: float
    parts: list[str]
    note: str = ""

    def to_dict(self) -> dict:
        return {"at_mm": [round(float(c), 3) for c in self.at], "depth_mm": round(self.depth_mm, 3),
                "parts": list(self.parts), "note": self.note}


@dataclass
class PlateFeatures:
    """The basin and bolt cutters (world), and what they are."""

    basin: m3d.Manifold
    basin_radii_mm: tuple[float, float]
    basin_area_mm2: float
    plate_holes: m3d.Manifold
    bolts: list[Bolt]
    tap_holes: list[m3d.Manifold]
    warnings: list[str]

    def basin_dict(self) -> dict:
        return {"inner_radius_mm": round(self.basin_radii_mm[0], 3), "outer_radius_mm": round(self.basin_radii_mm[1], 3),
                "area_mm2": round(self.basin_area_mm2, 3)}


def plate_features(tbt: TBTResult, plate: TriMesh, frame: MainFrame, params) -> PlateFeatures:
    """Basin and bolt-hole cutters for the plate `plate` (its gross box) over the TBT's disk;
    `params`: the CoreParams fields basin_*, bolt_*. InputError when they do not fit."""
    local = frame.to_local(plate.vertices)
    lo, hi = local.min(axis=0), local.max(axis=0)
    top = frame.to_local(tbt.top_point)
    to_world = frame.local_to_world()[:3, :]
    r_in = tbt.top_radius_mm + params.basin_wall_mm
    # out to the disk's rim, but a wall short of the plate's edges: the disk is as wide as the
    # body across the main plane, and a basin to its rim there would cut the plate in two
    edge = min(top[0] - lo[0], hi[0] - top[0], top[1] - lo[1], hi[1] - top[1])
    r_out = min(tbt.params.disk_diameter_mm / 2, edge - params.basin_wall_mm)
    if r_out - r_in < params.basin_wall_mm:
        raise InputError(f"the pouring basin does not fit: the disk ({2 * r_out:g} mm) leaves "
                         f"{max(r_out - r_in, 0):.1f} mm between the loft's wall and its rim",
                         fix="give a larger disk_diameter_mm, or a smaller basin_wall_mm")
    height = (hi[2] - lo[2]) + 2 * _PROUD_MM
    ring = (m3d.Manifold.cylinder(height, r_out, r_out, circle_segments(r_out))
            - m3d.Manifold.cylinder(height + 1.0, r_in, r_in, circle_segments(r_in)).translate((0.0, 0.0, -0.5)))
    # the bridge along local +x from the centre out past the rim
    bridge = m3d.Manifold.cube((r_out + 1.0, params.basin_bridge_mm, height + 1.0)).translate(
        (0.0, -params.basin_bridge_mm / 2, -0.5))
    basin_local = (ring - bridge).translate((float(top[0]), float(top[1]), float(lo[2] - _PROUD_MM)))
    area = (basin_local.volume() / height) if height > 0 else 0.0
    basin = basin_local.transform(to_world)

    e = params.bolt_edge_mm
    if e < params.bolt_clearance_mm / 2 + params.basin_wall_mm:
        raise InputError(f"bolt holes {e:g} mm from the plate's edges leave less than a "
                         f"{params.basin_wall_mm:g} mm wall", fix="give a larger bolt_edge_mm")
    if np.any(hi[:2] - lo[:2] < 2 * e + params.bolt_clearance_mm):
        raise InputError(f"the core plate ({hi[0] - lo[0]:.1f} x {hi[1] - lo[1]:.1f} mm) is too small for "
                         f"bolts {e:g} mm in from its edges", fix="give a smaller bolt_edge_mm")
    rc = params.bolt_clearance_mm / 2
    rt = params.bolt_tap_mm / 2
    holes, taps, bolts, warnings = [], [], [], []
    floor = top[2]  # the plate's underside is the disk top P (the pocket's floor)
    for x in (lo[0] + e, hi[0] - e):
        for y in (lo[1] + e, hi[1] - e):
            # a corner within reach of the disk (a plate barely wider than the disk, as on a
            # trachea alone) takes no bolt: its hole would open into the basin or the cavity
            if math.hypot(x - top[0], y - top[1]) < r_out + rc + params.basin_wall_mm:
                warnings.append(f"core plate: no bolt at the corner {point_text(frame.to_world(np.array([x, y, top[2]])), 1)}: "
                                "it is within reach of the connection disk (give a larger margin_mm for a bolt there)")
                continue
            holes.append(m3d.Manifold.cylinder(height, rc, rc, circle_segments(rc)).translate(
                (float(x), float(y), float(lo[2] - _PROUD_MM))))
            taps.append(((x, y), rt))
            bolts.append(Bolt(frame.to_world(np.array([x, y, floor])), params.bolt_depth_mm, []))
    gross = tbt.solids.get("gross") or tbt.gross.to_manifold()
    tap_holes, kept, kept_holes = [], [], []
    for bolt, hole, ((x, y), r) in zip(bolts, holes, taps):
        depth = params.bolt_depth_mm
        # shorten a hole that would come within a wall of the cavity (a bolt there would crack it)
        while depth > 0:
            fat = m3d.Manifold.cylinder(depth, r + params.basin_wall_mm, r + params.basin_wall_mm, circle_segments(r)
                                        ).translate((float(x), float(y), float(floor - depth))).transform(to_world)
            if (fat ^ gross).volume() <= 0.0:
                break
            depth -= 1.0
        if depth <= 0:
            warnings.append(f"core plate: no bolt at {point_text(bolt.at, 1)}: under it the cavity comes "
                            "within a wall of the plate (give a larger margin_mm for a bolt there)")
            continue
        kept.append(bolt)
        kept_holes.append(hole)
        if depth < params.bolt_depth_mm:
            bolt.note = f"shortened from {params.bolt_depth_mm:g} mm: deeper it comes within a wall of the cavity"
        bolt.depth_mm = depth
        tap_holes.append(m3d.Manifold.cylinder(depth + _PROUD_MM, r, r, circle_segments(r)).translate(
            (float(x), float(y), float(floor - depth))).transform(to_world))
    if len(kept) < 2:
        warnings.append(f"core plate: {len(kept)} bolt(s) only; clamp the plate onto the mold while casting")
    plate_holes = (m3d.Manifold.batch_boolean(kept_holes, m3d.OpType.Add).transform(to_world) if kept_holes
                   else m3d.Manifold())
    return PlateFeatures(basin, (r_in, r_out), area, plate_holes, kept, tap_holes, warnings)


def drill_parts(parts: dict[str, TriMesh], features: PlateFeatures) -> tuple[dict[str, TriMesh], list[Bolt]]:
    """The parts with the bolts' tapped holes, and the bolts with the parts each enters. A
    part no hole reaches is returned as it was (the same object)."""
    out = dict(parts)
    bolts = [replace(b, parts=[]) for b in features.bolts]
    for bolt, tap in zip(bolts, features.tap_holes):
        lo, hi = np.asarray(tap.bounding_box()[:3]), np.asarray(tap.bounding_box()[3:])
        for name in sorted(out):
            plo, phi = out[name].bbox()
            if np.any(phi < lo) or np.any(hi < plo):
                continue
            solid = out[name].to_manifold()
            if (solid ^ tap).volume() > 0.0:
                drilled = solid - tap
                if len(drilled.decompose()) != 1:
                    raise GeometryError(f"the bolt hole at {point_text(bolt.at, 1)} splits part {name}")
                out[name] = TriMesh.from_manifold(drilled)
                bolt.parts.append(name)
        if not bolt.parts:
            raise GeometryError(f"the bolt at {point_text(bolt.at, 1)} enters no mold part")
    return out, bolts



def plate_brep(plate: TriMesh, tbt: TBTResult, frame: MainFrame, features: PlateFeatures, params):
    """The core plate as an exact B-rep (a cadquery Solid, world mm): its gross box less the
    basin (the ring of `features.basin_radii_mm` less the `params.basin_bridge_mm` bridge
    along the frame's +x) and the `params.bolt_clearance_mm` holes of `features.bolts`: what
    `build_core` cuts from the same figures as 0.01 mm polygons, for CAD and the document's
    Part shapes. `params`: the CoreParams."""
    import cadquery as cq

    local = frame.to_local(plate.vertices)
    lo, hi = local.min(axis=0), local.max(axis=0)
    top = frame.to_local(tbt.top_point)
    r_in, r_out = features.basin_radii_mm
    height = float(hi[2] - lo[2]) + 2 * _PROUD_MM
    up = cq.Vector(0, 0, 1)
    base = cq.Vector(float(top[0]), float(top[1]), float(lo[2] - _PROUD_MM))
    ring = cq.Solid.makeCylinder(r_out, height, base, up).cut(cq.Solid.makeCylinder(r_in, height, base, up))
    bridge = cq.Solid.makeBox(r_out + 1.0, params.basin_bridge_mm, height + 1.0,
                              base + cq.Vector(0, -params.basin_bridge_mm / 2, -0.5))
    cutters = [ring.cut(bridge)]
    for bolt in features.bolts:
        x, y, _ = frame.to_local(bolt.at)
        cutters.append(cq.Solid.makeCylinder(params.bolt_clearance_mm / 2, height,
                                             cq.Vector(float(x), float(y), float(lo[2] - _PROUD_MM)), up))
    solid = cq.Solid.makeBox(*map(float, hi - lo), cq.Vector(*map(float, lo))).cut(*cutters)
    return brep_to_world(solid, frame)
