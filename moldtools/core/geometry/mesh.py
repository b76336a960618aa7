"""Triangle meshes as plain arrays, and the bridge to manifold3d for booleans.

`TriMesh` is the currency of every anatomical step: vertices (n, 3) float64 in mm and faces
(m, 3) int64 with counter-clockwise winding seen from outside (outward normals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass
class TriMesh:
    """An indexed triangle mesh in millimetres. Its arrays are not changed in place once made
    (every step makes new ones): the face normals, the solid and other data made from them are
    computed once, on first use (the assembly's contact search asks for the normals thousands
    of times), and made again when an array is set (`derived`)."""

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    @property
    def triangles(self) -> np.ndarray:
        """(m, 3, 3) corner coordinates."""
        return self.vertices[self.faces]

    def face_normals(self, normalize: bool = True) -> np.ndarray:
        """(m, 3) face normals: unit, or twice the face's area long (read-only arrays)."""
        cross = self.derived("cross", self._cross)
        return self.derived("unit", lambda: _read_only(cross / np.maximum(np.linalg.norm(cross, axis=1, keepdims=True),
                                                                          1e-300))) if normalize else cross

    def _cross(self) -> np.ndarray:
        t = self.triangles
        return _read_only(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))

    def face_areas(self) -> np.ndarray:
        return 0.5 * np.linalg.norm(self.face_normals(normalize=False), axis=1)

    def area(self) -> float:
        return float(self.face_areas().sum())

    def volume(self) -> float:
        """Signed volume (divergence theorem); positive for a closed, outward mesh."""
        t = self.triangles
        return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def edge_use_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Undirected edges (k, 2) and how many faces use each."""
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        edges, counts = np.unique(e, axis=0, return_counts=True)
        return edges, counts

    def is_watertight(self) -> bool:
        """Every edge is shared by exactly two faces, with opposite directions."""
        if self.n_faces == 0:
            return False
        directed = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        n = len(self.vertices) + 1
        key = np.sort(directed[:, 0] * n + directed[:, 1])
        if np.any(key[1:] == key[:-1]):
            return False  # a directed edge used twice: non-manifold or inconsistent winding
        rkey = directed[:, 1] * n + directed[:, 0]
        pos = np.minimum(np.searchsorted(key, rkey), len(key) - 1)
        return bool(np.all(key[pos] == rkey))

    def transformed(self, matrix: np.ndarray) -> "TriMesh":
        """Apply a 4x4 (or 3x4) affine transform."""
        m = np.asarray(matrix, dtype=np.float64)
        v = self.vertices @ m[:3, :3].T + m[:3, 3]
        faces = self.faces if np.linalg.det(m[:3, :3]) > 0 else self.faces[:, ::-1]
        return TriMesh(v, faces.copy())

    def derived(self, key, make):
        """`make()`, computed once per `key` while the mesh's arrays are the ones it was made
        from (for data read many times and never changed; not pickled)."""
        cached = self.__dict__.get("_derived", {}).get(key)
        if cached is not None and cached[0] is self.vertices and cached[1] is self.faces:
            return cached[2]
        return self._keep(key, make())

    def _keep(self, key, value):
        self.__dict__.setdefault("_derived", {})[key] = (self.vertices, self.faces, value)
        return value

    # --- manifold3d bridge -------------------------------------------------------------
    def to_manifold(self):
        """A `manifold3d.Manifold` in double precision; ValueError if not a valid manifold.

        Double precision matters: float32 moves a vertex at 300 mm by ~3e-5 mm, enough for
        faces that should coincide across solids to leave slivers in later booleans.
        The solid is kept with the mesh (manifold3d solids are immutable) while the mesh's
        arrays are the ones it was made from: building it checks and merges every edge
        (0.1 s at 300k faces), and a design converts each part back and forth many times.
        """
        return self.derived("solid", self._solid)

    def _solid(self):
        import manifold3d as m3d

        # nanobind wants writable, C-ordered arrays of exactly these dtypes
        mesh = m3d.Mesh64(
            vert_properties=np.require(self.vertices, np.float64, ["C", "W"]),
            tri_verts=np.require(self.faces, np.uint64, ["C", "W"]),
        )
        try:
            solid = m3d.Manifold(mesh)
        except m3d.ManifoldError as exc:  # manifold3d 4 raises where 3.x set a status
            raise ValueError(f"mesh is not a valid manifold: {exc.code}") from exc
        return solid

    @staticmethod
    def from_manifold(solid) -> "TriMesh":
        mesh = solid.to_mesh64()
        out = TriMesh(np.array(mesh.vert_properties[:, :3]), np.array(mesh.tri_verts, dtype=np.int64))
        out._keep("solid", solid)
        return out

    def __getstate__(self) -> dict:
        return {"vertices": self.vertices, "faces": self.faces}  # the solid and `derived` are caches, not state


def box_centre(solid) -> np.ndarray:
    """The middle of a manifold3d solid's bounding box (where a report names a piece: no mesh
    is extracted, so it costs nothing however many pieces there are)."""
    box = np.asarray(solid.bounding_box(), float)
    return 0.5 * (box[:3] + box[3:])
