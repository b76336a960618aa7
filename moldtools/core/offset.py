"""True outer offset of a closed surface: narrow-band signed distance + marching cubes.

The offset by D of a closed lumen is the level set {x : sd(x) = D} of its exact signed
distance. We sample f = sd - D on a regular grid of spacing `voxel_mm`, but evaluate the
exact distance only in a narrow band around the level set: blocks of the grid are tested
coarse to fine at their centres, and since sd is 1-Lipschitz a block whose centre has
|f| > (half-diagonal + band) holds no band node and gets the sign of its centre as a
constant. Marching cubes (scikit-image, Lewiner) then extracts f = 0, and every vertex is
moved along the exact distance gradient (away from its closest lumen point) to distance
exactly D, so only the facets' chords deviate from the true offset.

Points deep inside a wide lumen have sd << -D and so f < 0: they are inside the offset,
which is why the sign (not the unsigned distance) decides and no inner void can appear.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.distance import MeshDistance
from moldtools.core.errors import GeometryError
from moldtools.core.mesh import TriMesh

DEFAULT_VOXEL_MM = 0.25
# coarse-to-fine block edges (in grid nodes); the last level evaluates single nodes
_LEVELS = (64, 16, 4, 1)
# band half-width in voxels: a sign change between neighbours needs |f| <= 1 voxel at both
# ends (sd is 1-Lipschitz), so every node outside 1.5 voxels may hold a constant
_BAND_VOXELS = 1.5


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


def offset_surface(mesh: TriMesh, distance_mm: float, voxel_mm: float | None = None) -> TriMesh:
    """Outer offset of a closed, outward mesh by `distance_mm` (> 0), as a closed mesh.

    Vertices lie at distance_mm from `mesh` to rounding; facet interiors within the chord
    error of the grid (see the module docstring; 0.25 mm voxels keep it below 0.05 mm).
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
    verts = verts.astype(np.float64) + origin
    # exact projection: step along (v - closest) to distance D, keeping the closest point
    sd, closest, _ = dist.signed_query(verts)
    direction = verts - closest
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    ok = (sd > 0) & (length[:, 0] > 1e-9)
    verts[ok] = closest[ok] + direction[ok] / length[ok] * distance_mm
    out = TriMesh(verts, faces.astype(np.int64))
    if out.volume() < 0:
        out = TriMesh(out.vertices, out.faces[:, ::-1].copy())
    if not out.is_watertight():
        raise GeometryError(f"offset by {distance_mm} mm is not watertight (voxel {h} mm)")
    return out
