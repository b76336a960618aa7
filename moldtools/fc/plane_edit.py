"""Cutting planes a user adds, deletes and moves: the App side of the workbench's plane
commands and of the preview shown when a plane drag ends.

- `add_plane(project, point)`: a user CuttingPlane through the design's centerline nearest
  `point`, across it (normal along its tangent), splitting the part of the side that wraps
  the branch more there (theta of that centerline edge, Eq. 1: below 180 deg B, else A), as
  the parts are shown: after the merges (a part merged from pieces is split in all of them).
- `delete_plane(plane)`: the CuttingPlane goes; a theta or refinement plane deleted is
  listed in the cutting step's `DeletedPlanes`, so the planes as they stand stay the design
  (the automatic plan would bring it back).
- `split_preview(plane)`: the split the plane as edited makes of the part it splits (that
  part made again as the union of the current parts that came from it: as cut, or as merged
  for a plane added on the merged parts), cut as the design cuts (`s07.split_solid`); what
  the GUI shows within a second, before the recompute.
Only the objects after the cutting planes depend on these edits, so `doc.recompute()`
re-runs the parts and what follows, never the steps before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.steps.s07_cutting_planes import PlaneRecord, split_solid, user_plane
from moldtools.fc import session
from moldtools.fc.cutting_plane import edited_record, new_plane, plane_label, set_base


def nearest_edge(tree: CenterlineTree, point) -> tuple[tuple[int, int], np.ndarray, np.ndarray]:
    """((branch, edge), the nearest point on it, its unit direction) of the tree's centerline
    edge nearest `point`."""
    p = np.asarray(point, float)
    best = None
    for b in tree.branches:
        a, d = b.points[:-1], np.diff(b.points, axis=0)
        length2 = np.einsum("ij,ij->i", d, d)
        ok = length2 > 1e-18
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(ok, length2, 1.0), 0.0, 1.0)
        foot = a + t[:, None] * d
        dist = np.where(ok, np.linalg.norm(foot - p, axis=1), np.inf)
        k = int(np.argmin(dist)) if len(dist) else -1
        if k >= 0 and np.isfinite(dist[k]) and (best is None or dist[k] < best[0]):
            best = (dist[k], (b.id, k), foot[k], d[k] / np.sqrt(length2[k]))
    if best is None:
        raise ValueError("the centerline tree has no edge")
    return best[1], best[2], best[3]


def _parts_split(project, after_merging: bool) -> dict[str, TriMesh]:
    """The parts plane records name, as they now stand: as shown (a plane added on the merged
    parts cuts one of these, or cut the pieces they are now), or as the cuts made them."""
    pulls = session.result(project, "pulls")
    return {p.name: p.mesh for p in pulls.parts} if after_merging else pulls.unmerged


def plane_at(project, point) -> PlaneRecord:
    """The record of the user plane `add_plane` adds at `point` (nothing is added);
    InputError where no part of its side lies there."""
    tree = session.result(project, "tree").tree
    edge, foot, tangent = nearest_edge(tree, [point[0], point[1], point[2]])
    theta = session.result(project, "criticality").theta_deg.get(edge, 180.0)
    # the parts as shown: the plane splits one after the merges (all the pieces merged into it)
    parts = _parts_split(project, True)
    rec = user_plane(foot, tangent, parts, session.result(project, "frame").normal, "B" if theta < 180.0 else "A")
    rec.edge, rec.covers, rec.after_merging = edge, [edge], True
    rec.reason += f" (theta {theta:.1f} deg there)"
    return rec


def add_plane(project, point):
    """A user CuttingPlane at the centerline edge nearest `point` (a FreeCAD.Vector or 3
    numbers), appended to the planes (it cuts after them); returns it. InputError (nothing
    added) where no part of its side lies there. The design then is the planes as they stand."""
    import FreeCAD

    from moldtools.fc.step_views import plane_holder, plane_size

    rec = plane_at(project, point)
    holder = plane_holder(project)
    obj = new_plane(holder.Document, project)
    set_base(obj, rec, None, session.result(project, "frame").normal, plane_size(project))
    obj.Label = plane_label(len(holder.Planes), rec)
    holder.Planes = list(holder.Planes) + [obj]
    obj.recompute()
    FreeCAD.Console.PrintMessage(f"MoldTools: {obj.Label} added, splitting {rec.splits}: {rec.reason}\n")
    return obj


def delete_plane(plane) -> None:
    """Remove a CuttingPlane from the design and the document (see the module docstring)."""
    import FreeCAD

    from moldtools.fc.project import project_of
    from moldtools.fc.step_views import plane_holder

    project = project_of(plane)
    holder = plane_holder(project)
    holder.Planes = [p for p in holder.Planes if p.Name != plane.Name]
    if plane.Source != "user":
        holder.DeletedPlanes = list(holder.DeletedPlanes) + [plane.Label]
    label = plane.Label
    project.removeObject(plane)
    plane.Document.removeObject(plane.Name)
    FreeCAD.Console.PrintMessage(f"MoldTools: {label} deleted\n")


@dataclass
class SplitPreview:
    """The part a plane splits (`part`, made again as the union of the current parts named
    `members`) and its two halves as the plane now stands (positive side first)."""

    part: str
    members: list[str]
    whole: TriMesh
    halves: tuple[TriMesh, TriMesh]
    into: tuple[str, str]
    strays_given_back: int


def _members(planes: list, index: int, names: set[str]) -> list[str]:
    """The current parts that came from the part plane `index` split: its halves and what
    the planes after it cut them into."""
    grown = set(planes[index].Into)
    for p in planes[index + 1:]:
        if p.Enabled and p.Splits in grown and len(p.Into) == 2:
            grown |= set(p.Into)
    return sorted(grown & names)


def split_preview(plane) -> SplitPreview | None:
    """The split `plane` (as edited) makes of the part it splits, or None if it split none
    when last applied, or now misses that part (see the module docstring)."""
    import manifold3d as m3d

    from moldtools.fc.project import project_of
    from moldtools.fc.step_views import plane_holder

    project = project_of(plane)
    planes = list(plane_holder(project).Planes)
    if not plane.Splits or len(plane.Into) != 2 or not plane.Enabled:
        return None
    parts = _parts_split(project, edited_record(plane).after_merging)
    members = _members(planes, [p.Name for p in planes].index(plane.Name), set(parts))
    if not members:
        return None
    solid = m3d.Manifold.batch_boolean([parts[n].to_manifold() for n in members], m3d.OpType.Add)
    cut = split_solid(solid, edited_record(plane), f"part {plane.Splits}")
    if cut is None:
        return None
    halves, _, given = cut
    return SplitPreview(plane.Splits, members, TriMesh.from_manifold(solid),
                        (TriMesh.from_manifold(halves[0]), TriMesh.from_manifold(halves[1])),
                        tuple(plane.Into), given)
