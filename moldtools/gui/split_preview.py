"""The preview of a moved cutting plane's split, drawn in the 3D view until the parts are
made again: the two halves of the part it splits (`moldtools.fc.plane_edit.split_preview`)
as two coloured meshes in the scene graph, the current parts they stand for hidden. No
document object: nothing to undo, nothing saved."""

from __future__ import annotations

import numpy as np
from pivy import coin

# positive side green, negative side magenta: told apart from the parts' pastel colours
COLOURS = ((0.1, 0.75, 0.3), (0.85, 0.2, 0.75))


NODE_NAME = "MoldTools_SplitPreview"


def _mesh_node(mesh, colour) -> coin.SoSeparator:
    sep = coin.SoSeparator()
    material = coin.SoMaterial()
    material.diffuseColor = colour
    hints = coin.SoShapeHints()  # closed solids, outward faces: lit on both sides, no back faces
    hints.vertexOrdering = coin.SoShapeHints.COUNTERCLOCKWISE
    hints.shapeType = coin.SoShapeHints.SOLID
    coords = coin.SoCoordinate3()
    coords.point.setValues(0, len(mesh.vertices), mesh.vertices.astype(np.float32).tolist())
    faces = coin.SoIndexedFaceSet()
    index = np.hstack([mesh.faces.astype(np.int32), -np.ones((len(mesh.faces), 1), np.int32)]).ravel()
    faces.coordIndex.setValues(0, len(index), index.tolist())
    for node in (material, hints, coords, faces):
        sep.addChild(node)
    return sep


class SplitPreviewView:
    """The halves of a `SplitPreview` drawn in `view`; `remove` takes them away and shows the
    parts again (those still in the document)."""

    def __init__(self, view, preview, project) -> None:
        from moldtools.fc.mold_part import part_objects

        self.view, self.preview = view, preview
        self.root = coin.SoSeparator()
        self.root.setName(NODE_NAME)  # findable in the scene (a test checks it is gone after)
        for half, colour in zip(preview.halves, COLOURS):
            self.root.addChild(_mesh_node(half, colour))
        # the final parts that stand for the split part (the preview replaces them)
        self.doc = project.Document
        hidden = [p for p in part_objects(project) if p.PartName in preview.members and p.ViewObject.Visibility]
        for part in hidden:
            part.ViewObject.Visibility = False
        self.hidden = [p.Name for p in hidden]
        view.getSceneGraph().addChild(self.root)

    def remove(self) -> None:
        self.view.getSceneGraph().removeChild(self.root)
        for name in self.hidden:
            part = self.doc.getObject(name)  # None if the recompute removed that part
            if part is not None:
                part.ViewObject.Visibility = True
        self.hidden = []
