"""True outer offset of a closed surface: narrow-band signed distance + marching cubes.

The offset by D of a closed lumen is the level set {x : sd(x) = D} of its exact signed
distance. We sample f = sd - D on a regular grid of spacing `voxel_mm`, but evaluate the
exact distance only in a narrow band around the level set: blocks of the grid are tested
coarse to fine at their centres, and since sd is 1-Lipschitz a block whose centre has
|f| > (half-diagonal + band) holds no band node and gets the sign of its centre as a
constant. Marching cubes (scikit-image, Lewiner) then extracts f = 0, and every vertex is
moved along the exact distance gradient (away from its closest lumen point) to distance
exactly D, so only the facets' chords deviate from the true offset. Where the offset has a
concave crease (between branches, at the carina, at CT slice steps) chords across it are
split until they follow it (`_refine_creases`).

Points deep inside a wide lumen have sd << -D and so f < 0: they are inside the offset,
which is why the sign (not the unsigned distance) decides, and no void opens in the lumen.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.distance import MeshDistance
from moldtools.core.errors import GeometryError
from moldtools.core.mesh import TriMesh

DEFAULT_VOXEL_MM = 0.25
# coarse-to-fine block edges (in grid nodes); the last level evaluates single nodes
_LEVELS = (64, 16, 4, 2, 1)
# band half-width in voxels: a sign change between neighbours needs |f| <= 1 voxel at both
# ends (sd is 1-Lipschitz), so any node beyond that (plus float32 slack) may hold a constant
_BAND_VOXELS = 1.01
# facets whose edge midpoint or centroid strays more than this from the offset are split
_SPLIT_MM = 0.02
_MAX_SPLIT_ROUNDS = 8
# closest-point stretch along an edge above which its chord is checked (see _refine_creases)
_STRETCH = 1.5


def _band_field(dist: MeshDistance, origin: np.ndarray, shape: tuple[int, int, int],
                h: float, level: float) -> np.ndarray:
    """f = sd - level on the grid origin + h * index, exact within the band, +/- band outside."""
    band = _BAND_VOXELS * h
    field = np.full(shape, band, dtype=np.float32)
    dims = np.array(shape)
    s0 = _LEVELS[0]
    nb = -(-dims // s0)
    active = np.stack(np.meshgrid(*(np.arange(n) for n in nb), indexing="ij"), axis=-1).reshape(-1, 3)
    for s, s_next in zip(_LEVELS, _LEVELS[1:] + (None,)):
        lo = active * s
        size = np.minimum(lo + s, dims) - lo  # blocks at the far faces may be cut short
        centre = origin + h * (lo + (size - 1) / 2.0)
        f = dist.signed_distance(centre) - level
        if s_next is None:
            field[lo[:, 0], lo[:, 1], lo[:, 2]] = f
            break
        reach = band + 0.5 * h * np.linalg.norm(size - 1, axis=1)
        inside = f < -reach
        for i, j, k in lo[inside]:
            field[i:i + s, j:j + s, k:k + s] = -band
        refine = active[np.abs(f) < reach]
        r = s // s_next
        sub = np.stack(np.meshgrid(np.arange(r), np.arange(r), np.arange(r), indexing="ij"), axis=-1).reshape(-1, 3)
        children = (refine[:, None, :] * r + sub[None]).reshape(-1, 3)
        active = children[np.all(children * s_next < dims, axis=1)]
    return field


def _project(dist: MeshDistance, points: np.ndarray, distance_mm: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points moved along (p - closest lumen point) to exactly distance_mm; their closest
    lumen points; and |sd - D| before the move."""
    sd, closest, _ = dist.signed_query(points)
    direction = points - closest
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    ok = (sd > 0) & (length[:, 0] > 1e-9)
    out = points.copy()
    out[ok] = closest[ok] + direction[ok] / length[ok] * distance_mm
    return out, closest, np.abs(sd - distance_mm)


