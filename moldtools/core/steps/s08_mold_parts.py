"""Mold parts as single connected solids (paper 3.3.2; ARCHITECTURE.md "Pitfalls").

Splitting the main body by the lifted cutting mesh and then by the cutting planes can leave
pieces of one part that are not connected to it: loose islands of mold material trapped
between branches (108 mm3 in the quick trial) and zero-volume slivers along the cuts. A part
that falls apart would come off the cast as loose pieces, so every part must be ONE solid.

`clean_parts` splits each part into its connected pieces (manifold3d `decompose`, voids kept),
keeps the largest as the part, drops components below `sliver_mm3` (numerical debris, no
material), and merges every other component into the part it shares the largest face
contact with (the union of two face-touching solids is one solid; the contact area is
(area(P) + area(I) - area(P u I)) / 2, exact for coincident faces). An island that touches
no other part becomes a part of its own, and the report says so.

The main body handed to the cutting steps is already hollow (the [tbt] step's
`build_main_body` removes the TBT gross shape), so the sub-parts ARE the mold parts with the
cavity: nothing is subtracted here; `moldtools.core.steps.s11_checks.check_volumes` confirms that no
part intrudes into the cavity.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from moldtools.core.errors import GeometryError
from moldtools.core.steps.s04_main_body import RIM, BodyResult
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.mesh import TriMesh, box_centre
from moldtools.core.params import check_numbers
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.geometry.placement import point_text


@dataclass
class CleanParams:
    """sliver_mm3: connected components smaller than this are debris of the booleans and are
    dropped (an island of real material is ~1-100 mm3); min_contact_mm2: the least shared
    face area that counts as touching (edge or vertex contact does not hold a piece)."""

    sliver_mm3: float = 1e-3
    min_contact_mm2: float = 1e-4

    def validate(self) -> None:
        check_numbers(self, "part cleaning", positive=("sliver_mm3", "min_contact_mm2"))



def _bounds(solid) -> tuple[np.ndarray, np.ndarray]:
    box = solid.bounding_box()
    return np.asarray(box[:3], dtype=float), np.asarray(box[3:], dtype=float)


def boxes_touch(a, b, tol_mm: float = 1e-3) -> bool:
    """The bounding boxes of two manifold3d solids overlap or touch (within tol_mm)."""
    alo, ahi = _bounds(a)
    blo, bhi = _bounds(b)
    return bool(np.all(alo <= bhi + tol_mm) and np.all(blo <= ahi + tol_mm))


def face_contact_mm2(a, b) -> tuple[float, object | None]:
    """Shared face area of two manifold3d solids and their union if they form one solid
    (else 0 and None). Solids touching only along an edge or at a point stay two."""
    if not boxes_touch(a, b):
        return 0.0, None
    union = a + b
    if len(union.decompose()) != 1:
        return 0.0, None
    contact = 0.5 * (a.surface_area() + b.surface_area() - union.surface_area())
    return float(contact), union


def connected_solids(solid) -> list:
    """The connected pieces of a manifold3d solid, each with its own internal voids
    (manifold3d 4's `decompose` keeps a void with the shell that encloses it; a solid
    nested inside a void is a piece of its own)."""
    return solid.decompose()


def merge_islands(mains: dict[str, object], islands: list[tuple[str, object, float]],
                  params: CleanParams, report: list[str]) -> None:
    """Merge each island (origin part name, manifold3d solid, volume) into the solid of
    `mains` it shares the most face area with (in place); one touching none becomes its own
    part "<origin>_island<k>". Each action is reported."""
    # biggest islands first; repeat while merging lets a deferred island touch a grown part
    islands.sort(key=lambda item: -item[2])
    pending = islands
    while pending:
        deferred = []
        for origin, comp, vol in pending:
            best_name, best_contact, best_union = None, params.min_contact_mm2, None
            for name, main in mains.items():
                contact, union = face_contact_mm2(main, comp)
                if contact > best_contact:
                    best_name, best_contact, best_union = name, contact, union
            if best_name is None:
                deferred.append((origin, comp, vol))
                continue
            mains[best_name] = best_union
            report.append(f"part {origin}: island of {vol:.3f} mm3 at {point_text(box_centre(comp))} "
                          f"merged into part {best_name} (contact {best_contact:.2f} mm2)")
        if len(deferred) == len(pending):
            for k, (origin, comp, vol) in enumerate(deferred, start=1):
                name = f"{origin}_island{k}"
                mains[name] = comp
                report.append(f"part {origin}: island of {vol:.3f} mm3 at {point_text(box_centre(comp))} "
                              f"touches no other part; kept as part {name}")
            break
        pending = deferred


def clean_parts(parts: dict[str, TriMesh], params: CleanParams = CleanParams()
                ) -> tuple[dict[str, TriMesh], list[str]]:
    """Each part as one connected, watertight solid, and a report line for every action.

    Parts are kept in input order; an island that touches no part is appended as
    "<part>_island<k>". A part made only of slivers is dropped (reported).
    """
    report: list[str] = []
    mains: dict[str, object] = {}
    islands: list[tuple[str, object, float]] = []
    for name, mesh in parts.items():
        try:
            solid = mesh.to_manifold()
        except ValueError as exc:
            raise GeometryError(f"part {name}: not a valid solid ({exc})") from exc
        comps = sorted(connected_solids(solid), key=lambda c: -c.volume())
        kept = []
        for comp in comps:
            vol = comp.volume()
            if vol < params.sliver_mm3:
                report.append(f"part {name}: dropped a sliver of {vol:.3g} mm3 "
                              f"at {point_text(box_centre(comp))}")
            else:
                kept.append((comp, vol))
        if not kept:
            report.append(f"part {name}: only slivers, part dropped")
            continue
        mains[name] = kept[0][0]
        islands.extend((name, comp, vol) for comp, vol in kept[1:])

    merge_islands(mains, islands, params, report)
    out: dict[str, TriMesh] = {}
    for name, solid in mains.items():
        mesh = TriMesh.from_manifold(solid)
        if len(solid.decompose()) != 1 or not mesh.is_watertight():
            raise GeometryError(f"part {name}: not one watertight solid after cleaning")
        out[name] = mesh
    return out, report


def fill_enclosed_islands(parts: dict[str, TriMesh], tbt: TBTResult, body: BodyResult,
                           frame: MainFrame) -> tuple[dict[str, TriMesh], TBTResult, list[str]]:
    """Mold islands that touch no other part and not the box are enclosed by the cast (the
    offset walls of neighbouring branches meet around them): no pull frees them, so they
    are given to the silicone: cavity and TBT part grow by the island, the cast gets a thin
    web there. `clean_parts` names such pieces "<part>_island<k>"."""
    import manifold3d as m3d

    enclosed = {}
    for name, mesh in parts.items():
        local = frame.to_local(mesh.vertices)
        inside = np.all(local.min(axis=0) > body.local_min + 1e-3) and np.all(local.max(axis=0) < body.local_max - 1e-3)
        if "_island" in name and inside:
            enclosed[name] = mesh
    if not enclosed:
        return parts, tbt, []
    fill = m3d.Manifold.batch_boolean([m.to_manifold() for m in enclosed.values()], m3d.OpType.Add)
    gross = (tbt.solids.get("gross") or tbt.gross.to_manifold()) + fill
    part = (tbt.solids.get("part") or tbt.part.to_manifold()) + fill
    changes = [{"kind": "enclosed mold island filled with silicone", "island": name,
                "volume_mm3": round(m.volume(), 3),
                # a web's mean thickness: twice its volume over its area (exact for a flat slab)
                "thickness_mm": round(2.0 * m.volume() / max(m.area(), 1e-12), 3),
                "location_mm": np.round(m.vertices.mean(axis=0), 2).tolist(),
                "why": "the cast encloses it: no pull takes it out, and left empty the silicone fills it anyway"}
               for name, m in enclosed.items()]
    tbt = replace(tbt, gross=TriMesh.from_manifold(gross), part=TriMesh.from_manifold(part),
                  solids={**tbt.solids, "gross": gross, "part": part}, cast_changes=tbt.cast_changes + changes)
    notes = [f"mold island {c['island']} ({c['volume_mm3']:.2f} mm3, {c['thickness_mm']:.2f} mm thick, at "
             f"{c['location_mm']}) is enclosed by the cast and cannot be pulled: filled with silicone (a web "
             "between the branches there; report.json cast_changes)" for c in changes]
    return {n: m for n, m in parts.items() if n not in enclosed}, tbt, notes




def split_rims(parts: dict[str, TriMesh], body: BodyResult, frame: MainFrame, plate_thickness_mm: float,
               rim_depth_mm: float) -> dict[str, TriMesh]:
    """A and B with the rim of the core plate's pocket cut off each as a part of its own
    ("A_rim", "B_rim"): everything above `rim_depth_mm` below the pocket's floor.

    Why: the plate stays in its pocket while the cast is demolded (it is the core's, and the
    core is in the cast). A part holding both end walls of the pocket can only move straight
    across it, and the cast seldom lets the part under the plate go that way: on the sample
    the two largest parts were locked by the plate alone. Cut off, the rim (the pocket's walls
    and a layer under its floor, around the disk) comes off first, sliding across the plate
    along the main plane's normal, and the parts below it touch the plate no more."""
    axis = frame.axis(2)
    cut = float(body.local_max[2]) - plate_thickness_mm - rim_depth_mm  # local height of the cut
    offset = float(axis @ frame.to_world(np.array([0.0, 0.0, cut])))
    out: dict[str, TriMesh] = {}
    for name, mesh in parts.items():
        above, below = mesh.to_manifold().split_by_plane(tuple(float(c) for c in axis), offset)
        if above.is_empty() or below.is_empty():
            raise GeometryError(f"the pocket's rim ({rim_depth_mm:g} mm under its floor) does not cut part {name}",
                                fix="give a rim_depth_mm smaller than the body below the plate")
        # a piece of either that is not connected is cleaned with the others (`clean_parts`)
        out[name] = TriMesh.from_manifold(below)
        out[name + RIM] = TriMesh.from_manifold(above)
    return out
