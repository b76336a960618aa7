"""Compiled ray casting over the BVH of `moldtools.core.geometry.distance.MeshDistance`.

Each ray has a direction of its own (the segment queries there share one direction per call,
which is what their refitted boxes need). The nodes' axis-aligned boxes are tested with the
slab method, nearest child first, pruning every node whose entry lies beyond the nearest hit
so far; a face is hit by the Moller-Trumbore test (J. Graphics Tools 2(1), 1997) on the packed
face rows (a, ab, ac) of MeshDistance, so the answer is the exact first crossing.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

_JIT = dict(cache=True, nogil=True)
_STACK = 256  # as MeshDistance's traversal stack: a median-split tree is far shallower
_CHUNK = 64


@numba.njit(**_JIT)
def _box_entry(ox, oy, oz, ix, iy, iz, nodes, k, t_max):
    """Entry t of the ray o + t d into node k's box (inv d given), or inf if it misses it before t_max."""
    t0, t1 = 0.0, t_max
    for lo, hi, o, inv in ((nodes[k, 0], nodes[k, 3], ox, ix), (nodes[k, 1], nodes[k, 4], oy, iy),
                           (nodes[k, 2], nodes[k, 5], oz, iz)):
        a = (lo - o) * inv
        b = (hi - o) * inv
        if a > b:
            a, b = b, a
        # a ray along the slab's plane gives nan (0 * inf): it is inside or outside for all t
        if not np.isnan(a):
            t0 = max(t0, a)
        elif not lo <= o <= hi:
            return np.inf
        if not np.isnan(b):
            t1 = min(t1, b)
        if t0 > t1:
            return np.inf
    return t0


@numba.njit(**_JIT)
def _face_hit(ox, oy, oz, dx, dy, dz, faces, j):
    """t at which the ray crosses face j (packed row: a, ab, ac), or inf."""
    ax, ay, az = faces[j, 0], faces[j, 1], faces[j, 2]
    e1x, e1y, e1z = faces[j, 3], faces[j, 4], faces[j, 5]
    e2x, e2y, e2z = faces[j, 6], faces[j, 7], faces[j, 8]
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    if abs(det) < 1e-300:
        return np.inf
    inv = 1.0 / det
    tx, ty, tz = ox - ax, oy - ay, oz - az
    u = (tx * px + ty * py + tz * pz) * inv
    if u < 0.0 or u > 1.0:
        return np.inf
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return np.inf
    return (e2x * qx + e2y * qy + e2z * qz) * inv


@numba.njit(**_JIT)
def _first_hit(ox, oy, oz, dx, dy, dz, t_min, t_max, nodes, first, span, faces, stack, skip):
    """(t, face in tree order) of the first crossing with t_min < t < t_max, not of face `skip`."""
    ix = 1.0 / dx if dx != 0.0 else np.inf
    iy = 1.0 / dy if dy != 0.0 else np.inf
    iz = 1.0 / dz if dz != 0.0 else np.inf
    best, bface = t_max, -1
    if _box_entry(ox, oy, oz, ix, iy, iz, nodes, 0, best) == np.inf:
        return np.inf, -1
    top = 1
    stack[0] = 0
    while top > 0:
        top -= 1
        node = stack[top]
        if _box_entry(ox, oy, oz, ix, iy, iz, nodes, node, best) >= best:
            continue
        c0 = first[node]
        if c0 < 0:
            for j in range(span[node, 0], span[node, 1]):
                if j == skip:
                    continue
                t = _face_hit(ox, oy, oz, dx, dy, dz, faces, j)
                if t_min < t < best:
                    best, bface = t, j
            continue
        c1 = c0 + 1
        e0 = _box_entry(ox, oy, oz, ix, iy, iz, nodes, c0, best)
        e1 = _box_entry(ox, oy, oz, ix, iy, iz, nodes, c1, best)
        if e0 > e1:  # the far child first, so the near one is popped next
            c0, c1, e0, e1 = c1, c0, e1, e0
        if e1 < best:
            stack[top] = c1
            top += 1
        if e0 < best:
            stack[top] = c0
            top += 1
    return (best, bface) if bface >= 0 else (np.inf, -1)


@numba.njit(**_JIT)
def rays_range(lo, hi, starts, dirs, t_min, t_max, skip, nodes, first, span, faces, out_t, out_face):
    """First hits of rays lo..hi-1 (starts in MeshDistance's shifted frame, unit dirs)."""
    stack = np.empty(_STACK, dtype=np.int64)
    for i in range(lo, hi):
        out_t[i], out_face[i] = _first_hit(starts[i, 0], starts[i, 1], starts[i, 2], dirs[i, 0], dirs[i, 1],
                                           dirs[i, 2], t_min, t_max, nodes, first, span, faces, stack, skip[i])


@numba.njit(parallel=True, **_JIT)
def rays_parallel(starts, *args):
    """rays_range over fixed chunks, on all threads."""
    n = len(starts)
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        rays_range(c * _CHUNK, min(n, (c + 1) * _CHUNK), starts, *args)