def _split_marked(faces: np.ndarray, edge_id: np.ndarray, new_vertex: np.ndarray) -> np.ndarray:
    """Conforming red-green split: each face with 1, 2 or 3 marked edges becomes 2, 3 or 4.

    faces (m,3); edge_id (m,3) the unique edge of (v0v1, v1v2, v2v0); new_vertex (edges,)
    the index of the vertex inserted on each edge, -1 if the edge is kept."""
    mid = new_vertex[edge_id]  # (m, 3)
    marked = mid >= 0
    k = marked.sum(axis=1)
    out = [faces[k == 0]]
    # rotate each face so its pattern is canonical: k=1 marked edge first, k=2 kept edge last
    first_marked = np.argmax(marked, axis=1)
    kept = np.argmin(marked, axis=1)
    roll = np.where(k == 1, first_marked, np.where(k == 2, (kept + 1) % 3, 0))
    idx = (np.arange(3)[None, :] + roll[:, None]) % 3
    v = np.take_along_axis(faces, idx, axis=1)
    m = np.take_along_axis(mid, idx, axis=1)
    a, b, c = v.T
    mab, mbc, mca = m.T
    for count, tris in (
        (1, [(a, mab, c), (mab, b, c)]),
        (2, [(mab, b, mbc), (a, mab, mbc), (a, mbc, c)]),
        (3, [(a, mab, mca), (mab, b, mbc), (mca, mbc, c), (mab, mbc, mca)]),
    ):
        sel = k == count
        out.extend(np.stack([x[sel] for x in t], axis=1) for t in tris)
    return np.concatenate(out)


def _refine_creases(dist: MeshDistance, verts: np.ndarray, foot: np.ndarray, faces: np.ndarray,
                    distance_mm: float, min_edge: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Split facets whose chord leaves the offset, projecting the new vertices, until every
    checked edge midpoint and centroid is within _SPLIT_MM.

    Only edges whose ends' closest lumen points (`foot`) lie more than _STRETCH times
    farther apart than the ends themselves are checked: elsewhere the offset is smooth with
    a concave radius of at least distance/(_STRETCH - 1) and a convex one of at least
    distance, so a chord of a voxel-sized facet strays well under _SPLIT_MM. Creases (the
    closest point jumps from one branch to another) always trip the test. Only faces made
    by the last split are re-checked. Returns vertices, faces and the number of split rounds.
    """
    fresh = np.ones(len(faces), dtype=bool)
    for rounds in range(_MAX_SPLIT_ROUNDS + 1):
        half = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        keys, edge_id = np.unique(half[:, 0] * len(verts) + half[:, 1], return_inverse=True)
        edges = np.stack([keys // len(verts), keys % len(verts)], axis=1)
        edge_id = edge_id.reshape(-1, 3)
        check = np.zeros(len(edges), dtype=bool)
        check[edge_id[fresh].reshape(-1)] = True
        cand = np.flatnonzero(check)
        e0, e1 = edges[cand, 0], edges[cand, 1]
        stretched = np.linalg.norm(foot[e0] - foot[e1], axis=1) > \
            _STRETCH * np.linalg.norm(verts[e0] - verts[e1], axis=1) + 1e-9
        # edges already far below a voxel are left alone: where two branches' offsets all
        # but touch (a slit thinner than the tolerance) splitting would never end
        long_enough = np.linalg.norm(verts[e0] - verts[e1], axis=1) > min_edge
        cand = cand[stretched & long_enough]
        mid_pos, mid_foot, err = _project(dist, verts[edges[cand]].mean(axis=1), distance_mm)
        mark = np.zeros(len(edges), dtype=bool)
        mark[cand[err > _SPLIT_MM]] = True
        near = np.zeros(len(edges), dtype=bool)
        near[cand] = True
        cfaces = np.flatnonzero(fresh & near[edge_id].any(axis=1))
        _, _, cerr = _project(dist, verts[faces[cfaces]].mean(axis=1), distance_mm)
        mark[edge_id[cfaces[cerr > _SPLIT_MM]].reshape(-1)] = True
        if not mark.any() or rounds == _MAX_SPLIT_ROUNDS:
            break
        todo = np.flatnonzero(mark)
        new_pos, new_foot, _ = _project(dist, verts[edges[todo]].mean(axis=1), distance_mm)
        new_vertex = np.full(len(edges), -1, dtype=np.int64)
        new_vertex[todo] = len(verts) + np.arange(len(todo))
        verts = np.vstack([verts, new_pos])
        foot = np.vstack([foot, new_foot])
        touched = (new_vertex[edge_id] >= 0).any(axis=1)
        faces = np.concatenate([faces[~touched], _split_marked(faces[touched], edge_id[touched], new_vertex)])
        fresh = np.zeros(len(faces), dtype=bool)
        fresh[(~touched).sum():] = True
    return verts, faces, rounds


def _drop_sealed_voids(verts: np.ndarray, faces: np.ndarray, distance_mm: float) -> np.ndarray:
    """Keep the outer shell; drop inner shells, i.e. voids sealed inside the wall.

    The offset region {sd < D} of a connected lumen is connected (each point reaches its
    closest lumen point within it), so extra shells can only bound pockets of {sd > D}: they
    appear where two branches' walls all but touch, sealed in the wall. A pocket sealed in
    the wall is filled by moulding anyway; its own surface is the only one removed."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    # shells are edge-connected face sets (two shells may pinch at one vertex)
    m = len(faces)
    half = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, edge_id = np.unique(half[:, 0] * len(verts) + half[:, 1], return_inverse=True)
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m), (rows, edge_id.reshape(-1))), shape=(m, int(edge_id.max()) + 1)).tocsr()
    n, label = connected_components(graph @ graph.T, directed=False)
    if n == 1:
        return faces
    tri = verts[faces]
    vol = np.bincount(label, np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0, n)
    outer = np.argmax(vol)
    if np.any(np.delete(vol, outer) > 0):
        raise GeometryError(f"offset by {distance_mm} mm split into separate solids; is the lumen one piece?")
    return faces[label == outer]


