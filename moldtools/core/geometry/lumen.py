"""Lumen import and validation: read the airway surface, repair only what is safe, refuse
what the mold design cannot use, and report what was found.

Safe repairs (each listed in `LumenReport.repairs`): merging vertices with identical
coordinates, dropping faces that use one vertex twice and exact duplicate faces, making the
winding consistent where the surface is a closed manifold (unambiguous: one orientation per
shell up to a global flip), and flipping a globally inverted surface (negative volume).

Refused, each with one `InputError` that names every problem found: an open surface
(boundary loops), edges shared by more than two faces, more than one shell, a winding that
cannot be made consistent, and a size that says the file is not in millimetres.

Units. The largest bounding-box extent of an airway lumen lies between `LUMEN_EXTENT_MM`
= 15 and 500 mm: the trachea alone is ~43 mm long at birth and 60-75 mm at 2-6 years
(Griscom et al., "Dimensions of the trachea to age 6 years related to height": length_cm =
0.050 height_cm + 1.78), so 15 mm leaves room for a short tracheal segment of a neonate; an
adult tree to the segmental bronchi spans ~100-250 mm (LIDC0066 gen0-4: 216 mm; all
generations: 262 mm), and 500 mm is twice that. The ranges read as mm, cm and m do not overlap
below 15 mm, so a too-small extent points to one unit. A file whose extent is in
range read as mm is taken as mm; outside it, the message names the extent found and the unit
that would make it an airway ("rerun with --units cm"). Explicit units are checked the same way.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import cKDTree

from moldtools.core.errors import InputError
from moldtools.core.io.mesh_io import read_mesh, weld_vertices
from moldtools.core.geometry.mesh import TriMesh

UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
LUMEN_EXTENT_MM = (15.0, 500.0)

_CLOSE_FIX = ("close the holes / cap the cut ends and export a closed surface "
              "(Meshmixer: Inspector > Auto Repair All; 3D Slicer: Surface Toolbox > Fill holes, "
              "or cap the segment before export; Mimics: Fix Wizard > Holes)")
_SHELL_FIX = ("keep the largest shell and export only that one (Meshmixer: Edit > Separate Shells; "
              "3D Slicer: Segment Editor > Islands > Keep largest island; Mimics: Region Growing "
              "before Calculate Part)")
_MANIFOLD_FIX = ("remove the non-manifold parts (Meshmixer: Inspector; Mimics: Fix Wizard > "
                 "Bad edges / Noise shells) and export again")


@dataclass
class LumenReport:
    """What `load_lumen` found and did; figures are of the returned (repaired, mm) mesh."""

    triangles: int
    watertight: bool
    volume_mm3: float
    bbox_mm: tuple[list[float], list[float]]
    components: int
    self_intersections: int
    orientation: str  # the input's winding: "outward", "inward" (flipped) or "mixed" (made consistent)
    repairs: list[str]
    units: str
    scale: float
    path: str = ""
    vertices: int = 0
    genus: int = 0
    timings_s: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON-serialisable dict."""
        d = asdict(self)
        d["bbox_mm"] = [list(map(float, self.bbox_mm[0])), list(map(float, self.bbox_mm[1]))]
        return d


@dataclass
class EdgeTopology:
    """Edge structure of a triangle mesh."""

    boundary_edges: int
    boundary_loops: int
    nonmanifold_edges: int
    inconsistent_edges: int  # manifold edges whose two faces run them the same way
    face_pairs: np.ndarray  # (k, 2) faces sharing a manifold edge
    same_direction: np.ndarray  # (k,) bool, per face pair: the shared edge is run the same way
    nonmanifold_links: np.ndarray  # (l, 2) faces around non-manifold edges (for the shell count)


def load_lumen(path: str | Path, units: str | None = None) -> tuple[TriMesh, LumenReport]:
    """Read, repair (safely) and validate an airway lumen surface; return it in mm with a report.

    `units`: "mm", "cm" or "m" (the file's unit); None means mm, but a size that says cm or m
    is refused with a message naming it. Raises `InputError` for anything not usable.
    """
    path = Path(path)
    t0 = time.perf_counter()
    mesh = read_mesh(path)
    t_read = time.perf_counter() - t0
    mesh, report = validate_lumen(mesh, units, path)
    report.timings_s = {"read": round(t_read, 4), **report.timings_s, "total": round(time.perf_counter() - t0, 4)}
    return mesh, report


