"""A closed triangle mesh as a faceted B-rep solid with coplanar facets merged into one
planar face each (for the `--step-brep` STEP export).

Sewing one face per triangle (BRepBuilderAPI_Sewing) took 17-31 s per 20k triangles here,
and OCCT's ShapeUpgrade_UnifySameDomain on the sewn faces of a float32 part left faces
"unorientable" for BRepCheck (measured on the sample's A1: 7006 -> 6033 faces, invalid).
So the topology is built from the mesh's own: the triangles are grouped into planar regions
in numpy (edge neighbours with the same normal, the whole region within a few float32 steps
of one plane), each region's boundary loops become wires of shared edges (one TopoDS_Edge
per mesh edge, used by both faces beside it: the shell is closed without sewing), and each
region one planar face. A region that is not one outer loop with holes (it touches itself
at a vertex) is left as its triangles. Curved surfaces (the cavity, the lumen) keep one face
per triangle: a triangle and its neighbours there differ by far more than the angle below.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.mesh import TriMesh

# neighbours count as coplanar below this angle between their normals (rad): above the
# float32 noise of a flat face's facets (~1e-5 for 0.3 mm facets at 50 mm from the origin),
# far below the angle between facets of the finest curved surface here (~0.05)
_COPLANAR_RAD = 1e-3
# a region is planar if every corner lies within this many float32 steps (at the mesh's
# largest coordinate) of its plane: the corners are float32 numbers, a flat face's corners
# are off its plane by up to half a step each
_PLANE_STEPS = 8.0


def faceted_solid(mesh: TriMesh, name: str):
    """A valid OCCT solid bounded by planar faces, one per planar region of the (closed,
    outward) mesh; GeometryError naming `name` if OCCT does not accept it."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    tol = _PLANE_STEPS * float(np.spacing(np.float32(max(1.0, np.abs(mesh.vertices).max()))))
    solid = _build(mesh, planar_regions(mesh, tol))
    if not BRepCheck_Analyzer(solid).IsValid():
        raise GeometryError(f"{name}: its faceted B-rep is not a valid solid for OCCT; nothing written")
    return solid


def planar_regions(mesh: TriMesh, tol_mm: float) -> list[np.ndarray]:
    """The mesh's faces grouped into planar regions (arrays of face indices): edge-connected
    faces whose normals agree within `_COPLANAR_RAD`, kept as one region only if all its
    corners lie within `tol_mm` of its mean plane (else each face is a region of its own)."""
    faces = mesh.faces
    n = mesh.face_normals()
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    owner = np.repeat(np.arange(len(faces)), 3)
    key = directed[:, 0] * (len(mesh.vertices) + 1) + directed[:, 1]
    twin_key = directed[:, 1] * (len(mesh.vertices) + 1) + directed[:, 0]
    order = np.argsort(key)
    pos = np.searchsorted(key[order], twin_key)
    pos = np.minimum(pos, len(key) - 1)
    has = key[order][pos] == twin_key
    a, b = owner[has], owner[order][pos[has]]
    same = np.einsum("ij,ij->i", n[a], n[b]) > np.cos(_COPLANAR_RAD)
    graph = coo_matrix((np.ones(int(same.sum())), (a[same], b[same])), shape=(len(faces), len(faces)))
    count, label = connected_components(graph, directed=False)
    out, facets = [], _Facets(mesh)
    by_label = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[by_label], np.arange(count + 1))
    for k in range(count):
        members = by_label[bounds[k]:bounds[k + 1]]
        if len(members) > 1 and not _is_planar(mesh, facets, members, tol_mm):
            out.extend(members[:, None])
        else:
            out.append(members)
    return out


def _is_planar(mesh: TriMesh, facets: _Facets, members: np.ndarray, tol_mm: float) -> bool:
    normal, point = facets.plane(members)
    corners = mesh.vertices[np.unique(mesh.faces[members])]
    return bool(np.abs((corners - point) @ normal).max() <= tol_mm)


