"""Solids made printable as binary STL: what a reader of the float32 file gets is watertight.

A binary STL stores each corner as three float32 numbers, and a reader welds corners that are
exactly equal. A solid that is watertight in float64 can stop being so there: booleans leave
edges shorter than float32's resolution (about 6e-5 mm at 500 mm from the origin, 1.2e-4 mm
beyond 1024 mm, where scanners put patients), whose corners then fuse; or a part touching
itself at a point or an edge closer than that.

`printable` makes the solid float32 by construction instead of hoping the rounding is kind:
corners are snapped to float32, equal ones welded, faces that collapsed (two corners equal)
dropped, and pairs of faces that became the same triangle in opposite directions (a flat
membrane) dropped; what is left is checked edge by edge. Where two sheets still fuse (a
self-touching edge or corner, which no collapse can resolve), the corners there are moved
apart into their own faces by a few float32 steps at their own coordinates, and the snap is
tried again. Where that does not part them either (a knot of sliver faces a boolean left,
whose corners snap into a closed pocket glued to the surface: sample seed 9 at 100k), the
solid's edges shorter than a few float32 steps are collapsed (manifold3d's `simplify`, which
keeps the solid manifold) and the snap is tried on that. The result is the snapped mesh
itself, so what is checked is what is written.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.errors import GeometryError
from moldtools.core.io.mesh_io import equal_point_groups, weld_vertices
from moldtools.core.geometry.mesh import TriMesh

# float32 corners move a solid's volume by ~1e-7 of itself; more means the file is not the solid
READ_BACK_REL = 1e-5
# rounds of pulling fused corners apart; each doubles the step, from _STEPS_ULP float32 steps
# (a few ulp clear the rounding at the corner's own magnitude, whatever the scanner's
# coordinates): 4 + 8 + 16 + 32 = 60 ulp in all, 0.007 mm at 2000 mm from the origin, far
# below the 0.05 mm the walls and offset are held to
_SEPARATE_ROUNDS = 4
_STEPS_ULP = 4.0
# the tolerances of the last resort, collapsing short edges, in float32 steps at the solid's
# largest coordinate: the same 4..64 steps as the rounds above (a corner moves less than that)
_SIMPLIFY_ULP = (4.0, 16.0, 64.0)


def as_written(mesh: TriMesh) -> TriMesh:
    """The mesh as a reader of its binary STL gets it: float32 corners, equal ones welded."""
    return weld_vertices(TriMesh(mesh.vertices.astype(np.float32).astype(np.float64), mesh.faces))


def _snapped(mesh: TriMesh) -> TriMesh:
    """`as_written`, without the faces that collapsed and without flat pairs of opposite faces."""
    welded = as_written(mesh)
    f = welded.faces
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    # a face and its reverse on the same three corners enclose nothing: both go
    key = np.sort(f, axis=1)
    even = _even_permutation(f, key)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    pairs = counts[inverse] == 2
    balanced = np.bincount(inverse, weights=np.where(even, 1.0, -1.0), minlength=len(counts)) == 0
    f = f[~(pairs & balanced[inverse])]
    used = np.unique(f)
    remap = np.full(len(welded.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriMesh(welded.vertices[used], remap[f])


def _even_permutation(faces: np.ndarray, sorted_faces: np.ndarray) -> np.ndarray:
    """Whether each face lists its corners as an even (cyclic) permutation of sorted order."""
    first = faces[:, 0] == sorted_faces[:, 0]
    second = faces[:, 0] == sorted_faces[:, 1]
    # even: (a,b,c), (b,c,a), (c,a,b) for a < b < c
    return np.where(first, faces[:, 1] == sorted_faces[:, 1],
                    np.where(second, faces[:, 1] == sorted_faces[:, 2], faces[:, 1] == sorted_faces[:, 0]))


def _bad_vertices(mesh: TriMesh) -> np.ndarray:
    """Vertices of the edges that are not used once in each direction."""
    directed = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = len(mesh.vertices) + 1
    key = directed[:, 0] * n + directed[:, 1]
    uniq, counts = np.unique(key, return_counts=True)
    twin = directed[:, 1] * n + directed[:, 0]
    pos = np.minimum(np.searchsorted(uniq, twin), len(uniq) - 1)
    ok = (counts[np.searchsorted(uniq, key)] == 1) & (uniq[pos] == twin) & (counts[pos] == 1)
    return np.unique(directed[~ok])


def _separate(mesh: TriMesh, fused: np.ndarray, steps_ulp: float) -> TriMesh:
    """Move the vertices `fused` by `steps_ulp` float32 steps (at their own coordinates)
    towards the centroid of their own neighbours, i.e. into their own faces."""
    v = mesh.vertices.copy()
    src, dst = mesh.faces.ravel(), mesh.faces[:, [1, 2, 0]].ravel()
    count = np.bincount(src, minlength=len(v))[fused]
    centroid = np.stack([np.bincount(src, weights=v[dst, k], minlength=len(v))[fused] for k in range(3)], axis=1)
    step = centroid / np.maximum(count, 1)[:, None] - v[fused]
    ulp = np.spacing(np.abs(v[fused]).max(axis=1).astype(np.float32)).astype(np.float64)
    v[fused] += (steps_ulp * ulp)[:, None] * step / np.maximum(np.linalg.norm(step, axis=1), 1e-300)[:, None]
    return TriMesh(v, mesh.faces)


def printable(name: str, mesh: TriMesh) -> TriMesh:
    """`mesh` if its STL reads back watertight, else its float32-snapped form (see the module
    docstring; moves no corner by more than 64 float32 steps at its coordinates); GeometryError if no such form
    is found or the mesh was not a closed solid to begin with."""
    written = as_written(mesh)
    if written.is_watertight():
        if abs(written.volume() - mesh.volume()) <= READ_BACK_REL * abs(mesh.volume()):
            return mesh
        # watertight, but float32 moves its volume: a part thinner than a few float32 steps
        # somewhere (a knife edge far from the origin); what the file holds is the part
        snapped = _snapped(mesh)
        if snapped.n_faces and snapped.is_watertight():
            return snapped
    if not mesh.is_watertight():
        raise GeometryError(f"{name} is not a closed solid (open or non-manifold edges); nothing written")
    current = mesh
    for k in range(_SEPARATE_ROUNDS):
        snapped = _snapped(current)
        if snapped.n_faces and snapped.is_watertight():
            return snapped
        # every float64 corner that snaps onto a corner of an edge still fused
        v32 = current.vertices.astype(np.float32).astype(np.float64)
        group, _ = equal_point_groups(np.vstack([v32, snapped.vertices[_bad_vertices(snapped)]]))
        fused = np.flatnonzero(np.isin(group[: len(v32)], group[len(v32):]))
        current = _separate(current, fused, _STEPS_ULP * 2.0**k)
    ulp = float(np.spacing(np.float32(np.abs(mesh.vertices).max())))
    for steps in _SIMPLIFY_ULP:
        snapped = _snapped(TriMesh.from_manifold(mesh.to_manifold().simplify(steps * ulp)))
        if (snapped.n_faces and snapped.is_watertight()
                and abs(snapped.volume() - mesh.volume()) <= READ_BACK_REL * abs(mesh.volume())):
            return snapped
    raise GeometryError(f"{name} is not watertight once written as STL (float32), even after moving its "
                        "fused corners apart; nothing written")

