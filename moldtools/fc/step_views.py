"""What each step's document object shows of its result: its FreeCAD type, name, output
properties and how the result is written to them.

Anatomical solids go to `Mesh::FeaturePython` objects (saved as binary mesh), planes and
lines to `Part::FeaturePython`. A step not listed here (one added to the pipeline later)
gets an `App::FeaturePython` named after it, with its warnings and a JSON summary of its
result, so it slots in without code here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from moldtools.fc.mesh_bridge import to_fc_mesh
from moldtools.fc.properties import Prop, group_edit

OUT = "Result"


def _out(type_: str, name: str, doc: str, hidden: bool = False) -> Prop:
    return Prop(type_, name, OUT, doc, read_only=True, hidden=hidden)


@dataclass(frozen=True)
class StepView:
    """The document object of one step: name, FreeCAD type, outputs, writer."""

    name: str
    type: str
    props: tuple[Prop, ...]
    write: Callable[[Any, Any, Any], None]  # (obj, result, project)
    tooltip: str = ""


def _mesh(obj, mesh) -> None:
    obj.Mesh = to_fc_mesh(mesh)
    obj.Volume = float(mesh.volume())
    obj.Triangles = int(mesh.n_faces)
    obj.Watertight = bool(mesh.is_watertight())


MESH_PROPS = (
    _out("App::PropertyVolume", "Volume", "Enclosed volume"),
    _out("App::PropertyInteger", "Triangles", "Triangles of the mesh"),
    _out("App::PropertyBool", "Watertight", "Closed, every edge shared by two faces"),
)


def _tree(obj, r, project) -> None:
    from moldtools.fc.centerline import tree_shape

    obj.Shape = tree_shape(r.tree)
    obj.Branches = len(r.tree.branches)
    obj.Points = int(r.tree.n_points)


def _frame(obj, r, project) -> None:
    import FreeCAD

    from moldtools.fc.shapes import square

    lumen = project.Lumen.Mesh.BoundBox
    obj.Shape = square(r.origin, r.normal, 1.2 * lumen.DiagonalLength, u=r.axis(2))
    obj.Origin = FreeCAD.Vector(*r.origin.tolist())
    obj.Normal = FreeCAD.Vector(*r.normal.tolist())


def _tbt(obj, r, project) -> None:
    _mesh(obj, r.part)
    obj.CavityVolume = float(r.gross.volume())


def _body(obj, r, project) -> None:
    _mesh(obj, r.body)


def _cutting_mesh(obj, r, project) -> None:
    obj.Mesh = to_fc_mesh(r.mesh.surface)
    obj.Triangles = int(r.mesh.surface.n_faces)
    obj.Threshold = float(r.mesh.threshold_mm)
    obj.CenterlineEdges = int(r.mesh.n_centerline_edges)


def _criticality(obj, r, project) -> None:
    from moldtools.fc.shapes import segments

    obj.Shape = segments([(e.p0, e.p1) for e in r.critical])
    obj.CriticalEdges = len(r.critical)
    obj.EdgeLabels = [f"{e.branch}.{e.edge} {e.cut}: theta {e.theta_deg:.1f} / {e.theta_min_deg:.1f} deg"
                      for e in r.critical]
    obj.EdgeThetas = [float(e.theta_deg) for e in r.critical]
    obj.EdgeThetaMins = [float(e.theta_min_deg) for e in r.critical]


def plane_size(project) -> float:
    # a square a little longer than the airway's diagonal crosses every part it can split
    return 1.2 * project.Lumen.Mesh.BoundBox.DiagonalLength


def _cutting_planes(obj, r, project) -> None:
    """A new plan (an edit upstream changed the critical edges) replaces the planes: the
    refinement's and the edits were made for the old one, so the design is automatic again
    (as `moldtools design` with the new parameters). The same plan keeps them."""
    import FreeCAD

    from moldtools.fc import session
    from moldtools.fc.cutting_plane import base_record, is_edited, same_plane, sync_planes

    holder = plane_holder(project)
    theta = [p for p in holder.Planes if p.Source == "theta"]
    obj.PlaneCount = len(r)
    if len(theta) == len(r) and all(same_plane(base_record(p), rec) for p, rec in zip(theta, r)):
        return
    edited = [p.Label for p in holder.Planes if is_edited(p) and p.Source != "user"] + list(holder.DeletedPlanes)
    holder.DeletedPlanes = []
    if edited:
        FreeCAD.Console.PrintWarning(f"MoldTools: the cutting planes were planned again; the edits of "
                                     f"{', '.join(edited)} were dropped\n")
    for p in theta:
        p.Offset, p.Tilt, p.Enabled = 0.0, 0.0, True
    sync_planes(holder, project, list(r), session.result(project, "criticality").critical,
                session.result(project, "frame").normal, plane_size(project))


def plane_holder(project):
    from moldtools.fc import session

    return next(o for o in session.step_objects(project).values() if "Planes" in o.PropertiesList)


def _parts(obj, r, project) -> None:
    obj.PartNames = list(r.parts)
    obj.PartVolumes = [float(m.volume()) for m in r.parts.values()]


def _pulls(obj, r, project) -> None:
    from moldtools.fc import session
    from moldtools.core.steps.s13_merge import parts_meet_on
    from moldtools.fc.cutting_plane import set_notes, sync_planes

    holder = plane_holder(project)
    parts_step = session.result(project, "parts")
    applied = parts_step.planes + r.extra_planes
    if session.planes(project) is None:
        # the automatic design: the planes as applied (names of the halves filled in) and the
        # refinement's extra cuts become the editable planes
        theta = session.result(project, "criticality")
        sync_planes(holder, project, applied, theta.critical, session.result(project, "frame").normal,
                    plane_size(project))
        holder.purgeTouched()  # its Planes were set after it ran: its result stands
        obj.MergePairs = [f"{taken}>{into}" for taken, into in r.merge.pairs()]  # what an edit merges again
    set_notes(holder.Planes, applied, parts_meet_on({p.name: p.mesh for p in r.parts}, applied))
    obj.PartNames = [p.name for p in r.parts]
    obj.PartsBeforeMerge = r.merge.parts_before
    obj.Merges = [f"{m.taken} into {m.into} ({m.contact_mm2:.0f} mm2 shared)" for m in r.merge.merges]


def _shape_object(project, kind: str, label: str, shape):
    """The project's Part::Feature of `kind` (its ObjectType; made if missing) set to `shape`."""
    obj = next((o for o in project.Group if getattr(o, "ObjectType", "") == kind), None)
    if obj is None:
        with group_edit(project):  # made during the recompute
            obj = project.Document.addObject("Part::Feature", label)
            obj.addProperty("App::PropertyString", "ObjectType", "Base", "MoldTools object type")
            obj.setEditorMode("ObjectType", 2)
            obj.ObjectType, obj.Label = kind, label
            project.addObject(obj)
    obj.Shape = shape
    obj.purgeTouched()
    return obj


