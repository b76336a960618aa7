"""Exact point-to-mesh and segment-to-mesh distance, closest points and signed distance.

A bounding-volume hierarchy (median split, 4 faces per leaf) over the faces is traversed
nearest-child-first for each query, pruning every node farther than the best face found so
far; since a node's bound is a lower bound of its faces' distances, the answer is exact. A
node's bound is the larger of the distances to its axis-aligned box and to a flat cylinder
around its faces (axis: their mean normal), which is far tighter a few mm off an oblique
patch. Point-to-triangle distance is Ericson's closest-point-on-triangle (Real-Time
Collision Detection, 5.1.5). The sign uses the angle-weighted pseudonormal of the closest
feature (face, edge or vertex), correct everywhere for a closed, consistently oriented mesh
(Baerentzen & Aanaes, IEEE TVCG 2005).

Segments x + s d (0 <= s <= length, one direction d per call) are answered the same way:
the node boxes are refitted once per direction in a frame whose third axis is d, where the
distance from a segment to a box is the exact point-to-box formula with the box stretched
along d; a segment's distance to a face is the least of a crossing (0), its two ends to the
face and its distance to the three edges (Ericson 5.1.9), the exact minimum for a segment
and a triangle that do not cross. `first_within` gives the least s at which a segment comes
within r of the mesh: per face the first entry into the union of its prism of height 2r, its
edge cylinders and its corner spheres (the points within r of it), per node into its box
grown by r (in the d-frame, the upward segment's entry height).

`upper_bound` (one for all queries or one each): faces at or beyond it are never looked at,
so a query farther than that returns inf (face -1) and costs only the few nodes near it.
`least`: only the least distance of the set is wanted (and those below `exact_below`); every
query's bound also drops to the least distance its thread has found so far (never below
exact_below), so that least distance is exact; which others come back inf depends on the
threads' shares. A large set first answers every 16th of its queries, whose least bounds
them all (`_seeded_bound`).

Build and traversal are compiled with numba (a dependency of cadquery): per-point tree
descent in vectorised numpy or a cKDTree needs hundreds of candidate faces per point to
certify exactness at 2 mm from a fine mesh (measured: ~100 us per point at 177k faces); the
compiled traversal needs ~3.5-4 us per point at 0.8-2 mm from the 200k-face sample lumen on
one core (nodes and faces packed one row each: 5-5.5 us with one array per field, measured
on the same shared machine), and runs over chunks of the queries on all cores (numba prange,
2.45 us a point on 2 cores; fixed chunks, so the answers do not depend on the number of
threads; up to 128 queries run on the calling thread, waking the pool costs ~0.1 ms).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from moldtools.core.geometry import ray_kernels
from moldtools.core.geometry.mesh import TriMesh

# closest-feature codes returned per query: which part of the face holds the closest point
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)

_LEAF_FACES = 4
_CHUNK = 64  # queries per parallel task
_SERIAL_MAX = 2 * _CHUNK  # fewer queries run on the calling thread
_STACK = 256  # traversal stack: depth of a median-split tree over < 2^200 faces
_JIT = dict(cache=True, nogil=True)

# packed node row: box lo (0:3), hi (3:6), cylinder axis (6:9), centre (9:12),
# half-thickness (12), radius (13); packed face row: a (0:3), ab (3:6), ac (6:9),
# Gram matrix ab.ab, ac.ac, ab.ac (9:12)
_NODE_COLS = 14


@numba.njit(**_JIT)
def _closest_on_triangle(px, py, pz, f, j):
    """Ericson's closest point on face j (a + v ab + w ac): (squared distance, v, w, code)."""
    apx, apy, apz = px - f[j, 0], py - f[j, 1], pz - f[j, 2]
    abx, aby, abz = f[j, 3], f[j, 4], f[j, 5]
    acx, acy, acz = f[j, 6], f[j, 7], f[j, 8]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    # Ericson's d3..d6 through d1, d2 and the face's Gram matrix (ab.ab, ac.ac, ab.ac)
    d3 = d1 - f[j, 9]
    d4 = d2 - f[j, 11]
    d5 = d1 - f[j, 11]
    d6 = d2 - f[j, 10]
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
    qx = v * abx + w * acx - apx
    qy = v * aby + w * acy - apy
    qz = v * abz + w * acz - apz
    return qx * qx + qy * qy + qz * qz, v, w, code


@numba.njit(**_JIT)
def _build_bvh(lo, hi, centroid, leaf_size):
    """Median-split AABB tree: node boxes, first child (-1 for a leaf; the second child is
    the next node), face ranges, and the faces in tree order."""
    m = len(centroid)
    cap = 2 * m + 1  # a binary tree over m faces has at most 2m - 1 nodes
    node_lo = np.empty((cap, 3))
    node_hi = np.empty((cap, 3))
    first = np.full(cap, -1, dtype=np.int64)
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
        first[node] = n_nodes
        for cs, ce in ((s, mid), (mid, e)):
            span[n_nodes, 0], span[n_nodes, 1] = cs, ce
            stack[top] = n_nodes
            top += 1
            n_nodes += 1
    return node_lo[:n_nodes], node_hi[:n_nodes], first[:n_nodes], span[:n_nodes], order


