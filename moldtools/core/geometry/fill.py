"""Trapped air when a cast is filled from below: a voxel grid, a bottleneck flood, the pockets.

Silicone poured into a mold settles and rises from the bottom of the cast space; air leaves
through the openings (the pour opening, the vents). As the level rises, a region of air is
cut off once every path from it to an opening dips below the level: from then on it is
trapped. For a voxel v at height z(v), the level at which its air is sealed is

    seal(v) = max over paths v -> opening of (min height along the path),

a max-min ("bottleneck") distance. Its air is trapped iff seal(v) < z(v): the liquid cut it
off before reaching it. Every voxel of one trapped pocket has the same seal level (two
trapped neighbours with different seals contradict each other), so the pockets are the
connected components of the trapped voxels.

The cast space is voxelised in a frame whose third axis is `up` (so heights are layer
indices): rays along `up` through every column centre, inside between the crossings of each
column sorted by height (parity, the solid is closed). `seal` is found by a priority flood
from the openings (Dijkstra for the max-min path), with one bucket per layer: each voxel is
final when first reached, so the flood is O(voxels); it is compiled with numba. Air moves
between face neighbours only (6-connected), the stricter reading: air that only touches
along an edge of two voxels counts as sealed.

Resolution: a voxel's centre is inside or not, so a ceiling that waves by less than a voxel
can make a one-layer "pocket" under it. Pockets are counted only if they are taller than
one voxel (`_MIN_LAYERS`); the rest is reported as `unresolved_mm3`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import ndimage

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.distance import across_frame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.params import check_numbers

# pad the grid by this many outside voxels: no inside voxel lies on the border, so the
# flood needs no bounds checks
_PAD = 2
# a pocket must span at least this many layers (its top above its seal level) to count:
# one layer of air is within the voxelisation's own rounding of a near-level ceiling
_MIN_LAYERS = 2
# the grid origin is shifted by this fraction of a voxel (irrational, fixed: results do not
# depend on the run) so that column rays almost never pass exactly through an edge or a
# corner of the mesh; a column with an odd number of crossings is retried with another shift
_JITTER = (math.sqrt(2.0) - 1.0) * 0.1
_RETRIES = 3
# triangles handled per vectorised batch of the voxeliser (bounds its memory)
_BATCH = 400_000


@dataclass(frozen=True)
class FillParams:
    """voxel_mm: the fill grid's voxel; None: a quarter of the wall, so that the 2 mm wall of
    the cast has four voxel centres across (at two or fewer, an oblique wall's voxels may
    touch only along edges and the 6-connected flood would see it cut). max_voxels: the grid
    is coarsened (with a warning) beyond this many voxels, which bounds memory and time
    whatever the lumen's triangle count: measured 14.6 bytes a voxel at the peak and 3.5 s for
    a 25M-voxel grid (a 150 x 100 x 200 mm box at 0.5 mm, larger than an adult airway's
    cast), so 30M voxels stay under ~450 MB."""

    voxel_mm: float | None = None
    max_voxels: int = 30_000_000

    def validate(self) -> None:
        check_numbers(self, "fill", positive=("voxel_mm",))
        if not (isinstance(self.max_voxels, int) and 1000 <= self.max_voxels < 2**31):
            raise InputError(f"fill parameter max_voxels = {self.max_voxels!r} must be a whole number from 1000 "
                             "to 2^31 - 1", fix="give max_voxels as e.g. 30000000 (its default)")

    def voxel_for(self, wall_mm: float) -> float:
        return float(self.voxel_mm) if self.voxel_mm is not None else wall_mm / 4.0


@dataclass
class VoxelGrid:
    """A solid voxelised in a frame whose rows `rotation` are the grid axes in world
    coordinates, the third one up. Voxel (i, j, k) has its centre at
    `origin + ((i, j, k) + 0.5) * voxel_mm` in that frame (`centres`); k is the layer."""

    rotation: np.ndarray  # (3, 3): rows u, v, up
    origin: np.ndarray  # (3,) corner of voxel (0, 0, 0), in the grid frame
    voxel_mm: float
    inside: np.ndarray  # (nx, ny, nz) bool
    warnings: list[str] = field(default_factory=list)

    @property
    def up(self) -> np.ndarray:
        return self.rotation[2].copy()

    @property
    def voxel_mm3(self) -> float:
        return self.voxel_mm ** 3

    def centres(self, index: np.ndarray) -> np.ndarray:
        """World centres of voxels (n, 3) integer indices."""
        local = self.origin + (np.asarray(index, dtype=np.float64) + 0.5) * self.voxel_mm
        return local @ self.rotation

    def heights(self) -> np.ndarray:
        """Height along up (world, mm) of each layer's centres, (nz,)."""
        k = np.arange(self.inside.shape[2])
        return self.origin[2] + (k + 0.5) * self.voxel_mm

    def above(self, height_mm: float) -> np.ndarray:
        """Inside voxels whose centre lies within one voxel below `height_mm` (along up) or
        higher: the voxels at a top face at that height (an opening)."""
        mask = np.zeros_like(self.inside)
        mask[:, :, self.heights() > height_mm - self.voxel_mm] = True
        return mask & self.inside

    def near_segments(self, starts: np.ndarray, ends: np.ndarray, radius_mm: float) -> np.ndarray:
        """Inside voxels whose centre lies within `radius_mm` of one of the segments
        starts[i] -> ends[i] (world): the voxels a vent of that radius opens to the air."""
        mask = np.zeros_like(self.inside)
        h = self.voxel_mm
        for a, b in zip(np.atleast_2d(starts), np.atleast_2d(ends)):
            la, lb = a @ self.rotation.T, b @ self.rotation.T
            lo = np.floor((np.minimum(la, lb) - radius_mm - self.origin) / h).astype(int)
            hi = np.ceil((np.maximum(la, lb) + radius_mm - self.origin) / h).astype(int)
            lo, hi = np.maximum(lo, 0), np.minimum(hi, self.inside.shape)
            if np.any(hi <= lo):
                continue
            ii, jj, kk = np.meshgrid(*(np.arange(l, u) for l, u in zip(lo, hi)), indexing="ij")
            p = self.origin + (np.stack([ii, jj, kk], axis=-1) + 0.5) * h
            d = lb - la
            t = np.clip(((p - la) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
            near = np.linalg.norm(p - (la + t[..., None] * d), axis=-1) <= radius_mm
            mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= near
        return mask & self.inside

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each world point (n, 3) lies in an inside voxel (False outside the grid)."""
        idx = np.floor((np.asarray(points, dtype=np.float64) @ self.rotation.T - self.origin) / self.voxel_mm)
        idx = idx.astype(np.int64)
        ok = np.all((idx >= 0) & (idx < self.inside.shape), axis=1)
        out = np.zeros(len(idx), dtype=bool)
        out[ok] = self.inside[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
        return out


def voxelize(mesh: TriMesh, up: np.ndarray, voxel_mm: float, max_voxels: int = FillParams.max_voxels) -> VoxelGrid:
    """Voxel grid of a closed, outward mesh, its third axis along the unit vector `up`.
    A grid of more than `max_voxels` is made coarser, with a warning."""
    up = np.asarray(up, dtype=np.float64).reshape(3)
    if not (np.isfinite(up).all() and np.linalg.norm(up) > 0):
        raise GeometryError(f"fill: the up direction {up} is not a direction")
    rotation = across_frame(up / np.linalg.norm(up))
    tri = (mesh.vertices @ rotation.T)[mesh.faces]
    lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
    h = float(voxel_mm)
    warnings = []
    n = math.prod(_layout(lo, hi, h, _RETRIES)[1])
    if n > max_voxels:
        asked = n
        while n > max_voxels:
            h *= (n / max_voxels) ** (1.0 / 3.0) * 1.01
            n = math.prod(_layout(lo, hi, h, _RETRIES)[1])
        warnings.append(f"fill: the cast space needs {asked:.3g} voxels of {voxel_mm:g} mm; simulated at {h:.3g} mm "
                        f"instead (limit {max_voxels:.3g} voxels)")
    for attempt in range(_RETRIES):
        origin, shape = _layout(lo, hi, h, attempt + 1)
        inside = _ray_fill(tri, origin, h, shape)
        if inside is not None:
            return VoxelGrid(rotation, origin, h, inside, warnings)
    raise GeometryError("fill: the cast space could not be voxelised (rays cross it an odd number of times: "
                        "it is not a closed solid)")


def _layout(lo: np.ndarray, hi: np.ndarray, h: float, attempt: int) -> tuple[np.ndarray, tuple[int, int, int]]:
    """Grid origin and shape around the box lo..hi (grid frame) for voxel h; the origin is
    shifted by `attempt` jitters (the largest shape at attempt _RETRIES)."""
    origin = lo - (_PAD + _JITTER * attempt) * h
    return origin, tuple(int(s) for s in np.ceil((hi - origin) / h).astype(int) + _PAD)


def _ray_fill(tri: np.ndarray, origin: np.ndarray, h: float, shape: tuple[int, int, int]) -> np.ndarray | None:
    """Inside voxels by rays along the third axis through every column centre; None if some
    column is crossed an odd number of times (a ray through an edge)."""
    nx, ny, nz = shape
    cols, zs = [], []
    for s in range(0, len(tri), _BATCH):
        c, z = _column_crossings(tri[s:s + _BATCH], origin, h, nx, ny)
        cols.append(c)
        zs.append(z)
    col, z = np.concatenate(cols), np.concatenate(zs)
    order = np.lexsort((z, col))
    col, z = col[order], z[order]
    if np.any(np.bincount(col, minlength=nx * ny) % 2):
        return None
    # consecutive crossings of a column pair up: in at the first, out at the second
    col_in, z_in, z_out = col[0::2], z[0::2], z[1::2]
    k_in = np.clip(np.ceil((z_in - origin[2]) / h - 0.5), 0, nz).astype(np.int64)
    k_out = np.clip(np.ceil((z_out - origin[2]) / h - 0.5), 0, nz).astype(np.int64)
    diff = np.zeros((nx * ny, nz + 1), dtype=np.int8)
    np.add.at(diff, (col_in, k_in), 1)
    np.add.at(diff, (col_in, k_out), -1)
    return (np.cumsum(diff[:, :nz], axis=1, dtype=np.int8) > 0).reshape(nx, ny, nz)


def _column_crossings(tri: np.ndarray, origin: np.ndarray, h: float, nx: int, ny: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(column index i * ny + j, height) of every crossing of a column ray with a triangle."""
    x, y = tri[:, :, 0], tri[:, :, 1]
    i0 = np.ceil((x.min(axis=1) - origin[0]) / h - 0.5).astype(np.int64)
    i1 = np.floor((x.max(axis=1) - origin[0]) / h - 0.5).astype(np.int64)
    j0 = np.ceil((y.min(axis=1) - origin[1]) / h - 0.5).astype(np.int64)
    j1 = np.floor((y.max(axis=1) - origin[1]) / h - 0.5).astype(np.int64)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ni * nj
    face = np.repeat(np.arange(len(tri)), count)
    rank = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
    ci = i0[face] + rank // nj[face]
    cj = j0[face] + rank % nj[face]
    px, py = origin[0] + (ci + 0.5) * h, origin[1] + (cj + 0.5) * h
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    # edge functions: the column centre is strictly on the same side of all three edges
    wa = (c[:, 0] - b[:, 0]) * (py - b[:, 1]) - (c[:, 1] - b[:, 1]) * (px - b[:, 0])
    wb = (a[:, 0] - c[:, 0]) * (py - c[:, 1]) - (a[:, 1] - c[:, 1]) * (px - c[:, 0])
    wc = (b[:, 0] - a[:, 0]) * (py - a[:, 1]) - (b[:, 1] - a[:, 1]) * (px - a[:, 0])
    hit = ((wa > 0) & (wb > 0) & (wc > 0)) | ((wa < 0) & (wb < 0) & (wc < 0))
    w = wa + wb + wc
    z = (wa * a[:, 2] + wb * b[:, 2] + wc * c[:, 2])[hit] / w[hit]
    return (ci * ny + cj)[hit], z


@numba.njit(cache=True, nogil=True)
def _seal_levels(inside: np.ndarray, seeds: np.ndarray, nz: int, stride_y: int, stride_x: int) -> np.ndarray:
    """Per voxel (flat, C order) the layer at which its air is sealed: -1 where no opening is
    ever reached. One linked stack per layer, highest first (module docstring)."""
    n = inside.size
    level = np.full(n, -1, dtype=np.int32)
    head = np.full(nz, -1, dtype=np.int32)  # voxel indices fit: FillParams caps the grid below 2^31
    nxt = np.empty(n, dtype=np.int32)
    for v in range(n):
        if seeds[v] and inside[v]:
            k = v % nz
            level[v] = k
            nxt[v] = head[k]
            head[k] = v
    steps = (1, -1, stride_y, -stride_y, stride_x, -stride_x)
    for top in range(nz - 1, -1, -1):
        while head[top] != -1:
            v = head[top]
            head[top] = nxt[v]
            for s in steps:
                w = v + s
                if inside[w] and level[w] == -1:
                    b = min(w % nz, top)
                    level[w] = b
                    nxt[w] = head[b]
                    head[b] = w
    return level


@dataclass
class Pocket:
    """One trapped pocket of air: its volume, its highest point (world: the centre of its
    highest voxel nearest the centroid of that layer), and how tall it is above the level
    that sealed it (mm, along up)."""

    volume_mm3: float
    top: np.ndarray
    seal_height_mm: float  # along up, world
    height_mm: float  # top layer above the seal level
    voxels: int

    def to_dict(self) -> dict:
        return {"volume_mm3": round(self.volume_mm3, 3), "top": [round(float(x), 3) for x in self.top],
                "height_mm": round(self.height_mm, 3)}


@dataclass
class FillResult:
    """The trapped air of a fill: the pockets taller than a voxel (largest first), their
    total, and the air in one-layer pockets (within the voxel resolution)."""

    pockets: list[Pocket]
    trapped_mm3: float
    unresolved_mm3: float
    voxel_mm: float
    cast_voxels: int
    seconds: float


def trapped_air(grid: VoxelGrid, openings: np.ndarray) -> FillResult:
    """The air trapped in `grid.inside` filled from below, air leaving at the inside voxels
    `openings` (bool, grid shaped; at least one)."""
    t0 = time.perf_counter()
    inside = np.ascontiguousarray(grid.inside)
    seeds = np.ascontiguousarray(openings & inside)
    if not seeds.any():
        raise GeometryError("fill: no opening touches the cast space, so all of its air is trapped")
    nx, ny, nz = inside.shape
    level = _seal_levels(inside.reshape(-1).view(np.uint8), seeds.reshape(-1).view(np.uint8), nz, nz, ny * nz)
    level = level.reshape(inside.shape)
    layer = np.broadcast_to(np.arange(nz, dtype=np.int32), inside.shape)
    trapped = inside & (level < layer)
    labels, count = ndimage.label(trapped)
    pockets, unresolved = [], 0.0
    if count:
        label, top_of = labels[trapped], layer[trapped]
        size = np.bincount(label, minlength=count + 1)
        top = np.full(count + 1, -1, dtype=np.int64)
        np.maximum.at(top, label, top_of)
        seal = np.full(count + 1, nz, dtype=np.int64)
        np.minimum.at(seal, label, level[trapped])
        tall = top - seal >= _MIN_LAYERS
        tall[0] = False
        unresolved = float(size[1:][~tall[1:]].sum()) * grid.voxel_mm3
        for p in np.flatnonzero(tall):
            idx = np.argwhere(labels[:, :, top[p]] == p)
            centre = idx.mean(axis=0)
            i, j = idx[np.argmin(np.linalg.norm(idx - centre, axis=1))]
            seal_h = grid.origin[2] + (seal[p] + 0.5) * grid.voxel_mm if seal[p] >= 0 else -np.inf
            pockets.append(Pocket(float(size[p]) * grid.voxel_mm3, grid.centres(np.array([[i, j, top[p]]]))[0],
                                  float(seal_h), float(top[p] - seal[p]) * grid.voxel_mm, int(size[p])))
    pockets.sort(key=lambda q: -q.volume_mm3)
    return FillResult(pockets, float(sum(q.volume_mm3 for q in pockets)), unresolved, grid.voxel_mm,
                      int(inside.sum()), time.perf_counter() - t0)
