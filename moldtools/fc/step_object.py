"""The document object of one pipeline step (`moldtools.core.pipeline.STEPS`), by its name.

Its properties: the parameters the step is the first to read (`step_params`, editable,
grouped, with tooltips), links to the objects of its inputs (`Inputs`; `Planes` for the
step that cuts with the CuttingPlanes), and what `step_views` shows of the result. Its
`execute` runs the step on its inputs' results (`session.run`) and writes the view, so
FreeCAD's touched states and recompute re-run exactly the steps an edit reaches. An error
of the design (InputError, GeometryError) is reported as its one-line message in `Status`
and the Report view (no traceback: it is the user's to fix); the steps after it wait
(`Status` "waiting for ...") and keep no result. Module path saved in files:
keep it.
"""

from __future__ import annotations

import time

from moldtools.core.errors import GeometryError, InputError
from moldtools.fc import session
from moldtools.fc.properties import Prop, Stateless, ensure_properties
from moldtools.fc.step_params import fields_of
from moldtools.fc.step_views import view_of

BASE_PROPS = (
    Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
    Prop("App::PropertyString", "StepName", "Base", "Pipeline step this object runs", read_only=True),
    Prop("App::PropertyLinkList", "Inputs", "Base", "Objects whose results this step uses", read_only=True),
    Prop("App::PropertyString", "ResultStamp", "Base", "Identity of the last result", read_only=True, hidden=True),
    Prop("App::PropertyFloat", "Seconds", "Base", "Time of the step's last run (s)", read_only=True),
    Prop("App::PropertyString", "Status", "Base", "Error of the last run, if it failed", read_only=True),
    Prop("App::PropertyStringList", "Warnings", "Base", "Warnings of the last run", read_only=True),
)
PLANES_PROPS = (
    Prop("App::PropertyLinkList", "Planes", "Base", "The cutting planes, in the order they cut",
         read_only=False, hidden=False),
    Prop("App::PropertyStringList", "DeletedPlanes", "Base", "Planes of the plan the user deleted (until the planes "
         "are planned again)", read_only=True),
)


def step_props(step_name: str) -> tuple[Prop, ...]:
    step = session.STEP_BY_NAME.get(step_name)
    planes = PLANES_PROPS if step is not None and session.PLANE_STEP in step.inputs else ()
    params = tuple(q for p in fields_of(step_name) for q in p.props())
    return BASE_PROPS + planes + params + view_of(step_name).props


def _warnings(result) -> list[str]:
    for holder in (result, getattr(result, "report", None)):
        w = getattr(holder, "warnings", None)
        if isinstance(w, list):
            return [str(x) for x in w]
    return []


class StepProxy(Stateless):
    """Proxy of every step object; which step it runs is its `StepName` property."""

    TYPE = "MoldTools::Step"

    def __init__(self, obj, step_name: str) -> None:
        obj.Proxy = self
        ensure_properties(obj, step_props(step_name))
        if "Placement" in obj.PropertiesList:
            obj.setEditorMode("Placement", 1)  # see StatelessProxy
        obj.ObjectType = self.TYPE
        obj.StepName = step_name
        # Planes are edited through the CuttingPlane objects, never by hand
        if "Planes" in obj.PropertiesList:
            obj.setEditorMode("Planes", 1)

    def onDocumentRestored(self, obj) -> None:
        ensure_properties(obj, step_props(obj.StepName))
        if "Placement" in obj.PropertiesList:
            obj.setEditorMode("Placement", 1)  # see StatelessProxy

    def execute(self, obj) -> None:
        import FreeCAD

        project = obj.getParentGroup()
        blocked = [o for o in obj.Inputs if getattr(o, "Status", "")]
        if blocked:  # the error is reported once, by the step that failed
            obj.Status, obj.ResultStamp = f"waiting for {blocked[0].Label}", ""
            return
        stamp = session.new_stamp()
        # on the status bar in the GUI (FreeCAD shows console messages there) while it runs
        FreeCAD.Console.PrintMessage(f"MoldTools: {obj.Label} ...\n")
        try:
            entry = session.run(project, obj.StepName, stamp)
            view_of(obj.StepName).write(obj, entry.result, project)
        except KeyboardInterrupt:  # the user's Cancel (session.set_runner): no result, not an error
            obj.Status, obj.ResultStamp = "cancelled", ""
            FreeCAD.Console.PrintWarning(f"MoldTools: {obj.Label} cancelled\n")
            return
        except (InputError, GeometryError) as exc:
            # no exception to FreeCAD: it would print a traceback for what is a user's error
            obj.Status = exc.message() if isinstance(exc, InputError) else str(exc)
            obj.ResultStamp = ""  # no result: later steps wait, none uses an old one
            FreeCAD.Console.PrintError(f"MoldTools {obj.Label}: {obj.Status}\n")
            return
        except Exception as exc:  # noqa: BLE001 - a fault of ours (or of memory): one message, the details in a file
            obj.Status = f"internal error ({type(exc).__name__}: {exc}); {error_log(obj.Label)}"
            obj.ResultStamp = ""
            FreeCAD.Console.PrintError(f"MoldTools {obj.Label}: {obj.Status}\n")
            return
        obj.ResultStamp = stamp
        obj.Seconds = entry.seconds
        FreeCAD.Console.PrintMessage(f"MoldTools: {obj.Label} done in {entry.seconds:.1f} s\n")
        obj.Status = ""
        obj.Warnings = _warnings(entry.result)


def error_log(what: str) -> str:
    """The traceback of the exception being handled appended to MoldTools-errors.log in
    FreeCAD's user folder (not to the Report view: a user is shown one message); returns the
    sentence that points there."""
    import traceback
    from pathlib import Path

    import FreeCAD

    path = Path(FreeCAD.getUserAppDataDir()) / "MoldTools-errors.log"
    try:
        with path.open("a", encoding="utf-8") as log:
            log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {what}\n{traceback.format_exc()}\n")
    except OSError:
        return "its details could not be written: please report the message"
    return f"the details are in {path}: please report them"


def make_step(doc, project, step_name: str, inputs: list):
    """Add the object of `step_name` to `doc` and `project`, linked to `inputs`."""
    view = view_of(step_name)
    obj = doc.addObject(view.type, view.name)
    StepProxy(obj, step_name)
    obj.Inputs = inputs
    project.addObject(obj)
    return obj
