"""Editing a CuttingPlane in the 3D view: two constrained draggers, one moving the plane
along its normal (Offset), one turning it about its critical edge (Tilt).

Recipe of ARCHITECTURE ("Editing a plane in the 3D view"): coin's SoTranslate1Dragger and
SoRotateDiscDragger under SoTransforms in the view's scene graph, their callbacks registered
with `view.addDraggerCallback` (pivy's own `addFinishCallback` crashes FreeCAD) and removed
with `removeDraggerCallback` before the nodes go (FreeCAD segfaults otherwise). A motion
previews the plane alone; the finish shows the split it makes at once, then recomputes
the parts, in one undo transaction.
"""

from __future__ import annotations

import math
import time

import FreeCAD as App
import FreeCADGui as Gui
import numpy as np
from pivy import coin

from moldtools.fc.cutting_plane import base_record, edited_record, tilt_axis
from moldtools.fc.plane_edit import split_preview
from moldtools.fc.project import project_of
from moldtools.fc.session import step_objects
from moldtools.gui.progress import open_edit, recompute
from moldtools.gui.split_preview import SplitPreviewView


def _rotation(frm, to) -> "coin.SbRotation":
    return coin.SbRotation(coin.SbVec3f(*map(float, frm)), coin.SbVec3f(*map(float, to)))


class PlaneDragger:
    """The draggers of one plane while it is being edited (see the module docstring)."""

    def __init__(self, obj, view) -> None:
        self.obj, self.view = obj, view
        # drawn a tenth of the plane's size: big enough to grab, small beside the airway
        self.scale = max(obj.Size.Value / 10.0, 1.0)
        self.open = False
        self.preview, self.timings = None, {}
        self.panel = None  # the PlaneEditPanel showing this edit, told of each commit
        self.root = coin.SoSeparator()
        self.root.setName(NODE_NAME)  # findable in the scene (a test checks it is gone after)
        self.move = coin.SoTranslate1Dragger()  # along its local x
        self.turn = coin.SoRotateDiscDragger()  # about its local z
        self.places = []
        for dragger in (self.move, self.turn):
            sep = coin.SoSeparator()
            place = coin.SoTransform()
            place.scaleFactor = (self.scale,) * 3
            sep.addChild(place)
            sep.addChild(dragger)
            self.root.addChild(sep)
            self.places.append(place)
        self.place()
        self.handles = []
        for dragger in (self.move, self.turn):
            for kind, call in (("addMotionCallback", self.moved), ("addFinishCallback", self.finished)):
                self.handles.append((dragger, kind, view.addDraggerCallback(dragger, kind, call)))
        view.getSceneGraph().addChild(self.root)

    def place(self) -> None:
        """The draggers where the plane now stands, at rest: the arrow at its origin along its
        normal, the disc on its tilt axis; their moves count from its Offset and Tilt."""
        rec = edited_record(self.obj)
        point, axis = tilt_axis(self.obj, base_record(self.obj))
        self.start = (self.obj.Offset.Value, self.obj.Tilt.Value)
        for place, at, frm, to in zip(self.places, (rec.origin, point), ((1, 0, 0), (0, 0, 1)), (rec.normal, axis)):
            place.translation = tuple(map(float, at))
            place.rotation = _rotation(frm, to)
        self.move.translation = (0.0, 0.0, 0.0)
        self.turn.rotation = coin.SbRotation()

    def values(self) -> tuple[float, float]:
        """(Offset mm, Tilt deg) the draggers stand for."""
        dx = float(self.move.translation.getValue()[0]) * self.scale
        v = self.turn.rotation.getValue().multVec(coin.SbVec3f(1, 0, 0))
        angle = math.degrees(math.atan2(float(v[1]), float(v[0])))
        return self.start[0] + dx, self.start[1] + angle

    def moved(self, dragger=None) -> None:
        """Preview: the plane alone follows (the parts wait for the finish)."""
        self._open()
        self.obj.Offset, self.obj.Tilt = self.values()
        self.obj.recompute()

    def _open(self) -> None:
        if not self.open:
            open_edit(self.obj.Document, "Move cutting plane")
            self.open = True

    def finished(self, dragger=None) -> None:
        """The drag's release: the plane where the draggers stand, committed (`commit`)."""
        offset, tilt = self.values()
        self.commit(offset, tilt, bool(self.obj.Enabled))

    def commit(self, offset: float, tilt: float, enabled: bool) -> bool:
        """The plane at `offset` mm and `tilt` deg, cutting or not (`enabled`), set through
        Gui.doCommand (a macro replays it); first the preview of the split it now makes of
        the part it splits (drawn at once), then the parts it cuts made again and checked
        (one undo step); the status bar says which is on. `timings` (s from the start):
        preview shown, parts updated; `preview`: the SplitPreview shown (None if the plane
        split nothing). False if the recompute was cancelled (the plane back as it was)."""
        start = time.perf_counter()
        self._open()
        Gui.doCommand(f"_plane = App.ActiveDocument.getObject({self.obj.Name!r})")
        Gui.doCommand(f"_plane.Offset, _plane.Tilt, _plane.Enabled = '{offset!r} mm', '{tilt!r} deg', {enabled!r}")
        Gui.doCommand("_plane.recompute()")
        doc = self.obj.Document
        bar = Gui.getMainWindow().statusBar()
        project = project_of(self.obj)
        self.preview = split_preview(self.obj) if enabled else None
        shown = SplitPreviewView(self.view, self.preview, project) if self.preview is not None else None
        what = (f"preview of {self.preview.part} split by {self.obj.Label}" if shown is not None
                else f"{self.obj.Label} {'moved' if enabled else 'disabled'} (it splits no part)")
        bar.showMessage(f"MoldTools: {what}; recomputing the parts and the checks ...")
        self.view.redraw()
        Gui.updateGui()
        self.timings = {"preview_s": time.perf_counter() - start}
        App.Console.PrintMessage(f"MoldTools: {self.obj.Label} offset {self.obj.Offset.Value:.2f} mm, "
                                 f"tilt {self.obj.Tilt.Value:.2f} deg; {what} shown in "
                                 f"{self.timings['preview_s']:.2f} s; recomputing the parts\n")
        try:
            done = recompute(doc, f"Move {self.obj.Label}")  # cancelled: the plane back where it was
        finally:
            if shown is not None:
                shown.remove()
        self.open = False
        self.place()
        if self.panel is not None:
            self.panel.refresh()
        if not done:
            return False
        doc.commitTransaction()
        self.timings["parts_s"] = time.perf_counter() - start
        checks = step_objects(project).get("checks")
        verdict = "" if checks is None else "; checks passed" if checks.Passed else "; checks FAILED"
        bar.showMessage(f"MoldTools: parts updated in {self.timings['parts_s']:.1f} s{verdict}", 10000)
        return True

    def remove(self) -> None:
        """Callbacks first, then the nodes (see the module docstring)."""
        for dragger, kind, handle in self.handles:
            self.view.removeDraggerCallback(dragger, kind, handle)
        self.handles = []
        self.view.getSceneGraph().removeChild(self.root)


