"""True outer offset of a closed surface: surface-tracked distance field + marching cubes.

The offset by D of a closed lumen is the level set {x : d(x) = D} of the distance to it
(outside the lumen). We sample f = d - D on a regular grid of spacing `voxel_mm` but evaluate
the exact distance only at the corners of the cubes the level set crosses: starting from the
cubes of seed points (the lumen's vertices moved D along their normals) the crossing cubes
are followed from face to face across every face whose corners change sign, as in
surface-tracking marching cubes. The nodes never evaluated get the sign most of the exact
nodes around their connected region have; a cube this makes crossing is evaluated and
followed in turn, so at the end every crossing cube has exact corners, and the surface is
the one the whole grid would give, less any shell no seed reaches (a void sealed in the
wall, dropped anyway). Only points off the lumen's wall by about D are ever asked about,
so the unsigned distance is the signed one there: the lumen's inside, even deep in a wide
trachea, is never evaluated and is filled as inside the offset (no void opens in it). (A
seed that falls inside another branch could only add a shell around that branch's core,
where the unsigned distance exceeds D again: it encloses no solid and is dropped as a void.)

Marching cubes (scikit-image, Lewiner) extracts f = 0, and every vertex is moved along the
exact distance gradient (away from its closest lumen point) onto distance D (`_project`,
`_settle`: within _EXACT_MM, in practice to rounding), so only the facets' chords deviate
from the true offset. `_refine` then splits the facets whose chords stray more than
_SPLIT_MM: on an estimate from the corners' normals where the offset is smooth, on
measurements along the edges where it may crease (between branches, at the carina, at CT
slice steps), with the new vertex put on the crease, so that a crease is followed in a few
rounds. Measured (max |d - D| over 28 barycentric points of every facet, voxel 0.6 mm):
0.025 mm on the 200k-triangle sample, 0.033 mm on LIDC0066 at child size (x 0.6),
0.039 mm at adult size, about 0.02 mm on spheres, capsules and the test Y airway.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.errors import GeometryError
from moldtools.core.geometry.mesh import TriMesh

# grid spacing: at most DEFAULT_VOXEL_MM, and at most _VOXEL_PER_DISTANCE times the offset
# distance (so that a thinner wall gets a finer grid)
DEFAULT_VOXEL_MM = 0.6
_VOXEL_PER_DISTANCE = 0.3
# value given to nodes off the surface that are not evaluated (only their sign matters)
_OFF_SURFACE_VOXELS = 1.01
# cube corners (a, b, c) in {0, 1}^3, corner index 4a + 2b + c, and per face (axis, side)
# the four corners on it
_CORNERS = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)])
_FACES = [(axis, side, np.flatnonzero(_CORNERS[:, axis] == side)) for axis in range(3) for side in (0, 1)]
# facets estimated or measured to stray more than this from the offset are split
_SPLIT_MM = 0.02
# closest-point stretch along an edge above which the offset may crease there (see _refine)
_STRETCH = 1.5
_MAX_SPLIT_ROUNDS = 12
# tangent planes closer to parallel than this do not locate a crease
_CREASE_COS = np.cos(np.radians(20.0))
# bisections of an edge towards its crease (see _measure_edges)
_BISECTIONS = 3
# a point moved away from the lumen by more than this is measured again (see _settle)
_EXACT_MM = 0.005
_REPROJECT = 4
# edge key: first vertex * _KEY + second (vertex indices stay below 2^31)
_KEY = np.int64(1) << 31


def _seed_points(mesh: TriMesh, distance_mm: float) -> np.ndarray:
    """The mesh's vertices moved distance_mm along their area-weighted normals: on the offset
    where the vertex is the closest point, near it elsewhere."""
    fn = mesh.face_normals(normalize=False)
    corner = mesh.faces.reshape(-1)
    vn = np.stack([np.bincount(corner, np.repeat(fn[:, k], 3), len(mesh.vertices)) for k in range(3)], axis=1)
    length = np.linalg.norm(vn, axis=1, keepdims=True)
    ok = length[:, 0] > 0
    return mesh.vertices[ok] + vn[ok] / length[ok] * distance_mm


def _fill_off_surface(field: np.ndarray, known: np.ndarray, value: float) -> None:
    """Give each connected region of unknown nodes +value or -value: the sign most of the
    known nodes next to it have."""
    from scipy import ndimage

    free = ~known
    labels, n = ndimage.label(free)
    votes = np.zeros(n + 1)
    for axis in range(3):
        head = [slice(None)] * 3
        tail = [slice(None)] * 3
        head[axis], tail[axis] = slice(None, -1), slice(1, None)
        for a, b in ((tuple(head), tuple(tail)), (tuple(tail), tuple(head))):
            edge = free[a] & ~free[b]
            votes += np.bincount(labels[a][edge], np.where(field[b][edge] > 0, 1.0, -1.0), n + 1)
    field[free] = np.where(votes[labels[free]] >= 0, value, -value)


def _crossing_cubes(field: np.ndarray) -> np.ndarray:
    """Cubes (grid shape - 1) whose corners do not all have one sign."""
    outside = field > 0
    n = tuple(s - 1 for s in field.shape)
    any_out = np.zeros(n, dtype=bool)
    all_out = np.ones(n, dtype=bool)
    for a, b, c in _CORNERS:
        corner = outside[a:a + n[0], b:b + n[1], c:c + n[2]]
        any_out |= corner
        all_out &= corner
    return any_out & ~all_out


def _tracked_field(dist: MeshDistance, origin: np.ndarray, shape: tuple[int, int, int],
                   h: float, level: float, seeds: np.ndarray) -> np.ndarray:
    """f = sd - level on the grid origin + h * index: exact at every corner of every crossing
    cube reached from the seed points' cubes, +/- a voxel elsewhere."""
    off_value = _OFF_SURFACE_VOXELS * h
    field = np.full(shape, np.nan, dtype=np.float32)
    known = np.zeros(shape, dtype=bool)
    # the grid's outer faces lie >= level + 3 voxels from the mesh: outside, off the surface
    for axis in range(3):
        for end in (0, -1):
            face = [slice(None)] * 3
            face[axis] = end
            field[tuple(face)] = off_value
            known[tuple(face)] = True
    flat, flat_known = field.reshape(-1), known.reshape(-1)
    dims = np.array(shape) - 1  # cubes per axis
    stride = np.array([shape[1] * shape[2], shape[2], 1])
    corner_offset = _CORNERS @ stride
    tracked = np.zeros(tuple(dims), dtype=bool)
    cube = np.clip(np.floor((seeds - origin) / h).astype(np.int64), 0, dims - 1)
    cube = np.stack(np.unravel_index(np.unique(np.ravel_multi_index(cube.T, dims)), dims), axis=1)
    while True:
        while len(cube):
            tracked[tuple(cube.T)] = True
            node = (cube @ stride)[:, None] + corner_offset[None, :]
            new = np.unique(node[~flat_known[node]])
            if len(new):
                ijk = np.stack(np.unravel_index(new, shape), axis=1)
                f = dist.closest_points(origin + h * ijk)[0] - level
                # a node exactly on the level makes zero-length edges; nudge it off (far below tolerance)
                flat[new] = np.where(f == 0, 1e-6 * h, f)
                flat_known[new] = True
            outside = flat[node] > 0
            step = []
            for axis, side, corners in _FACES:
                face = outside[:, corners]
                across = cube[face.any(axis=1) & ~face.all(axis=1)].copy()
                across[:, axis] += 1 if side else -1
                step.append(across)
            nxt = np.concatenate(step)
            nxt = nxt[np.all((nxt >= 0) & (nxt < dims), axis=1)]
            nxt = nxt[~tracked[tuple(nxt.T)]]
            cube = np.stack(np.unravel_index(np.unique(np.ravel_multi_index(nxt.T, dims)), dims), axis=1)
        _fill_off_surface(field, known, off_value)
        missed = _crossing_cubes(field) & ~tracked
        if not missed.any():
            return field
        cube = np.argwhere(missed)


