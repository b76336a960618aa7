"""Exact point-to-mesh distance, closest points and signed distance.

Candidate faces come from a scipy cKDTree over *surface samples*: every face is covered by
one or more sample points (the centroids of a regular n x n subdivision of the face) so that
each point of the face lies within `cover_mm` of one of its own samples. Then for any face f,
dist(p, f) >= |p - s| - cover_mm for its nearest sample s, which gives the exactness test:
once the k-th nearest sample is farther than best + cover_mm, no unseen face can be closer.
Points that fail the test are re-queried with a larger k, bounded by that radius.

Point-to-triangle distance is Ericson's closest-point-on-triangle (Real-Time Collision
Detection, 5.1.5), vectorised over (points x candidates) in chunks. The sign uses the
angle-weighted pseudonormal of the closest feature (face, edge or vertex), which is correct
everywhere for a closed, consistently oriented mesh (Baerentzen & Aanaes, IEEE TVCG 2005).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from moldtools.core.mesh import TriMesh

# closest-feature codes returned per query: which part of the face holds the closest point
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)

_PAIRS_PER_CHUNK = 1 << 19  # (points x candidates) evaluated at once: bounds memory to ~100 MB


def _ericson(p: np.ndarray, a: np.ndarray, ab: np.ndarray, ac: np.ndarray, gram: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Barycentric (v, w) of the closest point a + v ab + w ac, and the feature code.

    p, a, ab, ac are (M, 3); gram (M, 3) holds ab.ab, ac.ac, ab.ac per face.
    """
    ap = p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    abab, acac, abac = gram[:, 0], gram[:, 1], gram[:, 2]
    # Ericson's d3..d6 expressed through d1, d2 and the face's Gram matrix
    d3 = d1 - abab
    d4 = d2 - abac
    d5 = d1 - abac
    d6 = d2 - acac
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    in_a = (d1 <= 0) & (d2 <= 0)
    in_b = (d3 >= 0) & (d4 <= d3)
    in_c = (d6 >= 0) & (d5 <= d6)
    in_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    in_ca = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    in_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)

    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ca = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = va + vb + vc
        v_face = vb / denom
        w_face = vc / denom

    # the order of these tests is Ericson's: vertex regions before edge regions before the face
    conds = [in_a, in_b, in_ab, in_c, in_ca, in_bc]
    v = np.select(conds, [0.0, 1.0, t_ab, 0.0, 0.0, 1.0 - t_bc], v_face)
    w = np.select(conds, [0.0, 0.0, 0.0, 1.0, t_ca, t_bc], w_face)
    code = np.select(conds, [VERTEX_A, VERTEX_B, EDGE_AB, VERTEX_C, EDGE_CA, EDGE_BC], FACE)
    # degenerate (zero-area) faces can leave NaN in the face branch: fall back to vertex a
    bad = ~(np.isfinite(v) & np.isfinite(w))
    if bad.any():
        v = np.where(bad, 0.0, v)
        w = np.where(bad, 0.0, w)
        code = np.where(bad, VERTEX_A, code)
    return v, w, code.astype(np.int8)