def validate_lumen(mesh: TriMesh, units: str | None = None, path: str | Path | None = None) -> tuple[TriMesh, LumenReport]:
    """`load_lumen` for a mesh already in memory (`path` only names it in messages)."""
    if units is not None and units not in UNIT_SCALE:
        raise InputError(f"unknown units '{units}'", path=path, fix="use --units mm, cm or m")
    t0 = time.perf_counter()
    mesh, repairs = _safe_repairs(mesh)
    if mesh.n_faces == 0:
        raise InputError("the surface has no faces of non-zero size", path=path,
                         fix="export the lumen again as a closed triangle surface")
    topo = edge_topology(mesh)
    labels = face_components(mesh.n_faces, np.concatenate([topo.face_pairs, topo.nonmanifold_links]))
    n_comp = int(labels.max()) + 1

    problems: list[tuple[str, str]] = []
    if topo.boundary_edges:
        problems.append((f"the surface is open: {topo.boundary_loops} boundary loop(s) ({topo.boundary_edges} "
                         "boundary edges); the lumen must be one closed surface", _CLOSE_FIX))
    if topo.nonmanifold_edges:
        problems.append((f"{topo.nonmanifold_edges} edges are shared by more than two faces (non-manifold)",
                         _MANIFOLD_FIX))
    if n_comp > 1:
        problems.append((f"the surface has {n_comp} separate shells ({_shell_sizes(mesh, labels)}); "
                         "the lumen must be one shell", _SHELL_FIX))

    orientation = "outward"
    if topo.inconsistent_edges and not topo.nonmanifold_edges:
        oriented = orient_consistently(mesh, topo)
        if oriented is None:
            problems.append(("the surface cannot be oriented consistently (non-orientable)", _MANIFOLD_FIX))
        else:
            mesh, flipped = oriented
            orientation = "mixed"
            repairs.append(f"made the winding consistent: flipped {flipped} of {mesh.n_faces} faces")
    elif topo.inconsistent_edges:
        problems.append((f"{topo.inconsistent_edges} edges have inconsistent winding", _MANIFOLD_FIX))
    if not problems and mesh.volume() < 0:
        mesh = TriMesh(mesh.vertices, mesh.faces[:, ::-1])
        orientation = "inward" if orientation == "outward" else orientation
        repairs.append("inverted all faces: the surface was inside-out (negative volume)")

    lo, hi = mesh.bbox()
    scale, unit_problem = check_units(float((hi - lo).max()), units)
    if unit_problem:
        problems.append(unit_problem)
    if problems:
        raise InputError("; ".join(p for p, _ in problems), path=path,
                         fix="; ".join(dict.fromkeys(f for _, f in problems)))

    if scale != 1.0:
        mesh = TriMesh(mesh.vertices * scale, mesh.faces)
    t1 = time.perf_counter()
    n_x = count_self_intersections(mesh)
    t_x = time.perf_counter() - t1
    lo, hi = mesh.bbox()
    euler = len(mesh.vertices) - (3 * mesh.n_faces) // 2 + mesh.n_faces
    report = LumenReport(
        triangles=mesh.n_faces, watertight=True,  # boundary, non-manifold and winding checked above
        volume_mm3=mesh.volume(),
        bbox_mm=(lo.tolist(), hi.tolist()), components=n_comp, self_intersections=n_x,
        orientation=orientation, repairs=repairs, units=units or "mm", scale=scale,
        path=str(path) if path is not None else "", vertices=len(mesh.vertices), genus=(2 - euler) // 2,
        timings_s={"validate": round(time.perf_counter() - t0, 4), "self_intersections": round(t_x, 4)},
    )
    return mesh, report


def check_units(extent: float, units: str | None) -> tuple[float, tuple[str, str] | None]:
    """Scale to mm for `units`, and a (problem, fix) if the largest extent (file units) is no
    airway size in those units (None = mm)."""
    lo, hi = LUMEN_EXTENT_MM
    unit = units or "mm"
    scale = UNIT_SCALE[unit]
    if lo <= extent * scale <= hi:
        return scale, None
    fits = [u for u, s in UNIT_SCALE.items() if lo <= extent * s <= hi and u != unit]
    verdict = "too small" if extent * scale < lo else "too large"
    size = f"{extent:.4g} {unit}" + (f" = {extent * scale:.4g} mm" if unit != "mm" else "")
    problem = (f"its size says it is not in {unit}: the largest extent {size} is {verdict} for an airway "
               f"lumen (expected {lo:g}-{hi:g} mm; a newborn's trachea alone is ~40 mm long, an adult tree "
               "~100-250 mm)")
    if fits:
        problem += "; " + " or ".join(f"read as {u} it is {extent * UNIT_SCALE[u]:.4g} mm" for u in fits)
        fix = " or ".join(f"rerun with --units {u}" for u in fits) + " if that is the file's unit"
    else:
        fix = "rescale the surface to millimetres in your mesh tool and export again"
    return scale, (problem, fix)