def _project(dist: MeshDistance, points: np.ndarray, distance_mm: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points moved along (p - closest lumen point) to distance D from that point; the
    offset's unit normal there (zero where the direction is undefined); and the distance - D
    before the move (see `_settle` for how exact the moved point is).

    Unsigned: every point asked about lies a voxel or so off the offset, outside the lumen."""
    d, closest, _ = dist.closest_points(points)
    ok = d > 1e-9
    normal = np.zeros_like(points)
    normal[ok] = (points[ok] - closest[ok]) / d[ok, None]
    out = points.copy()
    out[ok] = closest[ok] + normal[ok] * distance_mm
    return out, normal, d - distance_mm


def _settle(dist: MeshDistance, points: np.ndarray, normal: np.ndarray, error: np.ndarray,
            distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Projected points (`_project`, with their error before the move) made exact to _EXACT_MM.

    A point farther than D moved towards its closest point and lies exactly at D: no other
    lumen point came nearer by more than the move. A point nearer than D moved away, by
    -error, and may have come within D of another branch (across a crease), by at most the
    move: one that moved more than _EXACT_MM is measured and moved again, up to _REPROJECT
    times."""
    points, normal = points.copy(), normal.copy()
    todo = np.flatnonzero(error < -_EXACT_MM)
    for _ in range(_REPROJECT):
        if not len(todo):
            break
        points[todo], normal[todo], err = _project(dist, points[todo], distance_mm)
        todo = todo[err < -_EXACT_MM]
    return points, normal


def _onto(dist: MeshDistance, points: np.ndarray, distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Points moved onto the offset (within _EXACT_MM), and the offset's normal there."""
    return _settle(dist, *_project(dist, points, distance_mm), distance_mm)


def _edges(faces: np.ndarray, n_verts: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (k, 2), and each face's edge ids (m, 3) of (v0v1, v1v2, v2v0)."""
    half = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, edge_id = np.unique(half[:, 0] * n_verts + half[:, 1], return_inverse=True)
    return np.stack([keys // n_verts, keys % n_verts], axis=1), edge_id.reshape(-1, 3)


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


def _planes_meet(pa: np.ndarray, na: np.ndarray, pb: np.ndarray, nb: np.ndarray, near: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the point nearest `near` on the line where the planes (pa, na) and (pb, nb)
    meet, and whether the planes are far enough from parallel (and the normals known) for it
    to mean anything; `near` itself where not."""
    c = np.einsum("ij,ij->i", na, nb)
    # planes facing apart (c near -1: a thin sheet's two sides) are as parallel as planes
    # facing alike, and meet nowhere: 1 - c^2 would divide by zero
    ok = (np.abs(c) < _CREASE_COS) & np.any(na != 0, axis=1) & np.any(nb != 0, axis=1)
    det = np.where(ok, 1.0 - c * c, 1.0)
    # min |x - near| subject to na.(x - pa) = 0 and nb.(x - pb) = 0
    r0 = np.einsum("ij,ij->i", na, pa - near)
    r1 = np.einsum("ij,ij->i", nb, pb - near)
    x = near + ((r0 - c * r1) / det)[:, None] * na + ((r1 - c * r0) / det)[:, None] * nb
    return np.where(ok[:, None], x, near), ok


def _measure_edges(dist: MeshDistance, verts: np.ndarray, normal: np.ndarray, edges: np.ndarray,
                   distance_mm: float) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Measure edges that may cross a crease: the largest |sd - D| found along each, and
    what `_split_measured` needs to place its new vertex.

    Along the chord the closest lumen point jumps at a crease, and the chord strays most
    there: the chord is bisected towards the jump (the half whose ends' closest points lie
    farther apart), _BISECTIONS times, and measured at each step and where the ends' tangent
    planes meet (the crease itself where both sides are flat). Returns the error (k,) and
    (worst point as projected (k, 3), its normal, its sd - D, whether it lies in the last
    bracket (k,), the bracket's ends as projected (k, 2, 3), their normals (k, 2, 3))."""
    a, b = verts[edges[:, 0]], verts[edges[:, 1]]
    na, nb = normal[edges[:, 0]], normal[edges[:, 1]]
    span = b - a
    meet, _ = _planes_meet(a, na, b, nb, 0.5 * (a + b))
    pos, nrm, err = _project(dist, meet, distance_mm)
    worst = np.abs(err)
    worst_t = np.einsum("ij,ij->i", meet - a, span) / np.maximum(np.einsum("ij,ij->i", span, span), 1e-300)
    lo_t, hi_t = np.zeros(len(edges)), np.ones(len(edges))
    lo_pos, lo_nrm, hi_pos, hi_nrm = a.copy(), na.copy(), b.copy(), nb.copy()
    for _ in range(_BISECTIONS):
        t = 0.5 * (lo_t + hi_t)
        p, n, e = _project(dist, a + t[:, None] * span, distance_mm)
        new = np.abs(e) > worst
        worst[new], err[new], worst_t[new], pos[new], nrm[new] = np.abs(e[new]), e[new], t[new], p[new], n[new]
        # keep the half across which the closest point moves the more
        foot = p - distance_mm * n
        upper = np.linalg.norm(foot - (hi_pos - distance_mm * hi_nrm), axis=1) > \
            np.linalg.norm(foot - (lo_pos - distance_mm * lo_nrm), axis=1)
        lo_t[upper], lo_pos[upper], lo_nrm[upper] = t[upper], p[upper], n[upper]
        hi_t[~upper], hi_pos[~upper], hi_nrm[~upper] = t[~upper], p[~upper], n[~upper]
    in_bracket = (worst_t >= lo_t - 1e-9) & (worst_t <= hi_t + 1e-9)
    return worst, (pos, nrm, err, in_bracket, np.stack([lo_pos, hi_pos], axis=1), np.stack([lo_nrm, hi_nrm], axis=1))


def _split_measured(dist: MeshDistance, a: np.ndarray, b: np.ndarray, found: tuple[np.ndarray, ...],
                    distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """New vertices (and normals) on measured edges a-b, `found` by `_measure_edges`.

    Where the worst point lies in the last bracket, on the crease: where the tangent planes
    at the bracket's ends (close to it on either side) meet, projected. Elsewhere (a smooth
    hollow rather than a crease) the worst point as projected. A point whose projection does
    not fall well inside the edge (a point in a crease's valley may slide to one end) is
    passed over for the edge's midpoint."""
    pos, nrm, err, in_bracket, bracket, bracket_normal = found
    x, planar = _planes_meet(bracket[in_bracket, 0], bracket_normal[in_bracket, 0], bracket[in_bracket, 1],
                             bracket_normal[in_bracket, 1], bracket[in_bracket].mean(axis=1))
    at = np.flatnonzero(in_bracket)[planar]
    worst = np.setdiff1d(np.arange(len(pos)), at)
    pos[worst], nrm[worst] = _settle(dist, pos[worst], nrm[worst], err[worst], distance_mm)
    pos[at], nrm[at] = _onto(dist, x[planar], distance_mm)
    span = b - a
    t = np.einsum("ij,ij->i", pos - a, span) / np.maximum(np.einsum("ij,ij->i", span, span), 1e-300)
    bad = np.flatnonzero(~((t > 0.02) & (t < 0.98)))
    pos[bad], nrm[bad] = _onto(dist, 0.5 * (a[bad] + b[bad]), distance_mm)
    return pos, nrm


def _refine(dist: MeshDistance, verts: np.ndarray, normal: np.ndarray, faces: np.ndarray,
            distance_mm: float, min_edge: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Split facets whose chord leaves the offset, projecting the new vertices, until every
    facet is estimated, or measured, within _SPLIT_MM.

    Where the offset is smooth a chord of length L between points whose normals are at angle
    t strays L t / 8 from a circular arc (a facet's interior L t / 6): such facets are split
    at edge midpoints on that estimate alone. Smooth means the ends' closest lumen points lie
    at most _STRETCH times farther apart than the ends: the offset's concave radius is then at
    least distance / (_STRETCH - 1), and its convex radius is at least the distance anyway.
    Where they lie farther apart the offset may crease (the closest point jumps from one
    branch to another): there the edges are measured (`_measure_edges`; not those whose V
    bound from the normals is under half the tolerance), and so are the facets' centroids,
    and an edge found off is split where `_split_measured` puts it (on the crease). Only the
    faces made by the last split (and their neighbours) are looked at again, an edge measured
    within tolerance is not measured again, and edges shorter than `min_edge` are never split
    (where two branches' offsets all but touch, a slit thinner than the tolerance, splitting
    would never end). Returns vertices, faces and the number of split rounds.
    """
    fresh = np.ones(len(faces), dtype=bool)
    verified = np.zeros(0, dtype=np.int64)  # keys of edges measured within tolerance
    for rounds in range(_MAX_SPLIT_ROUNDS + 1):
        # the faces sharing a vertex with a fresh one hold every edge a split can touch
        near = np.zeros(len(verts), dtype=bool)
        near[faces[fresh]] = True
        sub = np.flatnonzero(near[faces].any(axis=1))
        sfaces = faces[sub]
        edges, edge_id = _edges(sfaces, len(verts))
        face = np.flatnonzero(fresh[sub])
        cand = np.unique(edge_id[face])
        v0, v1 = verts[edges[cand, 0]], verts[edges[cand, 1]]
        n0, n1 = normal[edges[cand, 0]], normal[edges[cand, 1]]
        length = np.linalg.norm(v1 - v0, axis=1)
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", n0, n1), -1.0, 1.0))
        foot_gap = np.linalg.norm((v1 - distance_mm * n1) - (v0 - distance_mm * n0), axis=1)
        unknown = ~(np.any(n0 != 0, axis=1) & np.any(n1 != 0, axis=1))
        per_edge = np.zeros((3, len(edges)))  # length, angle, crease
        per_edge[:, cand] = length, angle, (foot_gap > _STRETCH * length + 1e-9) | unknown
        f_len, f_angle, f_crease = per_edge[:, edge_id[face]]
        crease = f_crease.any(axis=1)
        mark = np.zeros(len(edges), dtype=bool)
        # smooth facets: split the edges the estimate puts off, or the longest one
        smooth = face[~crease]
        sag = f_len[~crease] * f_angle[~crease]
        over = sag.max(axis=1) / 6 > _SPLIT_MM
        mark[edge_id[smooth][sag / 8 > _SPLIT_MM]] = True
        mark[edge_id[smooth[over], np.argmax(f_len[~crease][over], axis=1)]] = True
        # creases: measured along the edges and at the centroids
        creased = face[crease]
        check = np.unique(edge_id[creased])
        key = edges[check, 0] * _KEY + edges[check, 1]
        # a V of two planes through the ends, tangent there, strays at most (L / 2) tan(t / 2)
        v_bound = 0.5 * per_edge[0, check] * np.tan(0.5 * np.minimum(per_edge[1, check], 3.0))
        check = check[~np.isin(key, verified) & (v_bound > _SPLIT_MM / 2)]
        worst, found = _measure_edges(dist, verts, normal, edges[check], distance_mm)
        off_edge = worst > _SPLIT_MM
        mark[check[off_edge]] = True
        verified = np.concatenate([verified, edges[check[~off_edge], 0] * _KEY + edges[check[~off_edge], 1]])
        _, _, c_err = _project(dist, verts[sfaces[creased]].mean(axis=1), distance_mm)
        mark[edge_id[creased[np.abs(c_err) > _SPLIT_MM]].reshape(-1)] = True
        splittable = np.zeros(len(edges), dtype=bool)
        splittable[cand[length > min_edge]] = True
        mark &= splittable
        if not mark.any() or rounds == _MAX_SPLIT_ROUNDS:
            break
        todo = np.flatnonzero(mark)
        row = np.full(len(edges), -1, dtype=np.int64)
        row[check] = np.arange(len(check))
        r = row[todo]
        measured = r >= 0
        new_pos = np.empty((len(todo), 3))
        new_normal = np.empty((len(todo), 3))
        # estimated edges: at the midpoint
        plain = edges[todo[~measured]]
        new_pos[~measured], new_normal[~measured] = _onto(dist, verts[plain].mean(axis=1), distance_mm)
        # measured edges: as measured
        r = r[measured]
        new_pos[measured], new_normal[measured] = _split_measured(
            dist, verts[edges[check[r], 0]], verts[edges[check[r], 1]], tuple(x[r] for x in found), distance_mm)
        new_vertex = np.full(len(edges), -1, dtype=np.int64)
        new_vertex[todo] = len(verts) + np.arange(len(todo))
        verts = np.vstack([verts, new_pos])
        normal = np.vstack([normal, new_normal])
        touched = (new_vertex[edge_id] >= 0).any(axis=1)
        keep = np.ones(len(faces), dtype=bool)
        keep[sub[touched]] = False
        faces = np.concatenate([faces[keep], _split_marked(sfaces[touched], edge_id[touched], new_vertex)])
        fresh = np.zeros(len(faces), dtype=bool)
        fresh[keep.sum():] = True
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
    _, edge_id = _edges(faces, len(verts))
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

    The default voxel is 0.6 mm, or 0.3 x distance_mm if finer. Vertices lie at distance_mm
    from `mesh` (within 0.005 mm), facet interiors within 0.05 mm (measured: module
    docstring). ValueError on a non-positive distance or voxel; GeometryError if the
    result is not one closed solid.
    """
    from skimage.measure import marching_cubes

    if not distance_mm > 0:
        raise ValueError(f"offset distance must be positive, got {distance_mm}")
    h = float(voxel_mm if voxel_mm is not None else min(DEFAULT_VOXEL_MM, _VOXEL_PER_DISTANCE * distance_mm))
    if not h > 0:
        raise ValueError(f"voxel size must be positive, got {voxel_mm}")
    dist = MeshDistance(mesh)
    lo, hi = mesh.bbox()
    pad = distance_mm + 3 * h  # the level set lies within the bbox grown by distance_mm
    origin = lo - pad
    shape = tuple(int(n) for n in np.ceil((hi - lo + 2 * pad) / h).astype(int) + 1)
    field = _tracked_field(dist, origin, shape, h, distance_mm, _seed_points(mesh, distance_mm))
    verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(h, h, h), method="lewiner",
                                        allow_degenerate=False)
    # exact projection: step along (v - closest) to distance D
    verts, normal = _onto(dist, verts.astype(np.float64) + origin, distance_mm)
    verts, faces, _ = _refine(dist, verts, normal, faces.astype(np.int64), distance_mm, h / 64)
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