def _face_samples(tri: np.ndarray, cover_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample points covering every face within its own covering radius.

    A face split into n x n congruent sub-triangles (scaled by 1/n) is covered by the
    sub-triangles' centroids with radius rc / n, rc = max distance centroid-vertex (a
    point's distance to the centroid is convex, so its maximum over a triangle is at a vertex).
    Returns samples (s, 3), their face index (s,), and the covering radius per sample (s,).
    """
    centroid = tri.mean(axis=1)
    rc = np.linalg.norm(tri - centroid[:, None, :], axis=2).max(axis=1)
    n_sub = np.maximum(1, np.ceil(rc / cover_mm)).astype(np.int64)
    points, owners, radii = [centroid[n_sub == 1]], [np.flatnonzero(n_sub == 1)], [rc[n_sub == 1]]
    for n in np.unique(n_sub[n_sub > 1]):
        faces = np.flatnonzero(n_sub == n)
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        up = i + j <= n - 1
        down = i + j <= n - 2
        bary = np.concatenate([
            np.stack([i[up] + 1 / 3, j[up] + 1 / 3], axis=1),
            np.stack([i[down] + 2 / 3, j[down] + 2 / 3], axis=1),
        ]) / n  # (n*n, 2): coefficients of (b - a) and (c - a)
        a = tri[faces, 0]
        ab = tri[faces, 1] - a
        ac = tri[faces, 2] - a
        pts = a[:, None] + bary[None, :, 0, None] * ab[:, None] + bary[None, :, 1, None] * ac[:, None]
        points.append(pts.reshape(-1, 3))
        owners.append(np.repeat(faces, len(bary)))
        radii.append(np.repeat(rc[faces] / n, len(bary)))
    return np.concatenate(points), np.concatenate(owners), np.concatenate(radii)


class MeshDistance:
    """Distance queries against one mesh; builds the sample KD-tree and pseudonormals once.

    Build cost is O(m log m) for m faces (about 0.3 s at 200k faces); queries are exact.
    """

    def __init__(self, mesh: TriMesh, cover_mm: float | None = None):
        if mesh.n_faces == 0:
            raise ValueError("MeshDistance needs a mesh with at least one face")
        self.mesh = mesh
        # work relative to the bbox centre: keeps the dot-product arithmetic well conditioned
        lo, hi = mesh.bbox()
        self._shift = 0.5 * (lo + hi)
        tri = mesh.vertices[mesh.faces] - self._shift
        self._a = np.ascontiguousarray(tri[:, 0])
        self._ab = np.ascontiguousarray(tri[:, 1] - tri[:, 0])
        self._ac = np.ascontiguousarray(tri[:, 2] - tri[:, 0])
        self._gram = np.stack([np.einsum("ij,ij->i", self._ab, self._ab),
                               np.einsum("ij,ij->i", self._ac, self._ac),
                               np.einsum("ij,ij->i", self._ab, self._ac)], axis=1)
        self._centroid = tri.mean(axis=1)
        self._radius = np.linalg.norm(tri - self._centroid[:, None, :], axis=2).max(axis=1)
        normal = np.cross(self._ab, self._ac)
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        self._normal = normal / np.where(length > 0, length, 1.0)
        if cover_mm is None:
            # a little above the typical face radius: most faces get one sample
            cover_mm = float(max(np.percentile(self._radius, 90), 1e-9))
        samples, self._owner, radii = _face_samples(tri, cover_mm)
        self.cover_mm = float(radii.max())
        self._tree = cKDTree(samples, balanced_tree=False, compact_nodes=False)
        self._n_samples = len(samples)
        self._pseudo: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    # --- closest points -------------------------------------------------------------
    def _pairs(self, p: np.ndarray, face: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact squared distance, (v, w) and feature code for pairs of points p (M,3) and faces (M,)."""
        a = self._a[face]
        ab = self._ab[face]
        ac = self._ac[face]
        v, w, code = _ericson(p, a, ab, ac, self._gram[face])
        diff = a + v[:, None] * ab + w[:, None] * ac - p
        return np.einsum("ij,ij->i", diff, diff), v, w, code

    def _lower_bound_sq(self, p: np.ndarray, face: np.ndarray) -> np.ndarray:
        """Squared distance from p to the flat disk (face plane, centroid, covering radius)
        that holds the face: a cheap, tight lower bound of the point-face distance."""
        rel = p - self._centroid[face]
        h = np.einsum("ij,ij->i", rel, self._normal[face])
        rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel) - h * h, 0.0))
        return h * h + np.maximum(rho - self._radius[face], 0.0) ** 2

    def _query_chunk(self, p: np.ndarray, k: int):
        """Exact nearest face for a chunk of points (shifted coordinates).

        Round 1 takes the faces of the k nearest samples. Points whose k-th sample is closer
        than best + cover may have an unseen closer face: for them, all samples within that
        radius are fetched, their faces culled by the disk bound, and the rest evaluated.
        """
        n = len(p)
        k = min(k, self._n_samples)
        dist_s, idx = self._tree.query(p, k=k)
        dist_s = dist_s.reshape(n, k)
        face = self._owner[idx.reshape(n, k)]
        d2, v, w, code = self._pairs(np.repeat(p, k, axis=0), face.reshape(-1))
        j = np.argmin(d2.reshape(n, k), axis=1)
        flat = np.arange(n) * k + j
        best = [d2[flat], face.reshape(-1)[flat], v[flat], w[flat], code[flat]]
        todo = np.flatnonzero(np.sqrt(best[0]) + self.cover_mm > dist_s[:, -1])
        if len(todo) == 0:
            return best
        radius = np.sqrt(best[0][todo]) + self.cover_mm
        counts = self._tree.query_ball_point(p[todo], r=radius, return_length=True)
        # group by the next power of two of the count, so each tree query has one k
        groups = np.ceil(np.log2(np.maximum(counts, 1))).astype(int)
        for g in np.unique(groups):
            sel = todo[groups == g]
            kk = min(1 << int(g), self._n_samples)
            ds, ix = self._tree.query(p[sel], k=kk)
            ds = ds.reshape(len(sel), kk)
            fc = self._owner[np.minimum(ix.reshape(len(sel), kk), self._n_samples - 1)]
            row, col = np.nonzero(ds <= (np.sqrt(best[0][sel]) + self.cover_mm)[:, None])
            pts, fcs = sel[row], fc[row, col]
            keep = self._lower_bound_sq(p[pts], fcs) < best[0][pts]
            pts, fcs = pts[keep], fcs[keep]
            if len(pts) == 0:
                continue
            d2, v, w, code = self._pairs(p[pts], fcs)
            order = np.lexsort((d2, pts))
            first = order[np.r_[True, pts[order][1:] != pts[order][:-1]]]
            win = first[d2[first] < best[0][pts[first]]]
            target = pts[win]
            for slot, value in zip(best, (d2, fcs, v, w, code)):
                slot[target] = value[win]
        return best

    def query(self, points: np.ndarray, k: int = 8
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point (n,3), face index (n,), feature code (n,)) for points (n,3)."""
        p_all = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self._shift
        n = len(p_all)
        dist = np.empty(n)
        closest = np.empty((n, 3))
        face = np.empty(n, dtype=np.int64)
        code = np.empty(n, dtype=np.int8)
        step = max(1, _PAIRS_PER_CHUNK // max(k, 1))
        for s in range(0, n, step):
            p = p_all[s:s + step]
            d2, f, v, w, c = self._query_chunk(p, k)
            q = self._a[f] + v[:, None] * self._ab[f] + w[:, None] * self._ac[f]
            dist[s:s + step] = np.linalg.norm(p - q, axis=1)
            closest[s:s + step] = q + self._shift
            face[s:s + step] = f
            code[s:s + step] = c
        return dist, closest, face, code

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

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (n,): positive outside, negative inside a closed outward mesh."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        dist, closest, face, code = self.query(p)
        fn, en, vn = self._pseudonormals()
        normal = fn[face].copy()
        for feature, edge in ((EDGE_AB, 0), (EDGE_BC, 1), (EDGE_CA, 2)):
            sel = code == feature
            normal[sel] = en[face[sel], edge]
        for feature, corner in ((VERTEX_A, 0), (VERTEX_B, 1), (VERTEX_C, 2)):
            sel = code == feature
            normal[sel] = vn[self.mesh.faces[face[sel], corner]]
        side = np.einsum("ij,ij->i", p - closest, normal)
        return np.where(side < 0, -dist, dist)


def closest_points(mesh: TriMesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance (n,), closest point (n,3), face index (n,)) from points to the mesh, exact."""
    return MeshDistance(mesh).closest_points(points)


def signed_distance(mesh: TriMesh, points: np.ndarray) -> np.ndarray:
    """Signed distance, positive outside, negative inside; mesh closed and outward."""
    return MeshDistance(mesh).signed_distance(points)