@numba.njit(**_JIT)
def _pack_nodes(tri, area_normal, node_lo, node_hi, span, order):
    """Packed node rows: the box, and a flat cylinder (axis, centre, half-thickness, radius)
    holding the node's faces. The axis is the node's mean normal, so a nearly flat patch
    gets a thin disk: the distance to it bounds the faces' distances far more tightly than
    the box does where the query sits a few mm off an oblique surface."""
    n_nodes = len(span)
    nodes = np.zeros((n_nodes, _NODE_COLS))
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
        for k3 in range(3):
            nodes[node, k3] = node_lo[node, k3]
            nodes[node, 3 + k3] = node_hi[node, k3]
        nodes[node, 6], nodes[node, 7], nodes[node, 8] = nx, ny, nz
        nodes[node, 9], nodes[node, 10], nodes[node, 11] = cx, cy, cz
        # a hair of slack covers the rounding of the sums above
        nodes[node, 12] = thick * (1.0 + 1e-9) + 1e-12
        nodes[node, 13] = np.sqrt(rad2) * (1.0 + 1e-9) + 1e-12
    return nodes


@numba.njit(**_JIT)
def _node_dist2(px, py, pz, nodes, k):
    """Lower bound of the squared distance from p to any face under node k: the larger of
    the distances to its box and to its flat cylinder."""
    dx = max(nodes[k, 0] - px, 0.0, px - nodes[k, 3])
    dy = max(nodes[k, 1] - py, 0.0, py - nodes[k, 4])
    dz = max(nodes[k, 2] - pz, 0.0, pz - nodes[k, 5])
    box = dx * dx + dy * dy + dz * dz
    rx, ry, rz = px - nodes[k, 9], py - nodes[k, 10], pz - nodes[k, 11]
    hgt = abs(rx * nodes[k, 6] + ry * nodes[k, 7] + rz * nodes[k, 8])
    rho = np.sqrt(max(rx * rx + ry * ry + rz * rz - hgt * hgt, 0.0))
    dh = max(hgt - nodes[k, 12], 0.0)
    dr = max(rho - nodes[k, 13], 0.0)
    return max(box, dh * dh + dr * dr)


@numba.njit(**_JIT)
def _nearest_to_point(px, py, pz, best, nodes, first, span, faces, stack, stack_d2):
    """Nearest face closer than sqrt(best): (squared distance, face in tree order or -1, v, w, code)."""
    bface, bv, bw, bcode = -1, 0.0, 0.0, 0
    top = 1
    stack[0] = 0
    stack_d2[0] = _node_dist2(px, py, pz, nodes, 0)
    while top > 0:
        top -= 1
        if stack_d2[top] >= best:
            continue
        node = stack[top]
        c0 = first[node]
        if c0 < 0:
            # faces are stored in tree order: a leaf's faces are contiguous
            for j in range(span[node, 0], span[node, 1]):
                d2, v, w, code = _closest_on_triangle(px, py, pz, faces, j)
                if d2 < best:
                    best, bface, bv, bw, bcode = d2, j, v, w, code
            continue
        c1 = c0 + 1
        e0 = _node_dist2(px, py, pz, nodes, c0)
        e1 = _node_dist2(px, py, pz, nodes, c1)
        if e0 > e1:  # push the far child first so the near one is popped next
            c0, c1, e0, e1 = c1, c0, e1, e0
        if e1 < best:
            stack[top], stack_d2[top] = c1, e1
            top += 1
        if e0 < best:
            stack[top], stack_d2[top] = c0, e0
            top += 1
    return best, bface, bv, bw, bcode


@numba.njit(**_JIT)
def _points_range(lo, hi, tid, points, bound2, least, floor2, running, nodes, first, span, faces,
                  out_d2, out_face, out_v, out_w, out_code):
    """Nearest face of points lo..hi-1 (by thread tid); bound2 (n,) squared upper bounds,
    least and floor2 (the squared exact_below) as in the module docstring; running
    (threads,): the least squared distance each thread has found."""
    stack = np.empty(_STACK, dtype=np.int64)
    stack_d2 = np.empty(_STACK)
    for i in range(lo, hi):
        bound = max(min(bound2[i], running[tid]), floor2) if least else bound2[i]
        d2, j, v, w, code = _nearest_to_point(points[i, 0], points[i, 1], points[i, 2], bound,
                                              nodes, first, span, faces, stack, stack_d2)
        if j < 0:
            d2 = np.inf
        elif d2 < running[tid]:
            running[tid] = d2
        out_d2[i], out_face[i], out_v[i], out_w[i], out_code[i] = d2, j, v, w, code


@numba.njit(parallel=True, **_JIT)
def _points_parallel(points, *args):
    """_points_range over fixed chunks of the points, on all threads."""
    n = len(points)
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _points_range(c * _CHUNK, min(n, (c + 1) * _CHUNK), numba.get_thread_id(), points, *args)


