"""The MoldPart document object: one printed mold part, with its pull direction.

A `Mesh::FeaturePython` (the part's triangles are saved in the .FCStd) without a recompute
of its own: the step that makes the final parts writes it (`sync_parts`), and only when the
part's mesh changed, so after a plane edit the parts it did not touch keep their objects as
they were. Module path saved in files: keep it.
"""

from __future__ import annotations

from moldtools.core.pipeline import MoldPart
from moldtools.core.steps.s10_refine import AssessmentCache
from moldtools.fc.mesh_bridge import to_fc_mesh
from moldtools.fc.properties import Prop, StatelessProxy, fresh_name, group_edit
from moldtools.fc.view_hooks import attach_view

GROUP = "Mold part"


class MoldPartProxy(StatelessProxy):
    """Proxy of a MoldPart (its mesh and figures are written by the parts' step)."""

    TYPE = "MoldTools::MoldPart"
    PROPERTIES = (
        Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
        Prop("App::PropertyString", "Digest", "Base", "Content digest of the mesh", read_only=True, hidden=True),
        Prop("App::PropertyString", "PartName", GROUP, "Name of the part (A, B, A1, ...)", read_only=True),
        Prop("App::PropertyBool", "HasPull", GROUP, "A pull direction was found", read_only=True),
        Prop("App::PropertyVector", "PullDirection", GROUP, "Unit direction the part comes off the cast",
             read_only=True),
        Prop("App::PropertyVolume", "Volume", GROUP, "Volume of the part", read_only=True),
        Prop("App::PropertyInteger", "Triangles", GROUP, "Triangles of the mesh", read_only=True),
        Prop("App::PropertyBool", "Watertight", GROUP, "Closed, every edge shared by two faces", read_only=True),
        Prop("App::PropertyInteger", "RemovalOrder", GROUP, "Position in the assembly check's removal order "
             "(1 = first off; 0 = not in the order)", read_only=True),
    )

    def __init__(self, obj) -> None:
        super().__init__(obj)
        obj.ObjectType = self.TYPE


def _write(obj, part: MoldPart, digest: str) -> None:
    obj.Mesh = to_fc_mesh(part.mesh)
    obj.Digest = digest
    obj.Volume = float(part.mesh.volume())
    obj.Triangles = int(part.mesh.n_faces)
    obj.Watertight = bool(part.mesh.is_watertight())


def sync_parts(holder, project, parts: list[MoldPart]) -> list[str]:
    """Make the project's MoldPart objects the `parts`: a part whose mesh changed is written,
    a new part gets an object, an object whose part is gone is removed. Returns the names of
    the parts written. May run during the document's recompute (objects left untouched)."""
    import FreeCAD

    doc = holder.Document
    with group_edit(project):
        existing = {o.PartName: o for o in project.Group if getattr(o, "ObjectType", "") == MoldPartProxy.TYPE}
        written = []
        for part in parts:
            obj = existing.pop(part.name, None)
            if obj is None:
                obj = doc.addObject("Mesh::FeaturePython", fresh_name(doc, "MoldPart"))
                MoldPartProxy(obj)
                obj.PartName = obj.Label = part.name
                attach_view(obj)
                project.addObject(obj)
            digest = AssessmentCache.digest(part.mesh).hex()
            if obj.Digest != digest:
                _write(obj, part, digest)
                written.append(part.name)
            d = part.pull.direction
            obj.HasPull = d is not None
            obj.PullDirection = FreeCAD.Vector(*(map(float, d) if d is not None else (0.0, 0.0, 0.0)))
            obj.purgeTouched()
        for obj in existing.values():
            project.removeObject(obj)
            doc.removeObject(obj.Name)
        return written


def part_objects(project) -> list:
    return [o for o in project.Group if getattr(o, "ObjectType", "") == MoldPartProxy.TYPE]
