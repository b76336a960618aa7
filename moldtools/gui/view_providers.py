"""View providers: icons, and the centerline drawn with one colour per generation.

Stateless like the App proxies; the module path is saved in GuiDocument.xml: keep it.
"""

from __future__ import annotations

from moldtools.fc.properties import Stateless
from moldtools.gui.icons import icon_path

# Generation 0 (trachea) red, main bronchi orange, lobar yellow, segmental green, then
# blue, purple, grey; deeper generations reuse the palette.
GENERATION_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.80, 0.10, 0.10),
    (0.95, 0.50, 0.05),
    (0.85, 0.75, 0.05),
    (0.15, 0.65, 0.20),
    (0.10, 0.40, 0.85),
    (0.55, 0.25, 0.75),
    (0.40, 0.40, 0.40),
)


def generation_colour(generation: int) -> tuple[float, float, float]:
    return GENERATION_COLOURS[generation % len(GENERATION_COLOURS)]


def edge_colours(obj) -> list[tuple[float, float, float]]:
    """One colour per edge of the Centerline's Shape (wire i is branch i of the tree)."""
    from moldtools.fc.centerline import CenterlineProxy

    tree = CenterlineProxy.tree(obj)
    wires = obj.Shape.Wires
    if len(wires) != len(tree.branches):
        return []
    colours: list[tuple[float, float, float]] = []
    for wire, branch in zip(wires, tree.branches):
        colours += [generation_colour(branch.generation)] * len(wire.Edges)
    return colours


class _LockedPlacement:
    """Inputs stay where the design put them: no Transform dragger (double-click or the
    Transform command), so a lumen or centerline cannot drift away from the other."""

    def doubleClicked(self, vobj) -> bool:
        return True  # handled: nothing to edit in the view

    def setEdit(self, vobj, mode: int = 0) -> bool:
        return False  # refused, whatever the mode (1 is FreeCAD's Transform)

    def unsetEdit(self, vobj, mode: int = 0) -> bool:
        return False


class _StatelessViewProvider(Stateless):
    ICON = "MoldTools"

    def __init__(self, vobj) -> None:
        vobj.Proxy = self

    def getIcon(self) -> str:
        return icon_path(self.ICON)


class ViewProviderLumen(_LockedPlacement, _StatelessViewProvider):
    """Lumen mesh: its icon; colour and transparency are set once by the import command."""

    ICON = "Lumen"


class ViewProviderCenterline(_LockedPlacement, _StatelessViewProvider):
    """Centerline polylines coloured by generation (per-edge LineColorArray, in 0.20 and 1.0)."""

    ICON = "Centerline"

    def __init__(self, vobj) -> None:
        vobj.LineWidth = 3.0
        vobj.PointSize = 2.0
        super().__init__(vobj)

    def attach(self, vobj) -> None:
        from pivy import coin

        # drawn over the 60 % transparent lumen, not faintly through it
        on_top = coin.SoDepthBuffer()
        on_top.function = coin.SoDepthBuffer.ALWAYS
        vobj.RootNode.insertChild(on_top, 0)
        self._colour(vobj)

    def updateData(self, obj, prop: str) -> None:
        if prop == "Shape" and obj.ViewObject is not None:
            self._colour(obj.ViewObject)

    @staticmethod
    def _colour(vobj) -> None:
        obj = vobj.Object
        if not getattr(obj, "TreeJson", "") or obj.Shape.isNull():
            return
        colours = edge_colours(obj)
        if colours:
            vobj.LineColorArray = colours


def _overlay(vobj):
    """A node drawn with the object (an arrow, labels) that follows its Visibility: nodes put
    straight under RootNode would stay when the object is hidden."""
    from pivy import coin

    switch = coin.SoSwitch()
    node = coin.SoSeparator()
    switch.addChild(node)
    switch.whichChild = 0 if vobj.Visibility else -1
    vobj.RootNode.addChild(switch)
    return switch, node


class _Overlaid:
    """View providers with an `_overlay`: shown and hidden with the object."""

    def onChanged(self, vobj, prop: str) -> None:
        switch = getattr(self, "_switch", None)
        if prop == "Visibility" and switch is not None:
            switch.whichChild = 0 if vobj.Visibility else -1