@numba.njit(**_JIT)
def _refit_boxes(rot, faces, first, span):
    """Node boxes (lo, hi) of the faces in the frame whose axes are the rows of rot."""
    n_nodes = len(first)
    lo = np.empty((n_nodes, 3))
    hi = np.empty((n_nodes, 3))
    # children are numbered after their parent: a backward sweep meets them first
    for node in range(n_nodes - 1, -1, -1):
        c0 = first[node]
        if c0 >= 0:
            for k in range(3):
                lo[node, k] = min(lo[c0, k], lo[c0 + 1, k])
                hi[node, k] = max(hi[c0, k], hi[c0 + 1, k])
            continue
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        for j in range(span[node, 0], span[node, 1]):
            for corner in range(3):
                x, y, z = faces[j, 0], faces[j, 1], faces[j, 2]
                if corner == 1:
                    x, y, z = x + faces[j, 3], y + faces[j, 4], z + faces[j, 5]
                elif corner == 2:
                    x, y, z = x + faces[j, 6], y + faces[j, 7], z + faces[j, 8]
                for k in range(3):
                    r = rot[k, 0] * x + rot[k, 1] * y + rot[k, 2] * z
                    lo[node, k] = min(lo[node, k], r)
                    hi[node, k] = max(hi[node, k], r)
    # a hair of slack covers the rounding of the rotation (segments are rotated the same way)
    pad = 1e-12 * (1.0 + np.abs(lo).max() + np.abs(hi).max())
    return lo - pad, hi + pad


@numba.njit(**_JIT)
def _segment_node_dist2(x, y, z, dx_, dy_, dz_, length, u, v, z0, nodes, dbox, k):
    """Lower bound of the squared distance from segment p + s d (0 <= s <= length) to any
    face under node k; (u, v, z0) is p in the d-frame, dbox the node boxes in that frame."""
    bx = max(dbox[k, 0] - u, 0.0, u - dbox[k, 3])
    by = max(dbox[k, 1] - v, 0.0, v - dbox[k, 4])
    bz = max(dbox[k, 2] - (z0 + length), 0.0, z0 - dbox[k, 5])
    box = bx * bx + by * by + bz * bz
    # the flat cylinder: apart from its slab by the least |height| along the segment, from
    # its axis by the segment's least lateral distance (both lower bounds)
    nx, ny, nz = nodes[k, 6], nodes[k, 7], nodes[k, 8]
    rx, ry, rz = x - nodes[k, 9], y - nodes[k, 10], z - nodes[k, 11]
    h0 = rx * nx + ry * ny + rz * nz
    dn = dx_ * nx + dy_ * ny + dz_ * nz
    h1 = h0 + length * dn
    hmin = 0.0 if h0 * h1 <= 0.0 else min(abs(h0), abs(h1))
    dh = max(hmin - nodes[k, 12], 0.0)
    lx, ly, lz = rx - h0 * nx, ry - h0 * ny, rz - h0 * nz
    ex, ey, ez = dx_ - dn * nx, dy_ - dn * ny, dz_ - dn * nz
    ee = ex * ex + ey * ey + ez * ez
    t = 0.0
    if ee > 0.0:
        t = min(max(-(lx * ex + ly * ey + lz * ez) / ee, 0.0), length)
    qx, qy, qz = lx + t * ex, ly + t * ey, lz + t * ez
    dr = max(np.sqrt(qx * qx + qy * qy + qz * qz) - nodes[k, 13], 0.0)
    return max(box, dh * dh, dr * dr)


@numba.njit(**_JIT)
def _segment_edge(x, y, z, dx_, dy_, dz_, length, ex0, ey0, ez0, ex, ey, ez):
    """Closest points of segment p + s d (0 <= s <= length) and edge e0 + t e (0 <= t <= 1):
    (squared distance, s, t) (Ericson 5.1.9)."""
    rx, ry, rz = x - ex0, y - ey0, z - ez0
    a = dx_ * dx_ + dy_ * dy_ + dz_ * dz_
    ee = ex * ex + ey * ey + ez * ez
    f = ex * rx + ey * ry + ez * rz
    c = dx_ * rx + dy_ * ry + dz_ * rz
    if ee <= 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), length)
    else:
        b = dx_ * ex + dy_ * ey + dz_ * ez
        denom = a * ee - b * b
        s = min(max((b * f - c * ee) / denom, 0.0), length) if denom > 0.0 else 0.0
        t = (b * s + f) / ee
        if t < 0.0:
            t = 0.0
            s = min(max(-c / a, 0.0), length)
        elif t > 1.0:
            t = 1.0
            s = min(max((b - c) / a, 0.0), length)
    qx = rx + s * dx_ - t * ex
    qy = ry + s * dy_ - t * ey
    qz = rz + s * dz_ - t * ez
    return qx * qx + qy * qy + qz * qz, s, t


