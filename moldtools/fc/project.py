"""The MoldProject: one airway's whole design as a group of document objects.

`make_project(doc, lumen_path, centerline_path, **params)` imports the airway (Lumen,
Centerline) and adds one object per step of `moldtools.core.pipeline.STEPS`, each linked to
the objects of its inputs; `doc.recompute()` runs the design. `export_project` writes the
files through `moldtools.core.io.design_output.write_design`, the function the CLI uses.
Module path saved in files: keep it.
"""

from __future__ import annotations

from pathlib import Path

from moldtools.core.design import DesignResult, design_result
from moldtools.core.errors import InputError
from moldtools.core.pipeline import STEPS
from moldtools.fc import session
from moldtools.fc.airway import make_airway
from moldtools.fc.properties import Prop, StatelessProxy
from moldtools.fc.step_object import make_step
from moldtools.fc.step_params import build_params, param_fields, set_param, split_kwargs


class MoldProjectProxy(StatelessProxy):
    """Proxy of a MoldProject group (its objects are in `Group`)."""

    TYPE = "MoldTools::Project"
    PROPERTIES = (
        Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
        Prop("App::PropertyLink", "Lumen", "Airway", "The airway's lumen", read_only=True),
        Prop("App::PropertyLink", "Centerline", "Airway", "The airway's centerline", read_only=True),
    )

    def __init__(self, obj) -> None:
        super().__init__(obj)
        obj.ObjectType = self.TYPE

    def onDelete(self, obj, subelements) -> bool:  # the project deleted: its results go too
        session.forget(obj)
        return True


def _checked(params: dict) -> dict:
    """The keyword parameters by field path, validated as a whole DesignParams (InputError
    before anything is added to the document)."""
    values = split_kwargs(params)
    build_params(values).validate()
    return values


def add_project(doc, lumen, centerline, name: str = "MoldProject", **params):
    """A MoldProject around existing Lumen and Centerline objects, with one object per step
    (parameters: DesignParams' field names, e.g. wall_mm=2.5). Nothing is computed yet."""
    values = _checked(params)
    project = doc.addObject("App::DocumentObjectGroupPython", name)
    MoldProjectProxy(project)
    project.Lumen, project.Centerline = lumen, centerline
    for obj in (lumen, centerline):
        for group in obj.InList:
            if group is not project and group.isDerivedFrom("App::DocumentObjectGroup"):
                group.removeObject(obj)
        project.addObject(obj)
    made: dict[str, object] = {}
    for step in STEPS:
        inputs = [made[i] for i in step.inputs if i in made]
        if "case" in step.inputs:
            inputs = [lumen, centerline] + inputs
        made[step.name] = make_step(doc, project, step.name, inputs)
    for field in param_fields():
        obj = made.get(field.owner)
        if obj is not None:
            set_param(obj, field, values.get(field.path, field.default))
    return project


def make_project(doc, lumen_path: str, centerline_path: str, units: str | None = None,
                 root_mm: tuple[float, float, float] | None = None, name: str = "MoldProject",
                 centerline_lps: bool = False, scale: float = 1.0, **params):
    """Import the airway and add its MoldProject (see `add_project`); `doc.recompute()` runs it.
    Bad files or parameters: InputError before anything is added."""
    _checked(params)
    lumen, centerline = make_airway(doc, lumen_path, centerline_path, units=units, root_mm=root_mm,
                                    centerline_lps=centerline_lps, scale=scale)
    return add_project(doc, lumen, centerline, name=name, **params)


def projects(doc) -> list:
    return [o for o in doc.Objects if getattr(o, "ObjectType", "") == MoldProjectProxy.TYPE]


def project_of(obj):
    """The MoldProject an object belongs to (itself for a project), or None."""
    while obj is not None and getattr(obj, "ObjectType", "") != MoldProjectProxy.TYPE:
        obj = obj.getParentGroup()
    return obj


def project_result(project) -> DesignResult:
    """The DesignResult of the project as its objects stand (steps made where missing)."""
    steps = session.results(project)
    return design_result(steps, dict(session.seconds(project)))


def export_project(project, outdir: str | Path, picture: bool = True, step: str | None = None,
                   only: list[str] | None = None) -> dict[str, Path]:
    """Write the project's design to `outdir` exactly as `moldtools design` does (STL per
    part, core, TBT part, mold.3mf, report.json, picture; `step` "tessellated" or "brep": the
    STEP files too, as its --step and --step-brep); `only`: the parts (and "core") to write,
    None for all; returns the files written. A project with a step in error raises
    InputError naming it."""
    from moldtools.core.io.design_output import write_design

    failed = [o for o in session.step_objects(project).values() if o.Status]
    if failed:
        raise InputError(f"step {failed[0].Label} failed: {failed[0].Status}",
                         fix="correct its parameters and recompute before exporting")
    return write_design(outdir, project_result(project), picture=picture, step=step, only=only)