def _core(obj, r, project) -> None:
    """The core's mesh, and its plate and the connection disk as exact Part shapes (B-rep
    from the same figures, through the one OCP -> FreeCAD meeting point)."""
    from moldtools.core.steps.s03_tbt_part import disk_brep
    from moldtools.core.steps.s12_plate_features import plate_brep
    from moldtools.fc import session
    from moldtools.fc.brep_bridge import cq_to_part
    from moldtools.fc.step_params import params_from_objects

    _mesh(obj, r.core)
    obj.NarrowestDiameter = float(r.narrowest_diameter_mm)
    tbt, frame = session.result(project, "tbt"), session.result(project, "frame")
    params = params_from_objects(session.step_objects(project)).core
    plate = plate_brep(session.result(project, "body").plate_gross, tbt, frame, r.features, params)
    _shape_object(project, "MoldTools::CorePlate", "CorePlate", cq_to_part(plate))
    _shape_object(project, "MoldTools::ConnectionDisk", "ConnectionDisk", cq_to_part(disk_brep(tbt, frame)))


def _assembly(obj, r, project) -> None:
    rep = r.report
    obj.Order, obj.Locked = list(rep.order), list(rep.locked)


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _pins(obj, r, project) -> None:
    """The final parts (with the bolts' holes and the pins, each with its pull as it comes off)
    are the MoldPart objects, written here, where they are final."""
    from moldtools.fc import session
    from moldtools.fc.mold_part import part_objects, sync_parts
    from moldtools.fc.shapes import cylinders

    obj.Written = sync_parts(obj, project, r.parts)
    obj.Registered = [" ".join(p.parts) + (f": {_count(len(p.pins), 'pin')} on {p.pin_part}" if p.pins
                                           else f": {_count(len(p.keys), 'key')} on {p.first}")
                      for p in r.report.registered]
    obj.Unregistered = [f"{' '.join(p.parts)}: {p.reason}" for p in r.report.unregistered]
    obj.Unheld = r.report.unheld
    obj.KnifeEdges = [f"{t.part}: {t.volume_mm3:.1f} mm3 cut ({t.thin_area_mm2:.1f} mm2 thinner before)"
                      + (f"; {t.note}" if t.note else "") for t in r.trims]
    # the pins on their parts and the keys, as exact solids (their holes and grooves are in the parts)
    pins = [(pin.point + pin.base_mm * pin.axis, pin.point + pin.tip_mm * pin.axis, pin.radius_mm)
            for pair in r.report.pairs for pin in pair.pins + pair.keys]
    _shape_object(project, "MoldTools::Pins", "RegistrationPins", cylinders(pins))
    order = session.result(project, "assembly").report.order
    for part in part_objects(project):
        part.RemovalOrder = order.index(part.PartName) + 1 if part.PartName in order else 0