@numba.njit(**_JIT)
def _segment_triangle(x, y, z, dx_, dy_, dz_, length, f, j):
    """Closest points of segment p + s d (0 <= s <= length) and face j: (squared distance,
    s, v, w) with the face's point a + v ab + w ac."""
    ax, ay, az = f[j, 0], f[j, 1], f[j, 2]
    bx, by, bz = f[j, 3], f[j, 4], f[j, 5]  # ab
    cx, cy, cz = f[j, 6], f[j, 7], f[j, 8]  # ac
    # crossing (Moller-Trumbore)
    px, py, pz = dy_ * cz - dz_ * cy, dz_ * cx - dx_ * cz, dx_ * cy - dy_ * cx
    det = bx * px + by * py + bz * pz
    if det != 0.0:
        inv = 1.0 / det
        tx, ty, tz = x - ax, y - ay, z - az
        bu = (tx * px + ty * py + tz * pz) * inv
        if 0.0 <= bu <= 1.0:
            qx, qy, qz = ty * bz - tz * by, tz * bx - tx * bz, tx * by - ty * bx
            bv = (dx_ * qx + dy_ * qy + dz_ * qz) * inv
            if bv >= 0.0 and bu + bv <= 1.0:
                s = (cx * qx + cy * qy + cz * qz) * inv
                if 0.0 <= s <= length:
                    return 0.0, s, bu, bv
    # no crossing: the ends to the face, the segment to the edges
    best, bv, bw, _ = _closest_on_triangle(x, y, z, f, j)
    bs = 0.0
    d2, v, w, _ = _closest_on_triangle(x + length * dx_, y + length * dy_, z + length * dz_, f, j)
    if d2 < best:
        best, bs, bv, bw = d2, length, v, w
    d2, s, t = _segment_edge(x, y, z, dx_, dy_, dz_, length, ax, ay, az, bx, by, bz)
    if d2 < best:
        best, bs, bv, bw = d2, s, t, 0.0
    d2, s, t = _segment_edge(x, y, z, dx_, dy_, dz_, length, ax + bx, ay + by, az + bz, cx - bx, cy - by, cz - bz)
    if d2 < best:
        best, bs, bv, bw = d2, s, 1.0 - t, t
    d2, s, t = _segment_edge(x, y, z, dx_, dy_, dz_, length, ax + cx, ay + cy, az + cz, -cx, -cy, -cz)
    if d2 < best:
        best, bs, bv, bw = d2, s, 0.0, 1.0 - t
    return best, bs, bv, bw


@numba.njit(**_JIT)
def _nearest_to_segment(x, y, z, d, length, rot, best, nodes, dbox, first, span, faces, stack, stack_d2):
    """Nearest face closer than sqrt(best) to segment p + s d: (squared distance, face in
    tree order or -1, s, v, w)."""
    dx_, dy_, dz_ = d[0], d[1], d[2]
    u = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z
    v = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z
    z0 = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z
    bface, bs, bv, bw = -1, 0.0, 0.0, 0.0
    top = 1
    stack[0] = 0
    stack_d2[0] = _segment_node_dist2(x, y, z, dx_, dy_, dz_, length, u, v, z0, nodes, dbox, 0)
    while top > 0:
        top -= 1
        if stack_d2[top] >= best:
            continue
        node = stack[top]
        c0 = first[node]
        if c0 < 0:
            for j in range(span[node, 0], span[node, 1]):
                d2, s, fv, fw = _segment_triangle(x, y, z, dx_, dy_, dz_, length, faces, j)
                if d2 < best:
                    best, bface, bs, bv, bw = d2, j, s, fv, fw
            continue
        c1 = c0 + 1
        e0 = _segment_node_dist2(x, y, z, dx_, dy_, dz_, length, u, v, z0, nodes, dbox, c0)
        e1 = _segment_node_dist2(x, y, z, dx_, dy_, dz_, length, u, v, z0, nodes, dbox, c1)
        if e0 > e1:
            c0, c1, e0, e1 = c1, c0, e1, e0
        if e1 < best:
            stack[top], stack_d2[top] = c1, e1
            top += 1
        if e0 < best:
            stack[top], stack_d2[top] = c0, e0
            top += 1
    return best, bface, bs, bv, bw


@numba.njit(**_JIT)
def _segments_range(lo, hi, tid, starts, lengths, d, rot, bound2, least, floor2, running, nodes, dbox, first, span,
                    faces, out_d2, out_face, out_s, out_v, out_w):
    """Nearest face of segments lo..hi-1, starts[i] + s d, 0 <= s <= lengths[i]; bounds as for points."""
    stack = np.empty(_STACK, dtype=np.int64)
    stack_d2 = np.empty(_STACK)
    for i in range(lo, hi):
        bound = max(min(bound2[i], running[tid]), floor2) if least else bound2[i]
        d2, j, s, v, w = _nearest_to_segment(starts[i, 0], starts[i, 1], starts[i, 2], d, lengths[i], rot,
                                             bound, nodes, dbox, first, span, faces, stack, stack_d2)
        if j < 0:
            d2 = np.inf
        elif d2 < running[tid]:
            running[tid] = d2
        out_d2[i], out_face[i], out_s[i], out_v[i], out_w[i] = d2, j, s, v, w


@numba.njit(parallel=True, **_JIT)
def _segments_parallel(starts, *args):
    """_segments_range over fixed chunks, on all threads."""
    n = len(starts)
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _segments_range(c * _CHUNK, min(n, (c + 1) * _CHUNK), numba.get_thread_id(), starts, *args)


@numba.njit(**_JIT)
def _quadratic_interval(a, b, c):
    """{s : a s^2 + 2 b s + c <= 0} for a >= 0 as (lo, hi), empty if lo > hi; roots in the
    forms that do not cancel."""
    if a <= 0.0:
        if b == 0.0:
            return (-np.inf, np.inf) if c <= 0.0 else (np.inf, -np.inf)
        root = -c / (2.0 * b)
        return (-np.inf, root) if b > 0.0 else (root, np.inf)
    disc = b * b - a * c
    if disc < 0.0:
        return np.inf, -np.inf
    sq = np.sqrt(disc)
    if b < 0.0:
        return c / (sq - b), (sq - b) / a
    lo = (-b - sq) / a
    return lo, (c / (-b - sq) if lo != 0.0 else 0.0)


@numba.njit(**_JIT)
def _linear_interval(g0, g1, lo, hi):
    """(lo, hi) narrowed to {s : g0 + s g1 >= 0}."""
    if g1 > 0.0:
        return max(lo, -g0 / g1), hi
    if g1 < 0.0:
        return lo, min(hi, -g0 / g1)
    return (lo, hi) if g0 >= 0.0 else (np.inf, -np.inf)


