"""Exact point-to-mesh distance, closest points and signed distance.

A bounding-volume hierarchy (axis-aligned boxes, median split, 4 faces per leaf) over the
faces is traversed nearest-child-first for each query point, pruning every box farther than
the best face found so far; since a box's distance bounds its faces' distances from below,
the answer is exact. Point-to-triangle distance is Ericson's closest-point-on-triangle
(Real-Time Collision Detection, 5.1.5). The sign uses the angle-weighted pseudonormal of the
closest feature (face, edge or vertex), correct everywhere for a closed, consistently
oriented mesh (Baerentzen & Aanaes, IEEE TVCG 2005).

Build and traversal are compiled with numba (a dependency of cadquery): per-point tree
descent in vectorised numpy or a cKDTree needs hundreds of candidate faces per point to
certify exactness at 2 mm from a fine mesh (measured: ~100 us per point at 177k faces),
the compiled traversal needs a few microseconds.
"""

from __future__ import annotations

import numba
import numpy as np

from moldtools.core.mesh import TriMesh

# closest-feature codes returned per query: which part of the face holds the closest point
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)

_LEAF_FACES = 4
_JIT = dict(cache=True, nogil=True)


@numba.njit(**_JIT)
def _closest_on_triangle(px, py, pz, a, ab, ac, gram):
    """Ericson's closest point on triangle a + v ab + w ac: (squared distance, v, w, code)."""
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    d1 = ab[0] * apx + ab[1] * apy + ab[2] * apz
    d2 = ac[0] * apx + ac[1] * apy + ac[2] * apz
    # Ericson's d3..d6 through d1, d2 and the face's Gram matrix (ab.ab, ac.ac, ab.ac)
    d3 = d1 - gram[0]
    d4 = d2 - gram[2]
    d5 = d1 - gram[2]
    d6 = d2 - gram[1]
    if d1 <= 0.0 and d2 <= 0.0:
        v, w, code = 0.0, 0.0, 4
    elif d3 >= 0.0 and d4 <= d3:
        v, w, code = 1.0, 0.0, 5
    else:
        vc = d1 * d4 - d3 * d2
        if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            v, w, code = d1 / (d1 - d3), 0.0, 1
        elif d6 >= 0.0 and d5 <= d6:
            v, w, code = 0.0, 1.0, 6
        else:
            vb = d5 * d2 - d1 * d6
            va = d3 * d6 - d5 * d4
            if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
                v, w, code = 0.0, d2 / (d2 - d6), 3
            elif va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
                t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
                v, w, code = 1.0 - t, t, 2
            else:
                denom = va + vb + vc
                if denom > 0.0:
                    v, w, code = vb / denom, vc / denom, 0
                else:  # zero-area face: its vertex a stands in
                    v, w, code = 0.0, 0.0, 4
    qx = a[0] + v * ab[0] + w * ac[0] - px
    qy = a[1] + v * ab[1] + w * ac[1] - py
    qz = a[2] + v * ab[2] + w * ac[2] - pz
    return qx * qx + qy * qy + qz * qz, v, w, code


@numba.njit(**_JIT)
def _build_bvh(lo, hi, centroid, leaf_size):
    """Median-split AABB tree. Returns node boxes, children (-1 for leaves), face ranges, order."""
    m = len(centroid)
    cap = 2 * m + 1  # a binary tree over m faces has at most 2m - 1 nodes
    node_lo = np.empty((cap, 3))
    node_hi = np.empty((cap, 3))
    child = np.full((cap, 2), -1, dtype=np.int64)
    span = np.empty((cap, 2), dtype=np.int64)
    order = np.arange(m)
    stack = np.empty(cap, dtype=np.int64)
    span[0, 0], span[0, 1] = 0, m
    n_nodes, top = 1, 1
    stack[0] = 0
    while top > 0:
        top -= 1
        node = stack[top]
        s, e = span[node, 0], span[node, 1]
        for k in range(3):
            node_lo[node, k] = np.inf
            node_hi[node, k] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for i in range(s, e):
            f = order[i]
            for k in range(3):
                node_lo[node, k] = min(node_lo[node, k], lo[f, k])
                node_hi[node, k] = max(node_hi[node, k], hi[f, k])
                clo[k] = min(clo[k], centroid[f, k])
                chi[k] = max(chi[k], centroid[f, k])
        if e - s <= leaf_size:
            continue
        axis = np.argmax(chi - clo)
        seg = order[s:e]
        order[s:e] = seg[np.argsort(centroid[seg, axis], kind="mergesort")]
        mid = (s + e) // 2
        for c, (cs, ce) in enumerate(((s, mid), (mid, e))):
            span[n_nodes, 0], span[n_nodes, 1] = cs, ce
            child[node, c] = n_nodes
            stack[top] = n_nodes
            top += 1
            n_nodes += 1
    return node_lo[:n_nodes], node_hi[:n_nodes], child[:n_nodes], span[:n_nodes], order