class ViewProviderStep(_LockedPlacement, _StatelessViewProvider):
    """A step object: the icon of its procedure step."""

    def getIcon(self) -> str:
        from moldtools.gui.icons import ICON_DIR

        obj = getattr(self, "_obj", None)
        name = obj.Name.rstrip("0123456789") if obj is not None else "Step"
        return icon_path(name if (ICON_DIR / f"{name}.svg").is_file() else "Step")

    def attach(self, vobj) -> None:
        self._obj = vobj.Object


class ViewProviderCriticality(_Overlaid, ViewProviderStep):
    """Critical edges drawn red and thick, each labelled with its theta and threshold."""

    def attach(self, vobj) -> None:
        super().attach(vobj)
        self._switch, self._labels = _overlay(vobj)
        self.updateData(vobj.Object, "Shape")

    def updateData(self, obj, prop: str) -> None:
        labels = getattr(self, "_labels", None)
        # the step writes its Shape before the labels: drawn again when either changes
        if prop not in ("Shape", "EdgeLabels") or labels is None or obj.ViewObject is None:
            return
        from pivy import coin

        obj.ViewObject.LineColor = (1.0, 0.0, 0.0)
        obj.ViewObject.LineWidth = 6.0
        labels.removeAllChildren()
        colour = coin.SoBaseColor()
        colour.rgb = (0.8, 0.0, 0.0)
        labels.addChild(colour)
        for edge, text in zip(obj.Shape.Edges, obj.EdgeLabels):
            node = coin.SoSeparator()
            at = coin.SoTranslation()
            at.translation = tuple(edge.CenterOfMass)
            label = coin.SoText2()
            label.string = text.split(": ", 1)[-1]
            node.addChild(at)
            node.addChild(label)
            labels.addChild(node)


class ViewProviderCuttingPlane(_StatelessViewProvider):
    """A cutting plane: a translucent square, red while enabled, grey when disabled, faint blue
    where the parts on its two sides were merged (it no longer parts the mold)."""

    ICON = "CuttingPlane"

    def attach(self, vobj) -> None:
        vobj.Transparency = 60
        self.editor = None

    def updateData(self, obj, prop: str) -> None:
        if prop in ("Shape", "Enabled", "MergedAcross") and obj.ViewObject is not None:
            merged = bool(getattr(obj, "MergedAcross", False))
            obj.ViewObject.ShapeColor = (0.55, 0.65, 0.9) if merged else (0.9, 0.2, 0.2) if obj.Enabled \
                else (0.6, 0.6, 0.6)
            obj.ViewObject.Transparency = 85 if merged else 60

    def doubleClicked(self, vobj) -> bool:
        import FreeCADGui as Gui

        Gui.ActiveDocument.setEdit(vobj.Object, 0)
        return True

    def setEdit(self, vobj, mode: int = 0) -> bool:
        """Mode 0: the constrained draggers (offset along the normal, tilt about the edge)."""
        if mode != 0:
            return False  # no free Transform: a plane moves only as the design allows
        import FreeCADGui as Gui

        from moldtools.gui.plane_dragger import PlaneDragger

        from moldtools.gui.plane_panel import PlaneEditPanel

        if Gui.Control.activeDialog():  # another step's panel is open: finish that first
            Gui.getMainWindow().statusBar().showMessage(
                "MoldTools: close the open task panel (OK or Cancel) before editing a cutting plane", 10000)
            return False
        self.editor = PlaneDragger(vobj.Object, Gui.ActiveDocument.ActiveView)
        vobj.Selectable = False  # the face lies on the draggers: let them be picked
        Gui.Control.showDialog(PlaneEditPanel(vobj.Object, self.editor))
        return True

    def unsetEdit(self, vobj, mode: int = 0) -> bool:
        import FreeCADGui as Gui

        if getattr(self, "editor", None) is not None:
            self.editor.remove()
            self.editor = None
            vobj.Selectable = True
            if Gui.Control.activeDialog():
                Gui.Control.closeDialog()  # the edit ended elsewhere (another object's edit, a script)
        return True