@numba.njit(**_JIT)
def _entry_sphere(wx, wy, wz, dx_, dy_, dz_, r):
    """Interval of s with |w + s d| <= r (w = p - the sphere's centre)."""
    return _quadratic_interval(dx_ * dx_ + dy_ * dy_ + dz_ * dz_, wx * dx_ + wy * dy_ + wz * dz_,
                               wx * wx + wy * wy + wz * wz - r * r)


@numba.njit(**_JIT)
def _entry_cylinder(wx, wy, wz, dx_, dy_, dz_, ex, ey, ez, r):
    """Interval of s where p + s d is within r of the edge e0 + t e (0 <= t <= 1) with its
    closest point inside the edge (w = p - e0)."""
    ee = ex * ex + ey * ey + ez * ez
    if ee <= 0.0:
        return np.inf, -np.inf
    wa = (wx * ex + wy * ey + wz * ez) / ee  # axial coordinates in units of the edge
    da = (dx_ * ex + dy_ * ey + dz_ * ez) / ee
    px, py, pz = wx - wa * ex, wy - wa * ey, wz - wa * ez
    qx, qy, qz = dx_ - da * ex, dy_ - da * ey, dz_ - da * ez
    lo, hi = _quadratic_interval(qx * qx + qy * qy + qz * qz, px * qx + py * qy + pz * qz,
                                 px * px + py * py + pz * pz - r * r)
    lo, hi = _linear_interval(wa, da, lo, hi)
    return _linear_interval(1.0 - wa, -da, lo, hi)


@numba.njit(**_JIT)
def _entry_triangle(x, y, z, dx_, dy_, dz_, length, r, f, j):
    """Least s in [0, length] at which p + s d is within r of face j (inf if none): the
    entries into its prism of height 2r, its edge cylinders and its corner spheres."""
    ax, ay, az = f[j, 0], f[j, 1], f[j, 2]
    bx, by, bz = ax + f[j, 3], ay + f[j, 4], az + f[j, 5]
    cx, cy, cz = ax + f[j, 6], ay + f[j, 7], az + f[j, 8]
    best = np.inf
    for k in range(3):  # corners, and the edges that start there
        if k == 0:
            vx, vy, vz, ux, uy, uz = ax, ay, az, bx, by, bz
        elif k == 1:
            vx, vy, vz, ux, uy, uz = bx, by, bz, cx, cy, cz
        else:
            vx, vy, vz, ux, uy, uz = cx, cy, cz, ax, ay, az
        wx, wy, wz = x - vx, y - vy, z - vz
        lo, hi = _entry_sphere(wx, wy, wz, dx_, dy_, dz_, r)
        lo, hi = max(lo, 0.0), min(hi, length)
        if lo <= hi:
            best = min(best, lo)
        lo, hi = _entry_cylinder(wx, wy, wz, dx_, dy_, dz_, ux - vx, uy - vy, uz - vz, r)
        lo, hi = max(lo, 0.0), min(hi, length)
        if lo <= hi:
            best = min(best, lo)
    nx = f[j, 4] * f[j, 8] - f[j, 5] * f[j, 7]
    ny = f[j, 5] * f[j, 6] - f[j, 3] * f[j, 8]
    nz = f[j, 3] * f[j, 7] - f[j, 4] * f[j, 6]
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nn > 0.0:
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        h0 = (x - ax) * nx + (y - ay) * ny + (z - az) * nz
        hd = dx_ * nx + dy_ * ny + dz_ * nz
        lo, hi = _linear_interval(r - h0, -hd, 0.0, length)
        lo, hi = _linear_interval(r + h0, hd, lo, hi)
        # inside the face's outline: on the inner side of each edge (normal n x edge)
        for k in range(3):
            if k == 0:
                vx, vy, vz, ux, uy, uz = ax, ay, az, bx, by, bz
            elif k == 1:
                vx, vy, vz, ux, uy, uz = bx, by, bz, cx, cy, cz
            else:
                vx, vy, vz, ux, uy, uz = cx, cy, cz, ax, ay, az
            ex, ey, ez = ux - vx, uy - vy, uz - vz
            mx, my, mz = ny * ez - nz * ey, nz * ex - nx * ez, nx * ey - ny * ex
            lo, hi = _linear_interval((x - vx) * mx + (y - vy) * my + (z - vz) * mz,
                                      dx_ * mx + dy_ * my + dz_ * mz, lo, hi)
        if lo <= hi:
            best = min(best, lo)
    return best


@numba.njit(**_JIT)
def _entry_node(u, v, z0, length, r, dbox, k):
    """Lower bound of the entry of the upward ray (u, v, z0 + s), 0 <= s <= length, in the
    d-frame into r around node k's faces (inf if it stays away)."""
    bx = max(dbox[k, 0] - u, 0.0, u - dbox[k, 3])
    by = max(dbox[k, 1] - v, 0.0, v - dbox[k, 4])
    if bx * bx + by * by > r * r or z0 > dbox[k, 5] + r:
        return np.inf
    entry = max(dbox[k, 2] - r - z0, 0.0)
    return entry if entry <= length else np.inf


