"""The procedure's commands `MoldTools_<Step>`, one per group of pipeline steps, in order.

`PROCEDURE` names the paper's steps and the pipeline steps each runs; a pipeline step no
entry names (one added to `moldtools.core.pipeline.STEPS` later) gets a command of its own
after the command of the step before it, so new steps appear in the toolbar without code
here. Each command opens a `StepPanel` with its steps' parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import FreeCAD as App
import FreeCADGui as Gui

from moldtools.core.pipeline import STEP_NAMES
from moldtools.gui.icons import ICON_DIR, icon_path


@dataclass(frozen=True)
class ProcedureStep:
    """One command: name (MoldTools_<name>), menu text, tooltip, and the steps it runs."""

    name: str
    text: str
    tooltip: str
    steps: tuple[str, ...]

    @property
    def command(self) -> str:
        return f"MoldTools_{self.name}"

    @property
    def icon(self) -> str:
        return icon_path(self.name if (ICON_DIR / f"{self.name}.svg").is_file() else "Step")


PROCEDURE: tuple[ProcedureStep, ...] = (
    ProcedureStep("MainPlane", "Main plane", "Simplify the centerline and fit the main plane through it "
                  "(paper 3.2.1); makes the MoldProject of the airway", ("tree", "frame")),
    ProcedureStep("TBTPart", "TBT part", "Offset the lumen by the wall and add the connection disk: the "
                  "silicone TBT part (paper 2.2)", ("tbt",)),
    ProcedureStep("MainBody", "Main body", "Box around the TBT part minus the cavity and the core plate "
                  "(paper 3.2.2)", ("body",)),
    ProcedureStep("CuttingMesh", "Cutting mesh and criticality", "Cutting mesh on the main plane lifted onto the "
                  "centerline (parts A and B), and theta of every centerline edge (Eq. 1)",
                  ("cutting_mesh", "criticality")),
    ProcedureStep("CuttingPlanes", "Cutting planes", "One cutting plane per run of critical edges, in the order "
                  "of Fig. 13; each plane can be moved, tilted or disabled", ("cutting_planes",)),
    ProcedureStep("MoldParts", "Mold parts", "Cut the sub-parts, find each part's pull direction, add extra cuts "
                  "where a part does not come off", ("parts", "pulls")),
    ProcedureStep("Core", "Core", "Complete lumen and plate: the dissolvable core (paper 3.4)", ("core",)),
    ProcedureStep("Finishing", "Finishing", "Vents from every pocket of trapped air, the bolts' tapped "
                  "holes in the parts under the core plate, and the registration pins on the parting faces", ("finishing", "vents", "bolts", "pins", "chamfers")),
    ProcedureStep("AssemblyCheck", "Assembly check", "Blocking graph of the rigid parts along their pulls, "
                  "the removal order, and the self-checks", ("assembly", "checks")),
)


def procedure() -> list[ProcedureStep]:
    """The commands whose steps exist in the pipeline, plus one per step no command names."""
    named = {s for p in PROCEDURE for s in p.steps}
    out = [ProcedureStep(p.name, p.text, p.tooltip, tuple(s for s in p.steps if s in STEP_NAMES))
           for p in PROCEDURE]
    for i, step in enumerate(STEP_NAMES):
        if step in named:
            continue
        before = STEP_NAMES[i - 1] if i else None
        at = next((k + 1 for k, p in enumerate(out) if before in p.steps), len(out))
        name = "".join(w[:1].upper() + w[1:] for w in step.split("_"))
        out.insert(at, ProcedureStep(name, step.replace("_", " ").capitalize(), f"Run the {step} step", (step,)))
    return [p for p in out if p.steps]


def airway_objects(doc):
    """(lumen, centerline) of the document, or None."""
    from moldtools.fc.centerline import CenterlineProxy
    from moldtools.fc.lumen import LumenProxy

    if doc is None:
        return None
    lumens = [o for o in doc.Objects if getattr(o, "ObjectType", "") == LumenProxy.TYPE]
    lines = [o for o in doc.Objects if getattr(o, "ObjectType", "") == CenterlineProxy.TYPE]
    return (lumens[-1], lines[-1]) if lumens and lines else None


def active_project(doc):
    """The project of the selection, else the document's last one, else None."""
    from moldtools.fc.project import project_of, projects

    if doc is None:
        return None
    for sel in Gui.Selection.getSelection(doc.Name):
        project = project_of(sel)
        if project is not None:
            return project
    found = projects(doc)
    return found[-1] if found else None


def inputs_ready(doc, steps: tuple[str, ...]) -> bool:
    """The steps before `steps` have results (or, for the first, an airway is imported)."""
    if doc is None or Gui.Control.activeDialog():
        return False
    project = active_project(doc)
    first = STEP_NAMES.index(steps[0])
    if project is None:
        return first == 0 and airway_objects(doc) is not None
    from moldtools.fc.session import step_objects

    objs = step_objects(project)
    return all(name in objs and objs[name].ResultStamp and not objs[name].Status for name in STEP_NAMES[:first])


class StepCommand:
    """MoldTools_<Step>: opens the step's task panel."""

    def __init__(self, step: ProcedureStep) -> None:
        self.step = step

    def GetResources(self) -> dict:
        return {"Pixmap": self.step.icon, "MenuText": self.step.text, "ToolTip": self.step.tooltip}

    def IsActive(self) -> bool:
        return inputs_ready(App.ActiveDocument, self.step.steps)

    def Activated(self) -> None:
        from moldtools.gui.step_panel import StepPanel

        Gui.Control.showDialog(StepPanel(self.step))


class RunAllCommand:
    """MoldTools_RunAll: every step (a project made if there is none), one undo step."""

    def GetResources(self) -> dict:
        return {"Pixmap": icon_path("RunAll"), "MenuText": "Run all steps",
                "ToolTip": "Run every step of the design on the imported airway (recompute the MoldProject)"}

    def IsActive(self) -> bool:
        return inputs_ready(App.ActiveDocument, (STEP_NAMES[0],))

    def Activated(self) -> None:
        from moldtools.gui.progress import open_edit, recompute
        from moldtools.gui.step_panel import ensure_project_command, report_errors

        doc = App.ActiveDocument
        open_edit(doc, "Run all steps")
        ensure_project_command(doc)
        if not recompute(doc, "Run all steps"):
            return
        doc.commitTransaction()
        errors = report_errors(active_project(doc))  # each is in the Report view already
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: {errors[0]}" if errors else
                                                    "MoldTools: all steps done", 10000)