# one colour per part, in the order the parts come
PART_COLOURS = ((0.55, 0.75, 0.9), (0.95, 0.75, 0.45), (0.6, 0.85, 0.6), (0.85, 0.6, 0.85), (0.95, 0.9, 0.5),
                (0.6, 0.8, 0.8), (0.9, 0.6, 0.6), (0.75, 0.75, 0.55))


class ViewProviderMoldPart(_Overlaid, _LockedPlacement, _StatelessViewProvider):
    """A mold part with its pull direction drawn as an arrow from its centre; `explode`
    moves it (in the view only) along that direction."""

    ICON = "MoldPart"

    def attach(self, vobj) -> None:
        from pivy import coin

        self._shift = coin.SoTransform()
        vobj.RootNode.insertChild(self._shift, 0)
        self._switch, self._arrow = _overlay(vobj)
        self.updateData(vobj.Object, "PullDirection")

    def updateData(self, obj, prop: str) -> None:
        if prop not in ("PullDirection", "Mesh") or getattr(self, "_arrow", None) is None:
            return
        from pivy import coin

        self._arrow.removeAllChildren()
        if not obj.HasPull or obj.Mesh.CountFacets == 0:
            return
        box = obj.Mesh.BoundBox
        length = 0.6 * max(box.XLength, box.YLength, box.ZLength)
        d = obj.PullDirection
        c = box.Center
        tip = c + d * length
        colour = coin.SoBaseColor()
        colour.rgb = (0.1, 0.1, 0.1)
        style = coin.SoDrawStyle()
        style.lineWidth = 4
        coords = coin.SoCoordinate3()
        coords.point.setValues(0, 2, [tuple(c), tuple(tip)])
        line = coin.SoLineSet()
        line.numVertices.setValue(2)
        head = coin.SoSeparator()
        move = coin.SoTransform()
        move.translation = tuple(tip)
        move.rotation = coin.SbRotation(coin.SbVec3f(0, 1, 0), coin.SbVec3f(d.x, d.y, d.z))
        cone = coin.SoCone()
        cone.bottomRadius = 0.08 * length
        cone.height = 0.2 * length
        head.addChild(move)
        head.addChild(cone)
        for node in (colour, style, coords, line, head):
            self._arrow.addChild(node)

    def explode(self, vobj, offset) -> None:
        """Move the drawn part by `offset` (a FreeCAD.Vector); the object is not changed."""
        self._shift.translation = (offset.x, offset.y, offset.z)

    def exploded(self) -> tuple[float, float, float]:
        return tuple(self._shift.translation.getValue())


def attach_object(obj) -> None:
    """Give a MoldTools object of a project its view provider and look."""
    vobj = obj.ViewObject
    if vobj is None or isinstance(vobj.Proxy, _StatelessViewProvider):
        return
    kind = getattr(obj, "ObjectType", "")
    if kind == "MoldTools::CuttingPlane":
        ViewProviderCuttingPlane(vobj)
    elif kind == "MoldTools::MoldPart":
        ViewProviderMoldPart(vobj)
        parts = [o for o in obj.Document.Objects if getattr(o, "ObjectType", "") == kind]
        vobj.ShapeColor = PART_COLOURS[parts.index(obj) % len(PART_COLOURS)]
    elif kind == "MoldTools::Step":
        (ViewProviderCriticality if obj.StepName == "criticality" else ViewProviderStep)(vobj)
        if obj.StepName in ("body", "cutting_mesh", "frame", "tbt", "core"):
            vobj.Transparency = 70  # context, not the result to look at
        if obj.StepName in ("body", "cutting_mesh", "tree", "frame"):
            vobj.Visibility = False  # shown by their step's command
    elif kind == "MoldTools::Project":
        _StatelessViewProvider(vobj)


def attach_project(project) -> None:
    """View providers for every object of a new project."""
    attach_object(project)
    for obj in project.Group:
        attach_object(obj)


def register() -> None:
    """Objects that steps make during a recompute get their view provider here."""
    from moldtools.fc.view_hooks import register as hook

    for kind in ("MoldTools::CuttingPlane", "MoldTools::MoldPart"):
        hook(kind, lambda vobj: attach_object(vobj.Object))