@numba.njit(**_JIT)
def _first_within(x, y, z, d, length, r, rot, dbox, first, span, faces, stack, stack_s):
    """Least s in [0, length] at which p + s d comes within r of the mesh: (s or inf, face
    in tree order or -1)."""
    u = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z
    v = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z
    z0 = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z
    best, bface = np.inf, -1
    top = 1
    stack[0] = 0
    stack_s[0] = _entry_node(u, v, z0, length, r, dbox, 0)
    while top > 0:
        top -= 1
        if stack_s[top] >= best:
            continue
        node = stack[top]
        c0 = first[node]
        if c0 < 0:
            for j in range(span[node, 0], span[node, 1]):
                s = _entry_triangle(x, y, z, d[0], d[1], d[2], length, r, faces, j)
                if s < best:
                    best, bface = s, j
            continue
        c1 = c0 + 1
        e0 = _entry_node(u, v, z0, length, r, dbox, c0)
        e1 = _entry_node(u, v, z0, length, r, dbox, c1)
        if e0 > e1:
            c0, c1, e0, e1 = c1, c0, e1, e0
        if e1 < best:
            stack[top], stack_s[top] = c1, e1
            top += 1
        if e0 < best:
            stack[top], stack_s[top] = c0, e0
            top += 1
    return best, bface


@numba.njit(**_JIT)
def _entries_range(lo, hi, tid, starts, lengths, d, r, rot, dbox, first, span, faces, out_s, out_face):
    """First entry of segments lo..hi-1, starts[i] + s d, 0 <= s <= lengths[i], within r of the mesh."""
    stack = np.empty(_STACK, dtype=np.int64)
    stack_s = np.empty(_STACK)
    for i in range(lo, hi):
        out_s[i], out_face[i] = _first_within(starts[i, 0], starts[i, 1], starts[i, 2], d, lengths[i], r, rot,
                                              dbox, first, span, faces, stack, stack_s)


@numba.njit(parallel=True, **_JIT)
def _entries_parallel(starts, *args):
    """_entries_range over fixed chunks, on all threads."""
    n = len(starts)
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _entries_range(c * _CHUNK, min(n, (c + 1) * _CHUNK), numba.get_thread_id(), starts, *args)


def _cell_order(p: np.ndarray, cell_mm: float = 2.0) -> np.ndarray:
    """Order of the points cell by cell: neighbours reuse the tree nodes in cache, which
    halves the time of a million scattered queries (a few are taken as they come)."""
    if len(p) <= _SERIAL_MAX:
        return np.arange(len(p))
    cell = np.floor((p - p.min(axis=0)) / cell_mm).astype(np.int64)
    dims = cell.max(axis=0) + 1
    return np.argsort((cell[:, 2] * dims[1] + cell[:, 1]) * dims[0] + cell[:, 0], kind="stable")


def _squared_bounds(upper_bound: float | np.ndarray, n: int) -> np.ndarray:
    if np.ndim(upper_bound) == 0:
        if not upper_bound >= 0.0:
            raise ValueError("upper bounds must be >= 0")
        return np.full(n, float(upper_bound) ** 2)
    bound = np.broadcast_to(np.asarray(upper_bound, dtype=np.float64), (n,))
    if np.any(~(bound >= 0.0)):
        raise ValueError("upper bounds must be >= 0")
    return bound**2


def _run(serial, parallel, items: np.ndarray, *args) -> None:
    """One kernel over all items: on the calling thread for a few (waking the pool costs
    ~0.1 ms), else over fixed chunks on all threads (the same answers)."""
    if len(items) <= _SERIAL_MAX:
        serial(0, len(items), 0, items, *args)
    else:
        parallel(items, *args)


def _per_thread() -> np.ndarray:
    """The least distance found by each thread of a query (numba.get_num_threads() in a
    compiled function would keep it from being cached)."""
    return np.full(numba.get_num_threads(), np.inf)


def across_frame(d: np.ndarray) -> np.ndarray:
    """Rotation whose rows are two unit vectors across the unit vector d, and d itself."""
    u = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(d, u), d])


# a `least` query over more points than this first answers every _SEED_STRIDE-th of them: their
# least distance bounds the search of all (exact: the least of all is no larger), so the
# threads start from a bound near the answer instead of from inf (measured on the 200k sample's
# demolding moves: the segment queries 1.3-1.75x faster, the same least distances)
_SEED_STRIDE = 16
_SEED_MIN = 16 * _SERIAL_MAX


