"""The step results of a MoldProject while FreeCAD runs: what `moldtools.core.pipeline`
would hold in its results dict, one step object at a time.

Results (meshes, records) are Python objects FreeCAD cannot store; they live here, per
project, next to the `ResultStamp` the step object got when it made them. A stamp that does
not match (a document reopened, an older file) means the result is not the object's: it is
made again from the inputs (recursively, without touching the objects), so a step can run
after a reopen without recomputing the document first. Each entry keeps the inputs it was
made from: the next run of that step gets them as `previous` (the reuse `run_steps` does).
"""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from moldtools.core.case import AirwayCase
from moldtools.core.geometry.lumen import LumenReport
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.pipeline import STEPS, Step
from moldtools.fc.mesh_bridge import from_fc_mesh
from moldtools.fc.step_params import params_from_objects

STEP_BY_NAME: dict[str, Step] = {s.name: s for s in STEPS}
# the step whose plane records become CuttingPlane objects
PLANE_STEP = "cutting_planes"


@dataclass
class StepEntry:
    """One step's result, the stamp of the object it belongs to, and what it was made from."""

    stamp: str
    result: Any
    inputs: dict[str, Any]
    params: Any  # the DesignParams it ran with (all of them: a step may read any)
    seconds: float


@dataclass
class ProjectSession:
    """The results of one project's steps (see the module docstring)."""

    entries: dict[str, StepEntry] = field(default_factory=dict)
    # the entry each step's last run replaced: the object's own again after an undo or an
    # aborted (cancelled) recompute restores its stamp
    replaced: dict[str, StepEntry] = field(default_factory=dict)
    case_key: tuple | None = None
    case: AirwayCase | None = None


_SESSIONS: dict[tuple[str, str], ProjectSession] = {}


def _direct(label: str, work: Callable[[], Any]) -> Any:
    return work()


# how a step's function is run: called directly (freecadcmd, scripts); the GUI sets a runner
# (`set_runner`) that keeps the window responsive while it runs and, when the user cancels,
# stops it at its next checkpoint (it installs its check with `moldtools.core.cancel.watching`,
# as run_steps does with its `cancelled`): KeyboardInterrupt, the step object records "cancelled"
_runner: Callable[[str, Callable[[], Any]], Any] = _direct


def set_runner(runner: Callable[[str, Callable[[], Any]], Any] | None) -> None:
    """`runner(label, work)` returns `work()`; None: the direct call again."""
    global _runner
    _runner = runner or _direct


class _ClosedDocuments:
    """Drops the results of a document's projects when it closes (a reopened document of
    the same name starts empty: its stamps decide what is reused, see the module docstring)."""

    def slotDeletedDocument(self, doc) -> None:
        for key in [k for k in _SESSIONS if k[0] == doc.Name]:
            del _SESSIONS[key]


_observer: _ClosedDocuments | None = None


def session_for(project) -> ProjectSession:
    global _observer
    if _observer is None:
        import FreeCAD

        _observer = _ClosedDocuments()
        FreeCAD.addDocumentObserver(_observer)
    return _SESSIONS.setdefault((project.Document.Name, project.Name), ProjectSession())


def forget(project) -> None:
    """Drop a project's results (its document closes, or it is deleted)."""
    _SESSIONS.pop((project.Document.Name, project.Name), None)


def new_stamp() -> str:
    return uuid.uuid4().hex


def step_objects(project) -> dict[str, Any]:
    """Step name -> its document object, for the objects of `project`."""
    return {o.StepName: o for o in project.Group if "StepName" in o.PropertiesList}


def airway_case(project) -> AirwayCase:
    """The AirwayCase of the project's Lumen and Centerline objects (made once per content)."""
    session = session_for(project)
    lumen, centerline = project.Lumen, project.Centerline
    # a document from before InputOrigin holds the file's coordinates: its origin is 0
    origin = tuple(lumen.InputOrigin) if "InputOrigin" in lumen.PropertiesList else (0.0, 0.0, 0.0)
    key = (lumen.Name, lumen.Mesh.CountFacets, round(lumen.Mesh.Volume, 6), centerline.TreeJson, origin)
    if session.case_key != key:
        report = json.loads(lumen.Report)
        report["bbox_mm"] = tuple(report["bbox_mm"])
        session.case = AirwayCase(from_fc_mesh(lumen.Mesh), LumenReport(**report),
                                  CenterlineTree.from_json(centerline.TreeJson), np.array(origin))
        session.case_key = key
    return session.case


def planes(project):
    """The design's plane records: None while no CuttingPlane was edited or deleted (then the theta
    planes and the refinement's are the design, as in `run_design` without planes), else
    every plane's edited record, in order."""
    from moldtools.fc.cutting_plane import design_records

    holders = [o for o in step_objects(project).values() if "Planes" in o.PropertiesList]
    return design_records(holders[0].Planes, bool(holders[0].DeletedPlanes)) if holders else None


def merge_pairs(obj) -> list[tuple[str, str]]:
    """The (taken, into) pairs the automatic design merged, as its step object keeps them."""
    return [tuple(p.split(">", 1)) for p in obj.MergePairs]


def result(project, step_name: str):
    """The result of a step of `project`: the cached one if it is the object's, else made now."""
    obj = step_objects(project)[step_name]
    session = session_for(project)
    for entry in (session.entries.get(step_name), session.replaced.get(step_name)):
        if entry is not None and entry.stamp == obj.ResultStamp:
            return entry.result
    return run(project, step_name, obj.ResultStamp).result


def run(project, step_name: str, stamp: str) -> StepEntry:
    """Run one step on its inputs' results (made where missing) and keep it under `stamp`."""
    step = STEP_BY_NAME[step_name]
    session = session_for(project)
    params = params_from_objects(step_objects(project))
    edited = planes(project)
    inputs: dict[str, Any] = {}
    for name in step.inputs:
        if name == "case":
            inputs[name] = airway_case(project)
        elif name == "params":
            inputs[name] = params
        elif name == "planes":
            # the plane step always plans from theta: its records are what the user edits
            inputs[name] = None if step_name == PLANE_STEP else edited
        elif name == "merges":
            # an edited design merges again what the automatic one merged (kept on the step's
            # object, saved with the document), so an edit changes only the parts it touches
            inputs[name] = None if edited is None else merge_pairs(step_objects(project)[step_name])
        elif name == PLANE_STEP and edited is not None:
            inputs[name] = edited  # the edited records replace the plan (as run_steps does)
        elif name != "previous":
            inputs[name] = result(project, name)
    old = session.entries.get(step_name)
    # what run_steps passes as `previous`, for the same case and parameters: the step's own
    # last result and the inputs it had then
    same = old is not None and old.params == params and old.inputs.get("case") is inputs.get("case")
    previous = {**old.inputs, step_name: old.result} if same else None
    args = [previous if name == "previous" else inputs[name] for name in step.inputs]
    t0 = time.perf_counter()
    value = _runner(step_name, lambda: step.run(*args))
    entry = StepEntry(stamp, value, inputs, params, time.perf_counter() - t0)
    if old is not None:
        session.replaced[step_name] = old
    session.entries[step_name] = entry
    return entry


def results(project) -> dict[str, Any]:
    """Every step's result (made where missing) in the form of `run_steps`' results."""
    out: dict[str, Any] = {s.name: result(project, s.name) for s in STEPS}
    out.update(case=airway_case(project), params=params_from_objects(step_objects(project)),
               planes=planes(project))
    return out


def seconds(project) -> dict[str, float]:
    """Seconds of each step's last run in this session."""
    return {k: e.seconds for k, e in session_for(project).entries.items()}
