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


class _StatelessViewProvider(Stateless):
    ICON = "MoldTools"

    def __init__(self, vobj) -> None:
        vobj.Proxy = self

    def getIcon(self) -> str:
        return icon_path(self.ICON)


class ViewProviderLumen(_StatelessViewProvider):
    """Lumen mesh: its icon; colour and transparency are set once by the import command."""

    ICON = "Lumen"


class ViewProviderCenterline(_StatelessViewProvider):
    """Centerline polylines coloured by generation (per-edge LineColorArray, in 0.20 and 1.0)."""

    ICON = "Centerline"

    def __init__(self, vobj) -> None:
        vobj.LineWidth = 3.0
        vobj.PointSize = 2.0
        super().__init__(vobj)

    def attach(self, vobj) -> None:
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