@numba.njit(**_JIT)
def _node_cylinders(tri, area_normal, span, order):
    """Per node a flat cylinder (axis, centre, half-thickness, radius) holding its faces.

    The axis is the node's mean normal, so a nearly flat patch gets a thin disk: the
    distance to it bounds the faces' distances far more tightly than the box does where
    the query point sits a few mm off an oblique surface."""
    n_nodes = len(span)
    axis = np.zeros((n_nodes, 3))
    centre = np.zeros((n_nodes, 3))
    cyl = np.zeros((n_nodes, 2))  # half-thickness, radius
    for node in range(n_nodes):
        s, e = span[node, 0], span[node, 1]
        nx = ny = nz = 0.0
        cx = cy = cz = 0.0
        for i in range(s, e):
            f = order[i]
            nx += area_normal[f, 0]
            ny += area_normal[f, 1]
            nz += area_normal[f, 2]
            for c in range(3):
                cx += tri[f, c, 0]
                cy += tri[f, c, 1]
                cz += tri[f, c, 2]
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0.0:
            nx, ny, nz = nx / length, ny / length, nz / length
        else:
            nx, ny, nz = 0.0, 0.0, 1.0
        k = 3.0 * (e - s)
        cx, cy, cz = cx / k, cy / k, cz / k
        thick = 0.0
        rad2 = 0.0
        for i in range(s, e):
            f = order[i]
            for c in range(3):
                rx, ry, rz = tri[f, c, 0] - cx, tri[f, c, 1] - cy, tri[f, c, 2] - cz
                hgt = rx * nx + ry * ny + rz * nz
                thick = max(thick, abs(hgt))
                rad2 = max(rad2, rx * rx + ry * ry + rz * rz - hgt * hgt)
        axis[node, 0], axis[node, 1], axis[node, 2] = nx, ny, nz
        centre[node, 0], centre[node, 1], centre[node, 2] = cx, cy, cz
        # a hair of slack covers the rounding of the sums above
        cyl[node, 0] = thick * (1.0 + 1e-9) + 1e-12
        cyl[node, 1] = np.sqrt(rad2) * (1.0 + 1e-9) + 1e-12
    return axis, centre, cyl


@numba.njit(**_JIT)
def _node_dist2(px, py, pz, node, node_lo, node_hi, axis, centre, cyl):
    """Lower bound of the squared distance from p to any face under the node:
    the larger of the distances to its box and to its flat cylinder."""
    box = _box_dist2(px, py, pz, node_lo[node], node_hi[node])
    rx, ry, rz = px - centre[node, 0], py - centre[node, 1], pz - centre[node, 2]
    hgt = abs(rx * axis[node, 0] + ry * axis[node, 1] + rz * axis[node, 2])
    rho = np.sqrt(max(rx * rx + ry * ry + rz * rz - hgt * hgt, 0.0))
    dh = max(hgt - cyl[node, 0], 0.0)
    dr = max(rho - cyl[node, 1], 0.0)
    return max(box, dh * dh + dr * dr)


