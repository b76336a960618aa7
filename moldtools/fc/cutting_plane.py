"""The CuttingPlane document object: one cutting plane of the design, editable.

It holds the plane as found (`RecordJson`: a `PlaneRecord` of a theta plane, or of an extra
cut of the refinement) and the user's edit of it: `Offset` along its normal, `Tilt` about
its critical edge, `Enabled`. The object that cuts the parts links every CuttingPlane
(`Planes`), so an edit recomputes the parts and what depends on them, nothing before.
While no plane is edited the design is the automatic one (the refinement may add cuts);
once one is, every plane's edited record is the design (`run_design(planes=...)`).
Planes are made and updated by the steps that find them (`sync_planes`). Module path saved
in files: keep it.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np

from moldtools.core.steps.s06_criticality import CriticalEdge
from moldtools.core.steps.s07_cutting_planes import PlaneRecord
from moldtools.fc.properties import Prop, StatelessProxy, fresh_name, group_edit
from moldtools.fc.shapes import square
from moldtools.fc.view_hooks import attach_view

GROUP = "Cutting plane"


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix about the unit `axis` (Rodrigues)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1 - math.cos(angle_rad)) * (k @ k)


class CuttingPlaneProxy(StatelessProxy):
    """Proxy of a CuttingPlane: Shape and the edited plane from the record and the edit."""

    TYPE = "MoldTools::CuttingPlane"
    PROPERTIES = (
        Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
        Prop("App::PropertyString", "RecordJson", "Base", "The plane as found (PlaneRecord JSON)", read_only=True,
             hidden=True),
        Prop("App::PropertyBool", "Enabled", GROUP, "Cut with this plane (a disabled plane is kept and skipped)"),
        Prop("App::PropertyDistance", "Offset", GROUP, "Move the plane along its normal"),
        Prop("App::PropertyAngle", "Tilt", GROUP, "Turn the plane about its critical edge"),
        Prop("App::PropertyString", "Source", GROUP, "theta (a critical edge), refinement (a part the cast holds), assembly (parts that hold each other) or user", read_only=True),
        Prop("App::PropertyString", "Side", GROUP, "Part side it cuts: A (+ main normal) or B", read_only=True),
        Prop("App::PropertyString", "Splits", GROUP, "Sub-part it splits (once applied)", read_only=True),
        Prop("App::PropertyStringList", "Into", GROUP, "Names of the two halves (positive side first)",
             read_only=True),
        Prop("App::PropertyString", "Note", GROUP, "Why the plane was not applied, if it was not", read_only=True),
        Prop("App::PropertyBool", "MergedAcross", GROUP,
             "The parts on its two sides were merged: it no longer parts the mold (drawn faint)", read_only=True),
        Prop("App::PropertyString", "Warning", GROUP, "Warning of the plan (an ordering cycle)", read_only=True),
        Prop("App::PropertyAngle", "Theta", "Critical edge", "theta of its critical edge (Eq. 1)", read_only=True),
        Prop("App::PropertyAngle", "ThetaMin", "Critical edge", "Threshold theta_min of that edge", read_only=True),
        Prop("App::PropertyVector", "EdgeStart", "Critical edge", "Start of the critical edge (tilt axis)",
             read_only=True),
        Prop("App::PropertyVector", "EdgeEnd", "Critical edge", "End of the critical edge", read_only=True),
        Prop("App::PropertyVector", "MainNormal", "Critical edge", "Normal of the main plane", read_only=True,
             hidden=True),
        Prop("App::PropertyVector", "Origin", "Plane", "Point of the edited plane", read_only=True),
        Prop("App::PropertyVector", "Normal", "Plane", "Unit normal of the edited plane", read_only=True),
        Prop("App::PropertyLength", "Size", "Plane", "Side of the square drawn", read_only=True),
    )

    def __init__(self, obj) -> None:
        super().__init__(obj)
        obj.ObjectType = self.TYPE
        obj.Enabled = True

    def execute(self, obj) -> None:
        import FreeCAD

        rec = edited_record(obj)
        obj.Origin = FreeCAD.Vector(*rec.origin.tolist())
        obj.Normal = FreeCAD.Vector(*rec.normal.tolist())
        axis = tilt_axis(obj, base_record(obj))[1]
        obj.Shape = square(rec.origin, rec.normal, obj.Size.Value, u=axis)


def base_record(obj) -> PlaneRecord:
    return PlaneRecord.from_dict(json.loads(obj.RecordJson))


def tilt_axis(obj, rec: PlaneRecord) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit direction) of the axis the Tilt turns about: the critical edge (projected
    into the plane), else the plane's line across the main plane's normal."""
    a, b = _vec(obj.EdgeStart), _vec(obj.EdgeEnd)
    d = b - a
    if np.linalg.norm(d) > 1e-9:
        d = d - (d @ rec.normal) * rec.normal
        if np.linalg.norm(d) > 1e-9:
            mid = 0.5 * (a + b)
            return mid - float(rec.signed_distance(mid)[0]) * rec.normal, d / np.linalg.norm(d)
    d = np.cross(rec.normal, _vec(obj.MainNormal))
    if np.linalg.norm(d) < 1e-9:
        d = np.cross(rec.normal, np.eye(3)[int(np.argmin(np.abs(rec.normal)))])
    return rec.origin, d / np.linalg.norm(d)