def _bolts(obj, r, project) -> None:
    """The bolts' holes as exact solids: the clearance hole through the core's plate and the
    tapped hole below it into the parts, along the plate's normal (the main frame's z)."""
    from moldtools.fc import session
    from moldtools.fc.shapes import cylinders
    from moldtools.fc.step_params import params_from_objects

    obj.Summary = _summary(r)
    frame = session.result(project, "frame")
    up = frame.to_world(np.array([0.0, 0.0, 1.0])) - frame.to_world(np.zeros(3))
    params = params_from_objects(session.step_objects(project))
    core, plate = params.core, params.body.plate_thickness_mm
    holes = [axis for bolt in r.bolts for axis in ((bolt.at - bolt.depth_mm * up, bolt.at, core.bolt_tap_mm / 2),
                                                     (bolt.at, bolt.at + plate * up, core.bolt_clearance_mm / 2))]
    _shape_object(project, "MoldTools::BoltHoles", "BoltHoles", cylinders(holes))


def _checks(obj, r, project) -> None:
    obj.Passed = bool(r.passed)
    obj.Failures = list(r.failures)


def _summary(result) -> str:
    to_dict = getattr(result, "to_dict", None) or getattr(getattr(result, "report", None), "to_dict", None)
    if to_dict is None:
        return ""
    return json.dumps(to_dict(), default=lambda v: v.tolist() if isinstance(v, np.ndarray) else str(v))


def _generic(obj, r, project) -> None:
    obj.Summary = _summary(r)