NODE_NAME = "MoldTools_PlaneDragger"


def screen_point(view, point) -> tuple[int, int]:
    """Pixel of a world point in the view, as coin's events count (x right, y up)."""
    x, y = view.getPointOnScreen(App.Vector(*map(float, point)))
    return int(x), int(y)


def drag(view, dragger_pos, to_pos) -> None:
    """Drag with the left mouse button from one pixel to another, through the viewer's own
    event handling (press, moves, release): what a user's hand does, for tests and macros."""
    events = view.getViewer().getSoEventManager()

    def send(event) -> None:
        event.setTime(coin.SbTime.getTimeOfDay())
        events.processEvent(event)

    steps = 8
    press = coin.SoMouseButtonEvent()
    press.setButton(coin.SoMouseButtonEvent.BUTTON1)
    press.setState(coin.SoButtonEvent.DOWN)
    press.setPosition(coin.SbVec2s(*dragger_pos))
    send(press)
    for i in range(1, steps + 1):
        p = np.round(np.add(dragger_pos, np.subtract(to_pos, dragger_pos) * i / steps)).astype(int)
        motion = coin.SoLocation2Event()
        motion.setPosition(coin.SbVec2s(int(p[0]), int(p[1])))
        send(motion)
    release = coin.SoMouseButtonEvent()
    release.setButton(coin.SoMouseButtonEvent.BUTTON1)
    release.setState(coin.SoButtonEvent.UP)
    release.setPosition(coin.SbVec2s(*map(int, to_pos)))
    send(release)