def _seeded_bound(upper_bound: float | np.ndarray, n: int, exact_below: float, least_of_some) -> float | np.ndarray:
    """upper_bound lowered to just above the least distance of every _SEED_STRIDE-th query
    (`least_of_some(stride_bound)`: that least, inf if none within its bounds), never below
    exact_below; as given for a small one (the caller's `least` query)."""
    if n <= _SEED_MIN:
        return upper_bound
    some = np.broadcast_to(np.asarray(upper_bound, dtype=np.float64), (n,))[::_SEED_STRIDE]
    seed = float(least_of_some(some))
    if not np.isfinite(seed):
        return upper_bound
    # faces at the bound are not looked at, and the traversal's squared distance may differ from
    # the reported one in the last bits: a bound a little above keeps the query that attains it
    return np.minimum(upper_bound, max(seed * (1.0 + 1e-9) + 1e-12, float(exact_below)))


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
        ab = tri[:, 1] - tri[:, 0]
        ac = tri[:, 2] - tri[:, 0]
        gram = np.stack([np.einsum("ij,ij->i", ab, ab), np.einsum("ij,ij->i", ac, ac),
                         np.einsum("ij,ij->i", ab, ac)], axis=1)
        node_lo, node_hi, self._first, self._span, self._order = _build_bvh(
            np.ascontiguousarray(tri.min(axis=1)), np.ascontiguousarray(tri.max(axis=1)),
            np.ascontiguousarray(tri.mean(axis=1)), _LEAF_FACES)
        self._nodes = _pack_nodes(np.ascontiguousarray(tri), np.cross(ab, ac), node_lo, node_hi, self._span,
                                  self._order)
        # faces in tree order, one row each: a leaf's faces are one contiguous block
        self._faces = np.ascontiguousarray(np.hstack([tri[:, 0], ab, ac, gram])[self._order])
        self._dbox: tuple[tuple[float, ...], np.ndarray, np.ndarray] | None = None  # (direction, rot, boxes)
        self._pseudo: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _on_face(self, j: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Points a + v ab + w ac of faces j (tree order), in the shifted frame."""
        f = self._faces[j]
        return f[:, 0:3] + v[:, None] * f[:, 3:6] + w[:, None] * f[:, 6:9]

    def query(self, points: np.ndarray, upper_bound: float | np.ndarray = np.inf, least: bool = False,
              exact_below: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point (n,3), face index (n,), feature code (n,)) for points
        (n,3). upper_bound: one for all or one per point; a point with no face closer than
        its bound gets distance inf, closest point nan, face -1. With `least` only the least
        distance and those below exact_below are sure to be exact (module docstring)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self._shift
        n = len(p)
        if least:
            upper_bound = _seeded_bound(upper_bound, n, exact_below, lambda some: self.query(
                p[::_SEED_STRIDE] + self._shift, some, True, exact_below)[0].min())
        order = _cell_order(p)
        d2, face, v, w = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n), np.empty(n)
        code = np.empty(n, dtype=np.int8)
        _run(_points_range, _points_parallel, np.ascontiguousarray(p[order]), _squared_bounds(upper_bound, n)[order],
             bool(least), float(exact_below) ** 2, _per_thread(), self._nodes, self._first, self._span, self._faces,
             d2, face, v, w, code)
        back = np.empty(n, dtype=np.int64)
        back[order] = np.arange(n)
        face, v, w, code = face[back], v[back], w[back], code[back]
        found = face >= 0
        q = np.full((n, 3), np.nan)
        q[found] = self._on_face(face[found], v[found], w[found])
        dist = np.full(n, np.inf)
        dist[found] = np.linalg.norm(p[found] - q[found], axis=1)
        return dist, q + self._shift, np.where(found, self._order[np.maximum(face, 0)], -1), code

    def closest_points(self, points: np.ndarray, upper_bound: float | np.ndarray = np.inf
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance (n,), closest point on the mesh (n,3), face index (n,))."""
        dist, closest, face, _ = self.query(points, upper_bound)
        return dist, closest, face

    def _segments(self, starts: np.ndarray, direction: np.ndarray, lengths: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(unit d, starts in the shifted frame, lengths, d-frame rotation and node boxes,
        cell order of the starts) for a segment query."""
        d = np.asarray(direction, dtype=np.float64).reshape(3)
        d = d / np.linalg.norm(d)
        p = np.asarray(starts, dtype=np.float64).reshape(-1, 3) - self._shift
        lengths = np.broadcast_to(np.asarray(lengths, dtype=np.float64), (len(p),))
        if np.any(~(lengths >= 0.0)):
            raise ValueError("segment lengths must be >= 0")
        key = tuple(d)
        if self._dbox is None or self._dbox[0] != key:
            rot = across_frame(d)
            self._dbox = (key, rot, np.hstack(_refit_boxes(rot, self._faces, self._first, self._span)))
        _, rot, dbox = self._dbox
        return d, p, lengths, rot, dbox, _cell_order(p)

    def segment_query(self, starts: np.ndarray, direction: np.ndarray, lengths: np.ndarray,
                      upper_bound: float | np.ndarray = np.inf, least: bool = False, exact_below: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Least distance from each segment starts[i] + s d, 0 <= s <= lengths[i] (d the unit
        `direction`) to the mesh: (distance (n,), s where it occurs (n,), closest mesh point
        (n,3), face index (n,)). upper_bound, least and exact_below as for `query`."""
        d, p, lengths, rot, dbox, order = self._segments(starts, direction, lengths)
        n = len(p)
        if least:
            upper_bound = _seeded_bound(upper_bound, n, exact_below, lambda some: self.segment_query(
                p[::_SEED_STRIDE] + self._shift, d, lengths[::_SEED_STRIDE], some, True, exact_below)[0].min())
        d2, face, s, v, w = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n), np.empty(n), np.empty(n)
        _run(_segments_range, _segments_parallel, np.ascontiguousarray(p[order]), np.ascontiguousarray(lengths[order]),
             d, rot, _squared_bounds(upper_bound, n)[order], bool(least), float(exact_below) ** 2, _per_thread(),
             self._nodes, dbox, self._first, self._span, self._faces, d2, face, s, v, w)
        back = np.empty(n, dtype=np.int64)
        back[order] = np.arange(n)
        face, s, v, w = face[back], s[back], v[back], w[back]
        found = face >= 0
        q = np.full((n, 3), np.nan)
        q[found] = self._on_face(face[found], v[found], w[found])
        dist = np.full(n, np.inf)
        dist[found] = np.linalg.norm(p[found] + s[found, None] * d - q[found], axis=1)
        return dist, np.where(found, s, 0.0), q + self._shift, np.where(found, self._order[np.maximum(face, 0)], -1)

    def first_within(self, starts: np.ndarray, direction: np.ndarray, lengths: np.ndarray, radius: float
                     ) -> tuple[np.ndarray, np.ndarray]:
        """For each segment starts[i] + s d, 0 <= s <= lengths[i]: the least s at which it
        comes within `radius` of the mesh (inf if it never does), and that face (-1)."""
        if not radius > 0.0:
            raise ValueError("radius must be > 0")
        d, p, lengths, rot, dbox, order = self._segments(starts, direction, lengths)
        n = len(p)
        s, face = np.empty(n), np.empty(n, dtype=np.int64)
        _run(_entries_range, _entries_parallel, np.ascontiguousarray(p[order]), np.ascontiguousarray(lengths[order]),
             d, float(radius), rot, dbox, self._first, self._span, self._faces, s, face)
        back = np.empty(n, dtype=np.int64)
        back[order] = np.arange(n)
        s, face = s[back], face[back]
        return s, np.where(face >= 0, self._order[np.maximum(face, 0)], -1)

    def first_hits(self, starts: np.ndarray, directions: np.ndarray, t_max: float = np.inf, t_min: float = 0.0,
                   skip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For each ray starts[i] + t directions[i] (unit, one each), t_min < t < t_max: the
        least t at which it crosses a face (inf if none) and that face (-1); `skip[i]`: a face
        ray i ignores (the one it starts on), -1 for none. See `ray_kernels`."""
        p = np.ascontiguousarray(np.asarray(starts, dtype=np.float64).reshape(-1, 3) - self._shift)
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        d = np.ascontiguousarray(d / np.linalg.norm(d, axis=1, keepdims=True))
        n = len(p)
        tree_of = np.empty(len(self._order), dtype=np.int64)
        tree_of[self._order] = np.arange(len(self._order))
        skip = np.full(n, -1, dtype=np.int64) if skip is None else np.asarray(skip, dtype=np.int64).reshape(n)
        skip = np.where(skip >= 0, tree_of[np.maximum(skip, 0)], -1)
        t, face = np.empty(n), np.empty(n, dtype=np.int64)
        kernel = ray_kernels.rays_range if n <= _SERIAL_MAX else None
        args = (p, d, float(t_min), float(t_max), skip, self._nodes, self._first, self._span, self._faces, t, face)
        if kernel is not None:
            kernel(0, n, *args)
        else:
            ray_kernels.rays_parallel(*args)
        return t, np.where(face >= 0, self._order[np.maximum(face, 0)], -1)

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
        side = np.einsum("ij,ij->i", p - closest, self.feature_normals(face, code))
        return np.where(side < 0, -dist, dist), closest, face

    def feature_normals(self, face: np.ndarray, code: np.ndarray) -> np.ndarray:
        """The mesh's pseudonormal (n,3; not unit) at the closest features `query` found
        (face index, feature code; face >= 0): the face's normal inside it, the sum of both
        faces' at an edge, the angle-weighted one at a vertex. Unlike the face index, it does
        not depend on which of the faces meeting at an edge or vertex the search returned (a
        tie that rounding breaks one way or the other)."""
        fn, en, vn = self._pseudonormals()
        normal = fn[face]
        for feature, edge in ((EDGE_AB, 0), (EDGE_BC, 1), (EDGE_CA, 2)):
            sel = code == feature
            normal[sel] = en[face[sel], edge]
        for feature, corner in ((VERTEX_A, 0), (VERTEX_B, 1), (VERTEX_C, 2)):
            sel = code == feature
            normal[sel] = vn[self.mesh.faces[face[sel], corner]]
        return normal

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (n,): positive outside, negative inside a closed outward mesh."""
        return self.signed_query(points)[0]


def closest_points(mesh: TriMesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance (n,), closest point (n,3), face index (n,)) from points to the mesh, exact."""
    return MeshDistance(mesh).closest_points(points)


def signed_distance(mesh: TriMesh, points: np.ndarray) -> np.ndarray:
    """Signed distance, positive outside, negative inside; mesh closed and outward."""
    return MeshDistance(mesh).signed_distance(points)


def compile_kernels() -> float:
    """Compile (or load from numba's cache) every kernel on a small closed mesh, on the serial
    and the parallel path, so the first real query does not pay ~20 s of compilation; set-up
    calls it. Returns the seconds it took."""
    import time

    start = time.perf_counter()
    octahedron = TriMesh(np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float),
                         np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5],
                                   [0, 3, 5]]))
    md = MeshDistance(octahedron)
    for n in (1, 4 * _SERIAL_MAX):  # both sides of _run's serial/parallel switch
        points = np.random.default_rng(0).uniform(-2.0, 2.0, (n, 3))
        md.signed_query(points)
        md.query(points, upper_bound=1.0, least=True, exact_below=0.1)
        md.segment_query(points, (0.0, 0.0, 1.0), 1.0)
        md.segment_query(points, (0.0, 1.0, 0.0), 1.0, upper_bound=0.5, least=True, exact_below=0.1)
        md.first_within(points, (1.0, 0.0, 0.0), 1.0, 0.2)
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"distance: kernels ready in {compile_kernels():.1f} s")