@numba.njit(**_JIT)
def _box_dist2(px, py, pz, lo, hi):
    dx = max(lo[0] - px, 0.0, px - hi[0])
    dy = max(lo[1] - py, 0.0, py - hi[1])
    dz = max(lo[2] - pz, 0.0, pz - hi[2])
    return dx * dx + dy * dy + dz * dz


@numba.njit(**_JIT)
def _query_bvh(points, a, ab, ac, gram, node_lo, node_hi, child, span, order, axis, centre, cyl,
               out_d2, out_face, out_v, out_w, out_code):
    """Exact nearest face for every point: nearest-child-first descent with box pruning."""
    stack = np.empty(256, dtype=np.int64)
    stack_d2 = np.empty(256)
    for i in range(len(points)):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        best, bface, bv, bw, bcode = np.inf, -1, 0.0, 0.0, 0
        top = 1
        stack[0] = 0
        stack_d2[0] = _node_dist2(px, py, pz, 0, node_lo, node_hi, axis, centre, cyl)
        while top > 0:
            top -= 1
            node = stack[top]
            if stack_d2[top] >= best:
                continue
            c0, c1 = child[node, 0], child[node, 1]
            if c0 < 0:
                # face data are stored in tree order: a leaf's faces are contiguous
                for j in range(span[node, 0], span[node, 1]):
                    d2, v, w, code = _closest_on_triangle(px, py, pz, a[j], ab[j], ac[j], gram[j])
                    if d2 < best:
                        best, bface, bv, bw, bcode = d2, order[j], v, w, code
                continue
            e0 = _node_dist2(px, py, pz, c0, node_lo, node_hi, axis, centre, cyl)
            e1 = _node_dist2(px, py, pz, c1, node_lo, node_hi, axis, centre, cyl)
            if e0 > e1:  # push the far child first so the near one is popped next
                c0, c1, e0, e1 = c1, c0, e1, e0
            if e1 < best:
                stack[top], stack_d2[top] = c1, e1
                top += 1
            if e0 < best:
                stack[top], stack_d2[top] = c0, e0
                top += 1
        out_d2[i], out_face[i], out_v[i], out_w[i], out_code[i] = best, bface, bv, bw, bcode