def offset_surface(mesh: TriMesh, distance_mm: float, voxel_mm: float | None = None) -> TriMesh:
    """Outer offset of a closed, outward mesh by `distance_mm` (> 0), as a closed mesh.

    Vertices lie at distance_mm from `mesh` to rounding, facet interiors within 0.05 mm at the
    default 0.25 mm voxel (measured max 0.03-0.045 mm on airways). ValueError on a
    non-positive distance or voxel; GeometryError if the result is not one closed solid.
    """
    from skimage.measure import marching_cubes

    if not distance_mm > 0:
        raise ValueError(f"offset distance must be positive, got {distance_mm}")
    h = float(voxel_mm if voxel_mm is not None else DEFAULT_VOXEL_MM)
    if not h > 0:
        raise ValueError(f"voxel size must be positive, got {voxel_mm}")
    dist = MeshDistance(mesh)
    lo, hi = mesh.bbox()
    pad = distance_mm + 3 * h  # the level set lies within the bbox grown by distance_mm
    origin = lo - pad
    shape = tuple(int(n) for n in np.ceil((hi - lo + 2 * pad) / h).astype(int) + 1)
    field = _band_field(dist, origin, shape, h, distance_mm)
    # a node exactly on the level makes zero-length edges; nudge it off (far below tolerance)
    field[field == 0] = np.float32(1e-6 * h)
    verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(h, h, h), method="lewiner",
                                        allow_degenerate=False)
    # exact projection: step along (v - closest) to distance D, keeping the closest point
    verts, foot, _ = _project(dist, verts.astype(np.float64) + origin, distance_mm)
    verts, faces, _ = _refine_creases(dist, verts, foot, faces.astype(np.int64), distance_mm, h / 64)
    if TriMesh(verts, faces).volume() < 0:
        faces = faces[:, ::-1].copy()
    faces = _drop_sealed_voids(verts, faces, distance_mm)
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    out = TriMesh(verts[used], remap[faces])
    if not out.is_watertight():
        raise GeometryError(f"offset by {distance_mm} mm is not watertight (voxel {h} mm)")
    return out