def _safe_repairs(mesh: TriMesh) -> tuple[TriMesh, list[str]]:
    """Merge identical vertices, drop faces using a vertex twice and exact duplicate faces."""
    repairs: list[str] = []
    welded = weld_vertices(mesh)
    if len(welded.vertices) < len(mesh.vertices):
        repairs.append(f"merged {len(mesh.vertices) - len(welded.vertices)} duplicate vertices")
    f = welded.faces
    degenerate = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    if degenerate.any():
        repairs.append(f"dropped {int(degenerate.sum())} degenerate faces (a vertex used twice)")
        f = f[~degenerate]
    # duplicates: the same cyclic order (a copy); opposite orders are left for the checks
    roll = np.argmin(f, axis=1)
    canon = np.stack([f[np.arange(len(f)), (roll + k) % 3] for k in range(3)], axis=1)
    order = np.lexsort((canon[:, 2], canon[:, 0] * np.int64(len(welded.vertices)) + canon[:, 1]))
    repeat = np.zeros(len(f), dtype=bool)
    repeat[order[1:]] = (canon[order[1:]] == canon[order[:-1]]).all(axis=1)
    if repeat.any():
        repairs.append(f"dropped {int(repeat.sum())} duplicate faces")
        f = f[~repeat]
    used = np.zeros(len(welded.vertices), dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        return TriMesh(welded.vertices[used], remap[f]), repairs
    return TriMesh(welded.vertices, f), repairs


def edge_topology(mesh: TriMesh) -> EdgeTopology:
    """Boundary edges and loops, non-manifold edges, and the face pairs across manifold edges."""
    f = mesh.faces
    nv = np.int64(len(mesh.vertices))
    a = f.ravel()
    b = f[:, [1, 2, 0]].ravel()
    key = np.minimum(a, b) * nv + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    start = np.flatnonzero(np.concatenate(([True], sk[1:] != sk[:-1])))
    counts = np.diff(np.append(start, len(sk)))
    boundary = start[counts == 1]
    two = start[counts == 2]
    h0, h1 = order[two], order[two + 1]  # half-edge ids (face * 3 + corner)
    same = a[h0] == a[h1]
    bkey = sk[boundary]
    loops = 0
    if len(bkey):
        ends = np.stack([bkey // nv, bkey % nv], axis=1)
        verts, inv = np.unique(ends, return_inverse=True)
        g = sparse.coo_matrix((np.ones(len(ends)), (inv.reshape(-1, 2)[:, 0], inv.reshape(-1, 2)[:, 1])),
                              shape=(len(verts), len(verts)))
        loops = connected_components(g, directed=False)[0]
    # faces around a non-manifold edge still belong to one shell: chain them for the count
    many = start[counts > 2]
    links = [np.zeros((0, 2), dtype=np.int64)]
    for k in range(int(counts.max()) - 1):
        grp = many[counts[counts > 2] > k + 1]
        links.append(np.stack([order[grp + k], order[grp + k + 1]], axis=1) // 3)
    return EdgeTopology(
        boundary_edges=int(len(boundary)), boundary_loops=int(loops), nonmanifold_edges=int(len(many)),
        inconsistent_edges=int(same.sum()), face_pairs=np.stack([h0, h1], axis=1) // 3,
        same_direction=same, nonmanifold_links=np.concatenate(links),
    )


def face_components(n_faces: int, face_pairs: np.ndarray) -> np.ndarray:
    """Shell label per face (faces connected through shared edges)."""
    g = sparse.coo_matrix((np.ones(len(face_pairs)), (face_pairs[:, 0], face_pairs[:, 1])), shape=(n_faces, n_faces))
    return connected_components(g, directed=False)[1]


def _shell_sizes(mesh: TriMesh, labels: np.ndarray) -> str:
    sizes = np.bincount(labels)
    order = np.argsort(sizes)[::-1]
    parts = []
    for c in order[:5]:
        shell = TriMesh(mesh.vertices, mesh.faces[labels == c])
        ext = shell.bbox()[1] - shell.bbox()[0]
        parts.append(f"{sizes[c]:,} triangles, extent {ext.max():.3g}")
    more = f", and {len(order) - 5} more" if len(order) > 5 else ""
    return "; ".join(parts) + more


def orient_consistently(mesh: TriMesh, topo: EdgeTopology) -> tuple[TriMesh, int] | None:
    """Flip faces so that every manifold edge is run in opposite directions by its two faces
    (propagated over a spanning tree of each shell); None if no such orientation exists.
    Each shell keeps the orientation of its lowest-numbered face; the caller fixes the sign."""
    n = mesh.n_faces
    p, q = topo.face_pairs[:, 0], topo.face_pairs[:, 1]
    w = topo.same_direction.astype(np.int8) + 1  # 1 = keep relative, 2 = flip relative (0 is "no edge")
    shells = connected_components(sparse.coo_matrix((w, (p, q)), shape=(n, n)), directed=False)[1]
    roots = np.unique(shells, return_index=True)[1]
    # one breadth-first search from a virtual node n linked to every shell's first face
    rows = np.concatenate([p, q, roots, np.full(len(roots), n)])
    cols = np.concatenate([q, p, np.full(len(roots), n), roots])
    g = sparse.coo_matrix((np.concatenate([w, w, np.ones(2 * len(roots), np.int8)]), (rows, cols)),
                          shape=(n + 1, n + 1)).tocsr()
    _, parent = breadth_first_order(g, n, directed=False, return_predecessors=True)
    parent = parent[:n].astype(np.int64)
    parent[parent == n] = -1  # shell roots keep their orientation
    has = parent >= 0
    flip = np.zeros(n, dtype=np.int8)
    flip[has] = np.asarray(g[parent[has], np.flatnonzero(has)]).ravel() - 1
    # parity to the root by pointer jumping: flip[v] ^= flip[parent[v]] while parents remain
    up = parent.copy()
    while (up >= 0).any():
        on = up >= 0
        flip[on] ^= flip[up[on]]
        up[on] = up[up[on]]
    faces = np.where(flip[:, None] == 1, mesh.faces[:, ::-1], mesh.faces)
    fixed = TriMesh(mesh.vertices, faces)
    if edge_topology(fixed).inconsistent_edges:
        return None
    return fixed, int(flip.sum())


def count_self_intersections(mesh: TriMesh, chunk: int = 400_000) -> int:
    """Number of triangle pairs that cross each other (touching at shared vertices/edges
    does not count; coplanar overlaps are not detected).

    Candidates: triangles are binned by bounding radius into doubling levels, and a KD-tree
    per level finds centroid pairs closer than the two levels' largest radii (so triangles of
    very different sizes cost no more than their own neighbourhood). Then bounding-box and
    plane-side rejection, then exact segment-triangle tests: pairs with no common vertex test
    all six edges, pairs sharing one vertex the two edges opposite it (unless that vertex's
    fan is flat, see `_flat_fans`); edge neighbours skip.
    """
    tri = mesh.triangles
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    positive = rad[rad > 0]
    if not len(positive):
        return 0
    level = np.clip(np.floor(np.log2(np.maximum(rad, 1e-300) / np.median(positive))), -3, 4).astype(int) + 3
    groups = [g for g in (np.flatnonzero(level == k) for k in range(8)) if len(g)]
    trees = [cKDTree(cen[g]) for g in groups]
    r_max = [float(rad[g].max()) for g in groups]
    eps = 1e-9 * float(np.abs(mesh.vertices).max() + 1.0)
    # float32 boxes, widened so that rounding never shrinks them
    pad = 1e-6 * float(np.abs(mesh.vertices).max() + 1.0)
    lo = [np.ascontiguousarray(c) for c in (tri.min(axis=1) - pad).astype(np.float32).T]
    hi = [np.ascontiguousarray(c) for c in (tri.max(axis=1) + pad).astype(np.float32).T]
    normal = mesh.face_normals(normalize=True)
    offset = np.einsum("ij,ij->i", normal, tri[:, 0])
    flat = _flat_fans(mesh)
    total = 0
    for a in range(len(groups)):
        for b in range(a, len(groups)):
            r = r_max[a] + r_max[b]
            if a == b:
                pairs = groups[a][trees[a].query_pairs(r, output_type="ndarray")]
            else:
                m = trees[a].sparse_distance_matrix(trees[b], r, output_type="ndarray")
                pairs = np.stack([groups[a][m["i"]], groups[b][m["j"]]], axis=1)
            for s in range(0, len(pairs), chunk):
                part = pairs[s:s + chunk]
                for k in range(3):  # boxes overlap: one axis at a time, on the survivors
                    i, j = part[:, 0], part[:, 1]
                    part = part[(lo[k][i] <= hi[k][j]) & (lo[k][j] <= hi[k][i])]
                total += int(_crossing_pairs(mesh, part, normal, offset, eps, flat).sum())
    return total


def _flat_fans(mesh: TriMesh) -> np.ndarray:
    """Per vertex: its faces, projected along the vertex normal, tile a disk exactly once
    (every corner angle positive, the angles summing to 2 pi). Two faces of such a fan that
    share only this vertex project into disjoint sectors, so they cannot cross."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    s, a, b = f.ravel(), f[:, [1, 2, 0]].ravel(), f[:, [2, 0, 1]].ravel()
    vn = np.stack([np.bincount(s, weights=np.repeat(fn[:, k], 3), minlength=len(v)) for k in range(3)], axis=1)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
    n = vn[s]
    e1, e2 = v[a] - v[s], v[b] - v[s]
    e1 -= np.einsum("ij,ij->i", e1, n)[:, None] * n
    e2 -= np.einsum("ij,ij->i", e2, n)[:, None] * n
    angle = np.arctan2(np.einsum("ij,ij->i", np.cross(e1, e2), n), np.einsum("ij,ij->i", e1, e2))
    folded = np.bincount(s, weights=angle <= 1e-9, minlength=len(v))
    return (folded == 0) & (np.abs(np.bincount(s, weights=angle, minlength=len(v)) - 2 * np.pi) < 1e-6)


def _crossing_pairs(mesh: TriMesh, pairs: np.ndarray, normal: np.ndarray, offset: np.ndarray,
                    eps: float, flat: np.ndarray | None = None) -> np.ndarray:
    """Per candidate pair (bounding boxes overlap), whether the two triangles cross;
    `flat` (per vertex, see `_flat_fans`) lets pairs that share a flat-fan vertex skip."""
    fi, fj = mesh.faces[pairs[:, 0]], mesh.faces[pairs[:, 1]]
    shared = fi[:, :, None] == fj[:, None, :]
    n_shared = np.count_nonzero(shared.reshape(-1, 9), axis=1)
    test = n_shared < 2
    if flat is not None:
        one = np.flatnonzero(n_shared == 1)
        corner = shared[one].any(axis=2).argmax(axis=1)
        test[one[flat[fi[one, corner]]]] = False
    keep = np.flatnonzero(test)
    pi, pj = pairs[keep, 0], pairs[keep, 1]
    A, B = mesh.vertices[fi[keep]], mesh.vertices[fj[keep]]
    side = _straddles(B, normal[pi], offset[pi], eps) & _straddles(A, normal[pj], offset[pj], eps)
    idx, A, B = keep[side], A[side], B[side]
    hit = np.zeros(len(pairs), dtype=bool)
    if not len(idx):
        return hit
    shared, n_shared = shared[idx], n_shared[idx]
    res = np.zeros(len(idx), dtype=bool)
    none = n_shared == 0
    for k in range(3):  # all six edges for pairs with no common vertex
        res[none] |= _segment_hits(A[none, k], A[none, (k + 1) % 3], B[none])
        res[none] |= _segment_hits(B[none, k], B[none, (k + 1) % 3], A[none])
    one = np.flatnonzero(n_shared == 1)
    if len(one):  # only the edges opposite the common corner can cross the other triangle
        Ao, Bo, sh = A[one], B[one], shared[one]
        si, sj = sh.any(axis=2).argmax(axis=1), sh.any(axis=1).argmax(axis=1)
        r = np.arange(len(one))
        res[one] |= _segment_hits(Ao[r, (si + 1) % 3], Ao[r, (si + 2) % 3], Bo)
        res[one] |= _segment_hits(Bo[r, (sj + 1) % 3], Bo[r, (sj + 2) % 3], Ao)
    hit[idx] = res
    return hit


def _straddles(corners: np.ndarray, normal: np.ndarray, offset: np.ndarray, eps: float) -> np.ndarray:
    """The (k, 3, 3) corners are not all on one (closed) side of the planes (unit normal,
    offset): a triangle that only touches a plane does not cross it."""
    d = np.einsum("ikj,ij->ik", corners, normal) - offset[:, None]
    return ~((d >= -eps).all(axis=1) | (d <= eps).all(axis=1))


def _segment_hits(p0: np.ndarray, p1: np.ndarray, T: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Segment p0-p1 crosses the interior of triangle T (Moller-Trumbore, strict bounds)."""
    d = p1 - p0
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) * np.linalg.norm(d, axis=1)
    ok = np.abs(det) > 1e-12 * scale
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - T[:, 0]
    u = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, qv)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    return ok & (u > tol) & (v > tol) & (u + v < 1 - tol) & (t > tol) & (t < 1 - tol)