class MeshDistance:
    """Distance queries against one mesh; builds the BVH (and, when first needed, the
    pseudonormals) once, then answers any number of queries exactly."""

    def __init__(self, mesh: TriMesh):
        if mesh.n_faces == 0:
            raise ValueError("MeshDistance needs a mesh with at least one face")
        self.mesh = mesh
        # work relative to the bbox centre: keeps the arithmetic well conditioned
        lo, hi = mesh.bbox()
        self._shift = 0.5 * (lo + hi)
        tri = mesh.vertices[mesh.faces] - self._shift
        self._a = np.ascontiguousarray(tri[:, 0])
        self._ab = np.ascontiguousarray(tri[:, 1] - tri[:, 0])
        self._ac = np.ascontiguousarray(tri[:, 2] - tri[:, 0])
        self._gram = np.ascontiguousarray(np.stack([
            np.einsum("ij,ij->i", self._ab, self._ab),
            np.einsum("ij,ij->i", self._ac, self._ac),
            np.einsum("ij,ij->i", self._ab, self._ac)], axis=1))
        self._bvh = _build_bvh(np.ascontiguousarray(tri.min(axis=1)), np.ascontiguousarray(tri.max(axis=1)),
                               np.ascontiguousarray(tri.mean(axis=1)), _LEAF_FACES)
        order = self._bvh[-1]
        area_normal = np.cross(self._ab, self._ac)
        self._bvh = self._bvh + _node_cylinders(np.ascontiguousarray(tri), area_normal, self._bvh[3], order)
        self._tree_faces = tuple(np.ascontiguousarray(x[order]) for x in (self._a, self._ab, self._ac, self._gram))
        self._pseudo: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point (n,3), face index (n,), feature code (n,)) for points (n,3)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self._shift
        n = len(p)
        # visit the points cell by cell (2 mm cells): neighbours reuse the tree nodes in cache,
        # which halves the time of a million scattered queries
        cell = np.floor((p - p.min(axis=0)) / 2.0).astype(np.int64) if n else np.zeros((0, 3), np.int64)
        dims = cell.max(axis=0) + 1 if n else np.ones(3, np.int64)
        order = np.argsort((cell[:, 2] * dims[1] + cell[:, 1]) * dims[0] + cell[:, 0], kind="stable")
        ps = np.ascontiguousarray(p[order])
        d2, face, v, w = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n), np.empty(n)
        code = np.empty(n, dtype=np.int8)
        _query_bvh(ps, *self._tree_faces, *self._bvh, d2, face, v, w, code)
        back = np.empty(n, dtype=np.int64)
        back[order] = np.arange(n)
        face, v, w, code = face[back], v[back], w[back], code[back]
        q = self._a[face] + v[:, None] * self._ab[face] + w[:, None] * self._ac[face]
        return np.linalg.norm(p - q, axis=1), q + self._shift, face, code

    def closest_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point on the mesh (n,3), face index (n,))."""
        dist, closest, face, _ = self.query(points)
        return dist, closest, face

    # --- signed distance ------------------------------------------------------------
    def _pseudonormals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Face normals (m,3), per-face edge pseudonormals (m,3,3), vertex pseudonormals (n,3)."""
        if self._pseudo is None:
            faces = self.mesh.faces
            tri = self.mesh.vertices[faces]
            fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            length = np.linalg.norm(fn, axis=1, keepdims=True)
            fn = fn / np.where(length > 0, length, 1.0)
            # vertex: normals weighted by the face's interior angle at that vertex
            vn = np.zeros_like(self.mesh.vertices)
            for c in range(3):
                e1 = tri[:, (c + 1) % 3] - tri[:, c]
                e2 = tri[:, (c + 2) % 3] - tri[:, c]
                cosang = np.einsum("ij,ij->i", e1, e2) / np.maximum(
                    np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
                angle = np.arccos(np.clip(cosang, -1.0, 1.0))
                np.add.at(vn, faces[:, c], fn * angle[:, None])
            # edge: sum of the two faces' normals (the face's own normal on a boundary edge)
            m = len(faces)
            heads = faces[:, [0, 1, 2]].reshape(-1)
            tails = faces[:, [1, 2, 0]].reshape(-1)
            nv = len(self.mesh.vertices) + 1
            key = heads * nv + tails
            twin_key = tails * nv + heads
            order = np.argsort(key)
            pos = np.searchsorted(key[order], twin_key)
            pos = np.minimum(pos, len(key) - 1)
            twin = order[pos]
            has_twin = key[twin] == twin_key
            half_face = np.repeat(np.arange(m), 3)
            en = fn[half_face] + np.where(has_twin[:, None], fn[half_face[twin]], fn[half_face])
            self._pseudo = (fn, en.reshape(m, 3, 3), vn)
        return self._pseudo

    def signed_query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(signed distance (n,), closest point (n,3), face index (n,)); positive outside,
        negative inside a closed outward mesh."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        dist, closest, face, code = self.query(p)
        fn, en, vn = self._pseudonormals()
        normal = fn[face]
        for feature, edge in ((EDGE_AB, 0), (EDGE_BC, 1), (EDGE_CA, 2)):
            sel = code == feature
            normal[sel] = en[face[sel], edge]
        for feature, corner in ((VERTEX_A, 0), (VERTEX_B, 1), (VERTEX_C, 2)):
            sel = code == feature
            normal[sel] = vn[self.mesh.faces[face[sel], corner]]
        side = np.einsum("ij,ij->i", p - closest, normal)
        return np.where(side < 0, -dist, dist), closest, face

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (n,): positive outside, negative inside a closed outward mesh."""
        return self.signed_query(points)[0]


def closest_points(mesh: TriMesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance (n,), closest point (n,3), face index (n,)) from points to the mesh, exact."""
    return MeshDistance(mesh).closest_points(points)


def signed_distance(mesh: TriMesh, points: np.ndarray) -> np.ndarray:
    """Signed distance, positive outside, negative inside; mesh closed and outward."""
    return MeshDistance(mesh).signed_distance(points)