VIEWS: dict[str, StepView] = {
    "tree": StepView("SimplifiedCenterline", "Part::FeaturePython", (
        _out("App::PropertyInteger", "Branches", "Branches of the simplified tree"),
        _out("App::PropertyInteger", "Points", "Points left after Douglas-Peucker")), _tree,
        "Simplify the centerline (Douglas-Peucker) into the tree the cutting mesh follows"),
    "frame": StepView("MainPlane", "Part::FeaturePython", (
        _out("App::PropertyVector", "Origin", "Point of the main plane"),
        _out("App::PropertyVector", "Normal", "Unit normal of the main plane (towards side A)")), _frame,
        "Fit the main plane through the centerline (paper 3.2.1)"),
    "tbt": StepView("TBTPart", "Mesh::FeaturePython", MESH_PROPS + (
        _out("App::PropertyVolume", "CavityVolume", "Volume of the TBT gross shape (the mold's cavity)"),), _tbt,
        "Offset the lumen by the wall and add the connection disk: the silicone TBT part (paper 2.2)"),
    "body": StepView("MainBody", "Mesh::FeaturePython", MESH_PROPS, _body,
                     "Box around the TBT minus the cavity and the core plate (paper 3.2.2)"),
    "cutting_mesh": StepView("CuttingMesh", "Mesh::FeaturePython", (
        _out("App::PropertyInteger", "Triangles", "Triangles of the cutting surface"),
        _out("App::PropertyLength", "Threshold", "Median projected centerline edge length"),
        _out("App::PropertyInteger", "CenterlineEdges", "Centerline edges in the cutting mesh")), _cutting_mesh,
        "Lift a grid on the main plane onto the centerline: the surface that splits the body into A and B"),
    "criticality": StepView("Criticality", "Part::FeaturePython", (
        _out("App::PropertyInteger", "CriticalEdges", "Centerline edges that need a cutting plane"),
        _out("App::PropertyStringList", "EdgeLabels", "Each critical edge: branch.edge, side, theta / threshold"),
        _out("App::PropertyFloatList", "EdgeThetas", "theta of each critical edge (deg)", hidden=True),
        _out("App::PropertyFloatList", "EdgeThetaMins", "Threshold of each critical edge (deg)", hidden=True)),
        _criticality, "theta of every centerline edge (Eq. 1): the edges where a part would wrap the cast"),
    "cutting_planes": StepView("CuttingPlanes", "App::FeaturePython", (
        _out("App::PropertyInteger", "PlaneCount", "Cutting planes planned from theta"),), _cutting_planes,
        "One cutting plane per run of critical edges, ordered (Fig. 13); each is an editable CuttingPlane"),
    "parts": StepView("SubParts", "App::FeaturePython", (
        _out("App::PropertyStringList", "PartNames", "Sub-parts after the cutting planes"),
        _out("App::PropertyFloatList", "PartVolumes", "Their volumes (mm3)")), _parts,
        "Split the body by the cutting mesh (A, B) and the cutting planes (sub-parts)"),
    "pulls": StepView("MoldParts", "App::FeaturePython", (
        _out("App::PropertyStringList", "PartNames", "The final mold parts"),
        _out("App::PropertyInteger", "PartsBeforeMerge", "Parts the cuts made, before neighbours were merged"),
        _out("App::PropertyStringList", "Merges", "Neighbouring parts merged where their union comes off"),
        _out("App::PropertyStringList", "MergePairs", "taken>into of the automatic design's merges, made again "
             "by name once a plane is edited", hidden=True)), _pulls,
        "Each part's pull direction, extra cuts where one does not come off; one MoldPart per part"),
    "core": StepView("Core", "Mesh::FeaturePython", MESH_PROPS + (
        _out("App::PropertyLength", "NarrowestDiameter", "Narrowest branch of the core"),), _core,
        "Complete lumen and plate: the dissolvable core (paper 3.4)"),
    "assembly": StepView("AssemblyCheck", "App::FeaturePython", (
        _out("App::PropertyStringList", "Order", "Order the parts come off"),
        _out("App::PropertyStringList", "Locked", "Parts that cannot come off")), _assembly,
        "Pulls and a removal order found together: each part slides off what is still in place (paper 3.3.2)"),
    "pins": StepView("Pins", "App::FeaturePython", (
        _out("App::PropertyStringList", "Registered",
             "Pairs of parts held by pins (on the part named, in holes of the other) or keys (in grooves of the other)"),
        _out("App::PropertyStringList", "Unregistered", "Pairs sharing a parting face without a pin or key, and why"),
        _out("App::PropertyStringList", "Unheld", "Parts no pin, key or plate bolt holds to any neighbour"),
        _out("App::PropertyStringList", "KnifeEdges",
             "Each part's places thinner than the printer makes, away from the cast, cut off before the pins"),
        _out("App::PropertyStringList", "Written", "Parts whose mesh changed in the last recompute")), _pins,
        "Registration pins (or keys, where it slides along the face) on the shared parting faces, along the pull "
        "of the part that comes off first (paper 3.3.2)"),
    "bolts": StepView("Bolts", "App::FeaturePython", (
        _out("App::PropertyString", "Summary", "Result (JSON)"),), _bolts,
        "The bolts' tapped holes in the parts under the core plate (paper 3.4); BoltHoles draws them"),
    "checks": StepView("Checks", "App::FeaturePython", (
        _out("App::PropertyBool", "Passed", "Every check passed"),
        _out("App::PropertyStringList", "Failures", "Checks that failed")), _checks,
        "Watertight, volumes, walls, demolding, core against parts"),
}


def view_of(step_name: str) -> StepView:
    """The view of a step; a generic one for a step this module does not know."""
    if step_name in VIEWS:
        return VIEWS[step_name]
    name = "".join(w[:1].upper() + w[1:] for w in step_name.split("_"))
    return StepView(name, "App::FeaturePython", (_out("App::PropertyString", "Summary", "Result (JSON)"),), _generic,
                    f"The {step_name.replace('_', ' ')} step")