def same_plane(a: PlaneRecord, b: PlaneRecord) -> bool:
    """The same plane for the same edge (what applying it fills in aside)."""
    return (a.side == b.side and a.source == b.source and a.edge == b.edge
            and np.allclose(a.origin, b.origin, rtol=0, atol=1e-9) and np.allclose(a.normal, b.normal, rtol=0, atol=1e-12))


def is_edited(obj) -> bool:
    return bool(obj.Offset.Value != 0.0 or obj.Tilt.Value != 0.0 or not obj.Enabled or obj.Source == "user")


def edited_record(obj) -> PlaneRecord:
    """The record as edited: tilted about its axis, then moved along its (new) normal."""
    rec = base_record(obj)
    point, axis = tilt_axis(obj, rec)
    r = rotation(axis, math.radians(obj.Tilt.Value))
    normal = r @ rec.normal
    origin = point + r @ (rec.origin - point) + obj.Offset.Value * normal
    # a theta plane finds its part along the main normal (into_part), whatever the tilt
    into_part = rec.into_part if rec.source == "theta" else r @ rec.into_part
    return replace(rec, origin=origin, normal=normal, into_part=into_part, enabled=bool(obj.Enabled))


def design_records(planes, deleted: bool = False) -> list[PlaneRecord] | None:
    """The design's records: None while no plane is edited (nor one `deleted`: the automatic
    plan would bring it back), else every plane's edit."""
    planes = list(planes)
    if not deleted and not any(is_edited(p) for p in planes):
        return None
    return [edited_record(p) for p in planes]


def set_base(obj, rec: PlaneRecord, edge: CriticalEdge | None, main_normal: np.ndarray, size_mm: float) -> None:
    import FreeCAD

    old = obj.RecordJson and base_record(obj)
    if old and (old.edge != rec.edge or old.source != rec.source):
        obj.Offset, obj.Tilt, obj.Enabled = 0.0, 0.0, True  # another plane now: the edit was of the old one
    obj.RecordJson = json.dumps(rec.to_dict())
    obj.Source, obj.Side = rec.source, rec.side
    obj.Splits = rec.splits or ""
    obj.Into = list(rec.into or ())
    obj.Note, obj.Warning = rec.note or "", rec.warning or ""
    if edge is not None:
        obj.EdgeStart, obj.EdgeEnd = FreeCAD.Vector(*map(float, edge.p0)), FreeCAD.Vector(*map(float, edge.p1))
        obj.Theta, obj.ThetaMin = edge.theta_deg, edge.theta_min_deg
    obj.MainNormal = FreeCAD.Vector(*map(float, main_normal))
    obj.Size = size_mm


def new_plane(doc, project):
    """A new CuttingPlane object of `project` (its record set with `set_base`)."""
    obj = doc.addObject("Part::FeaturePython", fresh_name(doc, "CuttingPlane"))
    CuttingPlaneProxy(obj)
    attach_view(obj)
    project.addObject(obj)
    return obj


def sync_planes(holder, project, records: list[PlaneRecord], edges: list[CriticalEdge], main_normal: np.ndarray,
                size_mm: float, keep: tuple[str, ...] = ("user",)) -> None:
    """Make `holder.Planes` (the step that cuts the parts) the CuttingPlanes of `records`, in
    order: existing objects are updated (their edit kept while they stand for the same edge),
    new ones made, planes beyond `records` removed except those whose source is in `keep`
    (a user's plane survives a new plan). The objects are recomputed here and left
    untouched, so this may run during the document's recompute."""
    doc = holder.Document
    by_edge = {(e.branch, e.edge): e for e in edges}
    existing = list(holder.Planes)
    kept = [p for p in existing[len(records):] if p.Source in keep]
    with group_edit(project):  # planes made and removed here leave the group as it was
        objs = []
        for i, rec in enumerate(records):
            if i < len(existing) and existing[i].Source not in keep:
                obj = existing[i]
            else:
                obj = new_plane(doc, project)
            edge = by_edge.get(tuple(rec.edge)) if rec.edge is not None else None
            set_base(obj, rec, edge, main_normal, size_mm)
            obj.Label = plane_label(i, rec)
            objs.append(obj)
        gone = [p for p in existing if p not in objs and p not in kept]
        holder.Planes = objs + kept
        for obj in objs + kept:
            obj.recompute()
            obj.purgeTouched()
        for obj in gone:
            project.removeObject(obj)
            doc.removeObject(obj.Name)


def plane_label(i: int, rec: PlaneRecord) -> str:
    what = f"edge {rec.edge[0]}.{rec.edge[1]}" if rec.edge is not None else rec.source
    return f"CuttingPlane{i + 1:02d} ({rec.side}, {what})"


def set_notes(planes, applied: list[PlaneRecord], parts_meet: list[bool]) -> None:
    """Show how each (edited) plane was applied: the part it split and why it was not, and
    whether it still parts the mold after the merges (`parts_meet`, per record)."""
    for obj, rec, meet in zip(planes, applied, parts_meet):
        obj.Splits = rec.splits or ""
        obj.Into = list(rec.into or ())
        obj.Note = rec.note or ""
        merged = rec.into is not None and not meet
        if obj.MergedAcross != merged:  # a property set re-draws the plane: only when it changes
            obj.MergedAcross = merged