class _Facets:
    """Per-face data computed once: area-scaled normals (length 2 x area) and centroids."""

    def __init__(self, mesh: TriMesh) -> None:
        self.raw = mesh.face_normals(normalize=False)
        self.area2 = np.linalg.norm(self.raw, axis=1)
        self.centroid = mesh.triangles.mean(axis=1)

    def plane(self, members: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Area-weighted normal (outward, unit) and centroid of a region's faces."""
        normal = self.raw[members].sum(axis=0)
        normal /= np.linalg.norm(normal)
        w = self.area2[members]
        return normal, (self.centroid[members] * w[:, None]).sum(axis=0) / w.sum()


def _loops(mesh: TriMesh, members: np.ndarray) -> list[list[int]] | None:
    """The region's boundary as closed vertex loops, following the faces' winding (outer
    loop counter-clockwise about the outward normal, holes clockwise); None if a boundary
    vertex starts two boundary edges (the region touches itself there)."""
    f = mesh.faces[members]
    directed = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    inner = {(int(u), int(v)) for u, v in directed}
    nxt: dict[int, int] = {}
    for u, v in directed.tolist():
        if (v, u) in inner:
            continue  # shared by two faces of the region: not on its boundary
        if u in nxt:
            return None
        nxt[u] = v
    loops = []
    while nxt:
        start, loop = next(iter(nxt)), []
        v = start
        while True:
            loop.append(v)
            v = nxt.pop(v)
            if v == start:
                break
        loops.append(loop)
    return loops


def _build(mesh: TriMesh, regions: list[np.ndarray]):
    """The solid: shared vertices and edges, one planar face per region."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt
    from OCP.TopoDS import TopoDS_Shell, TopoDS_Solid, TopoDS_Vertex, TopoDS_Wire

    builder = BRep_Builder()
    points = mesh.vertices.tolist()
    vertices: dict[int, TopoDS_Vertex] = {}
    edges: dict[tuple[int, int], object] = {}

    def vertex(i: int):
        if i not in vertices:
            v = TopoDS_Vertex()
            builder.MakeVertex(v, gp_Pnt(*points[i]), _OCCT_CONFUSION)
            vertices[i] = v
        return vertices[i]

    def edge(u: int, v: int):
        key = (u, v) if u < v else (v, u)
        if key not in edges:
            edges[key] = BRepBuilderAPI_MakeEdge(vertex(key[0]), vertex(key[1])).Edge()
        e = edges[key]
        return e if (u, v) == key else e.Reversed()

    def wire(loop: list[int]):
        w = TopoDS_Wire()
        builder.MakeWire(w)
        for u, v in zip(loop, loop[1:] + loop[:1]):
            builder.Add(w, edge(u, v))
        w.Closed(True)
        return w

    facets = _Facets(mesh)

    def planar_face(group: np.ndarray, outer: list[int], holes: list[list[int]]):
        normal, point = facets.plane(group)
        make = BRepBuilderAPI_MakeFace(gp_Pln(gp_Pnt(*point), gp_Dir(*normal)), wire(outer), True)
        for hole in holes:
            make.Add(wire(hole))
        face = make.Face()
        if len(group) > 1:
            # the corners of a merged face lie a little off its plane: its vertices and edges
            # say so (only these: a needle triangle elsewhere keeps OCCT's 1e-7, or its edges
            # would lie within tolerance of each other)
            corners = [i for loop in [outer, *holes] for i in loop]
            off = float(np.abs((mesh.vertices[corners] - point) @ normal).max())
            _widen(builder, face, max(_OCCT_CONFUSION, 2.0 * off))
        return face

    shell = TopoDS_Shell()
    builder.MakeShell(shell)
    for members in regions:
        for group, outer, holes in _faces_of(mesh, facets, members):
            face = planar_face(group, outer, holes)
            if len(group) > 1 and not BRepCheck_Analyzer(face).IsValid():
                # a boundary that passes within tolerance of itself (seen once in the 60k
                # sample's A6): its triangles instead, which share the region's edges
                for i in group:
                    builder.Add(shell, planar_face(group[i == group], mesh.faces[i].tolist(), []))
                continue
            builder.Add(shell, face)
    shell.Closed(True)
    solid = TopoDS_Solid()
    builder.MakeSolid(solid)
    builder.Add(solid, shell)
    return solid


# OCCT's Precision::Confusion, the tolerance of a new vertex or edge (mm)
_OCCT_CONFUSION = 1e-7


def _widen(builder, face, tol: float) -> None:
    """Raise the tolerance of a face, its edges and its vertices to at least `tol`."""
    from OCP import TopAbs
    from OCP.BRep import BRep_Tool
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    builder.UpdateFace(face, max(tol, BRep_Tool.Tolerance_s(face)))
    explorer = TopExp_Explorer(face, TopAbs.TopAbs_EDGE)
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current())
        if BRep_Tool.Tolerance_s(edge) < tol:
            builder.UpdateEdge(edge, tol)
        explorer.Next()
    explorer = TopExp_Explorer(face, TopAbs.TopAbs_VERTEX)
    while explorer.More():
        vertex = TopoDS.Vertex_s(explorer.Current())
        if BRep_Tool.Tolerance_s(vertex) < tol:
            builder.UpdateVertex(vertex, tol)
        explorer.Next()


def _faces_of(mesh: TriMesh, facets: _Facets, members: np.ndarray):
    """(faces, outer loop, holes) of each B-rep face a region makes: the region as one face
    if its boundary is one counter-clockwise loop (about its normal) and clockwise holes,
    else each of its triangles."""
    loops = _loops(mesh, members) if len(members) > 1 else None
    if loops is not None:
        normal, _ = facets.plane(members)
        areas = [_area(mesh, loop, normal) for loop in loops]
        outer = [k for k, a in enumerate(areas) if a > 0]
        if len(outer) == 1:
            k = outer[0]
            return [(members, loops[k], [loop for j, loop in enumerate(loops) if j != k])]
    return [(members[i:i + 1], mesh.faces[members[i]].tolist(), []) for i in range(len(members))]


def _area(mesh: TriMesh, loop: list[int], normal: np.ndarray) -> float:
    """Signed area of a vertex loop about `normal` (positive: counter-clockwise)."""
    p = mesh.vertices[loop]
    return float(np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0) @ normal) / 2
