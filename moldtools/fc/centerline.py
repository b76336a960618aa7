"""The Centerline document object: the centerline tree (paper 4.1) stored as JSON.

A `Part::FeaturePython` whose `TreeJson` property is the whole `CenterlineTree`; `execute`
derives the Shape (one polyline per branch, in tree order, as one compound) and the
read-only summary properties from it, so the saved tree is the single source of truth.
Module path saved in files: keep it.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.fc.properties import Prop, StatelessProxy


def branch_polylines(tree: CenterlineTree) -> list[np.ndarray]:
    """Each branch's points without consecutive duplicates (OCCT refuses zero-length edges)."""
    out = []
    for b in tree.branches:
        keep = np.r_[True, np.linalg.norm(np.diff(b.points, axis=0), axis=1) > 1e-9]
        pts = b.points[keep]
        if len(pts) < 2:
            raise GeometryError(f"centerline branch {b.id} has fewer than two distinct points")
        out.append(pts)
    return out


def tree_shape(tree: CenterlineTree):
    """A compound of one wire per branch, in `tree.branches` order."""
    import FreeCAD
    import Part

    wires = [Part.makePolygon([FreeCAD.Vector(*p) for p in pts.tolist()]) for pts in branch_polylines(tree)]
    return Part.makeCompound(wires)


class CenterlineProxy(StatelessProxy):
    """Proxy of a Centerline object: Shape and summary derived from `TreeJson`."""

    TYPE = "MoldTools::Centerline"
    PROPERTIES = (
        Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
        Prop("App::PropertyFile", "SourceFile", "Centerline", "Centerline file the tree was built from", read_only=True),
        Prop("App::PropertyLink", "Lumen", "Centerline", "Lumen used to trim the tree and measure radii", read_only=True),
        Prop("App::PropertyString", "TreeJson", "Centerline", "The centerline tree (JSON)", hidden=True),
        Prop("App::PropertyInteger", "BranchCount", "Centerline", "Number of branches", read_only=True),
        Prop("App::PropertyInteger", "Bifurcations", "Centerline", "Branch points (two or more children)", read_only=True),
        Prop("App::PropertyInteger", "Endpoints", "Centerline", "Distal ends of terminal branches", read_only=True),
        Prop("App::PropertyInteger", "Points", "Centerline", "Distinct centerline points", read_only=True),
        Prop("App::PropertyInteger", "MaxGeneration", "Centerline", "Deepest generation (trachea = 0)", read_only=True),
        Prop("App::PropertyVector", "Root", "Centerline",
             "Upper end of the trachea (mm, in the design's place: the file's coordinates less Lumen.InputOrigin)",
             read_only=True),
        Prop("App::PropertyStringList", "Warnings", "Centerline", "Repairs made while building the tree", read_only=True),
    )

    @staticmethod
    def tree(obj) -> CenterlineTree:
        return CenterlineTree.from_json(obj.TreeJson)

    def execute(self, obj) -> None:
        import FreeCAD

        tree = self.tree(obj)
        obj.Shape = tree_shape(tree)
        obj.BranchCount = len(tree.branches)
        obj.Bifurcations = len(tree.bifurcations)
        obj.Endpoints = len(tree.endpoints)
        obj.Points = tree.n_points
        obj.MaxGeneration = tree.max_generation
        obj.Root = FreeCAD.Vector(*tree.root_point.tolist())
        obj.Warnings = list(tree.warnings)


def make_centerline(doc, tree: CenterlineTree, source_file: str, lumen=None, name: str = "Centerline"):
    """Add a Centerline object holding `tree` to `doc` (linked to the `lumen` object, if given)."""
    obj = doc.addObject("Part::FeaturePython", name)
    CenterlineProxy(obj)
    obj.ObjectType = CenterlineProxy.TYPE
    obj.SourceFile = str(source_file)
    obj.Lumen = lumen
    obj.TreeJson = tree.to_json()
    obj.recompute()
    return obj
