"""A small software renderer for the exploded-view picture of the mold (PNG, no GUI needed).

Orthographic z-buffer rasterisation of flat-shaded triangles in numpy, with part outlines
from the id buffer, and a dependency-free PNG writer. It exists so the CLI can show a
bioengineer the parts on a headless machine in well under a second per 1e5 triangles;
FreeCAD's own 3D view is the place for interactive inspection.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from moldtools.core.geometry.mesh import TriMesh

# Candidate pixels evaluated at once: bounds the rasteriser's memory (~100 bytes each).
_CHUNK_PIXELS = 2_000_000


@dataclass
class View:
    """Orthographic camera: looks along -`toward_viewer`, with `up` pointing up on screen."""

    toward_viewer: np.ndarray
    up: np.ndarray
    width_px: int = 1200
    height_px: int = 900
    margin_px: int = 24

    def basis(self) -> np.ndarray:
        """Rows: screen right, screen up, toward the viewer (right-handed)."""
        f = np.asarray(self.toward_viewer, float)
        f = f / np.linalg.norm(f)
        u = np.asarray(self.up, float)
        u = u - f * (u @ f)
        u = u / np.linalg.norm(u)
        return np.array([np.cross(u, f), u, f])


def render(items: list[tuple[TriMesh, tuple[float, float, float]]], view: View) -> np.ndarray:
    """Rasterise meshes (each with an RGB colour in 0..1) to an (h, w, 3) uint8 image."""
    basis = view.basis()
    tris, colours, ids = [], [], []
    for k, (mesh, rgb) in enumerate(items):
        t = mesh.triangles @ basis.T  # camera coordinates: x right, y up, z toward viewer
        tris.append(t)
        colours.append(np.broadcast_to(np.asarray(rgb, float), (len(t), 3)))
        ids.append(np.full(len(t), k, dtype=np.int32))
    tri = np.concatenate(tris)
    colour = np.concatenate(colours)
    part_id = np.concatenate(ids)

    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    front = (normal[:, 2] > 0) & (length > 0)  # closed solids: back faces are hidden anyway
    tri, colour, part_id = tri[front], colour[front], part_id[front]
    normal = normal[front] / length[front, None]

    light = np.array([-0.35, 0.55, 0.76])
    light /= np.linalg.norm(light)
    shade = 0.30 + 0.70 * np.clip(normal @ light, 0.0, 1.0)
    rgb = np.clip(colour * shade[:, None], 0.0, 1.0)

    # fit the scene into the image
    lo = tri[:, :, :2].reshape(-1, 2).min(axis=0)
    hi = tri[:, :, :2].reshape(-1, 2).max(axis=0)
    w, h, m = view.width_px, view.height_px, view.margin_px
    scale = min((w - 2 * m) / max(hi[0] - lo[0], 1e-9), (h - 2 * m) / max(hi[1] - lo[1], 1e-9))
    centre = (lo + hi) / 2
    px = np.empty_like(tri)
    px[:, :, 0] = (tri[:, :, 0] - centre[0]) * scale + w / 2
    px[:, :, 1] = h / 2 - (tri[:, :, 1] - centre[1]) * scale
    px[:, :, 2] = tri[:, :, 2]

    zbuf = np.full(w * h, -np.inf)
    face_of_pixel = np.full(w * h, -1, dtype=np.int64)
    _rasterise(px, w, h, zbuf, face_of_pixel)

    image = np.ones((w * h, 3))
    hit = face_of_pixel >= 0
    image[hit] = rgb[face_of_pixel[hit]]
    pid = np.full(w * h, -1, dtype=np.int64)
    pid[hit] = part_id[face_of_pixel[hit]]
    image = image.reshape(h, w, 3)
    _outline(image, pid.reshape(h, w))
    return (image * 255 + 0.5).astype(np.uint8)


def _rasterise(px: np.ndarray, w: int, h: int, zbuf: np.ndarray, face_of_pixel: np.ndarray) -> None:
    """Scanline z-buffer: the work is the covered pixel area, however thin the triangles."""
    a, b, c = px[:, 0], px[:, 1], px[:, 2]
    # depth plane z = gx * x + gy * y + g0 of each triangle
    e1, e2 = b - a, c - a
    n = np.cross(e1, e2)
    ok = np.abs(n[:, 2]) > 1e-12
    a, b, c, n = a[ok], b[ok], c[ok], n[ok]
    faces = np.flatnonzero(ok)
    gx, gy = -n[:, 0] / n[:, 2], -n[:, 1] / n[:, 2]
    g0 = a[:, 2] - gx * a[:, 0] - gy * a[:, 1]

    ys = np.stack([a[:, 1], b[:, 1], c[:, 1]], axis=1)
    r0 = np.clip(np.ceil(ys.min(axis=1) - 0.5), 0, h).astype(np.int64)
    r1 = np.clip(np.floor(ys.max(axis=1) - 0.5), -1, h - 1).astype(np.int64)
    rows_per = np.maximum(r1 - r0 + 1, 0)
    # process in chunks of triangles so the expanded arrays stay bounded
    bounds = np.searchsorted(np.cumsum(rows_per), np.arange(0, rows_per.sum() + 1, _CHUNK_PIXELS // 8))
    for lo, hi in zip(np.r_[0, bounds[1:]], np.r_[bounds[1:], len(rows_per)]):
        if hi <= lo:
            continue
        sel = np.arange(lo, hi)
        tri_of_row = np.repeat(sel, rows_per[sel])
        if not len(tri_of_row):
            continue
        row = r0[tri_of_row] + _ranks(rows_per[sel])
        yc = row + 0.5
        xl, xr = _row_spans(a[tri_of_row], b[tri_of_row], c[tri_of_row], yc)
        c0 = np.clip(np.ceil(xl - 0.5), 0, w).astype(np.int64)
        c1 = np.clip(np.floor(xr - 0.5), -1, w - 1).astype(np.int64)
        cols_per = np.maximum(c1 - c0 + 1, 0)
        seg = np.repeat(np.arange(len(row)), cols_per)
        col = c0[seg] + _ranks(cols_per)
        t = tri_of_row[seg]
        z = gx[t] * (col + 0.5) + gy[t] * (row[seg] + 0.5) + g0[t]
        _zmerge(row[seg] * w + col, z, faces[t], zbuf, face_of_pixel)


def _ranks(counts: np.ndarray) -> np.ndarray:
    """0..k-1 for each group of `counts[i]` consecutive items."""
    total = int(counts.sum())
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    return np.arange(total) - starts


def _row_spans(a, b, c, yc):
    """x-interval where the horizontal line y = yc crosses each triangle."""
    xl = np.full(len(yc), np.inf)
    xr = np.full(len(yc), -np.inf)
    for p, q in ((a, b), (b, c), (c, a)):
        dy = q[:, 1] - p[:, 1]
        lo, hi = np.minimum(p[:, 1], q[:, 1]), np.maximum(p[:, 1], q[:, 1])
        hit = (yc >= lo) & (yc <= hi) & (dy != 0)
        x = p[:, 0] + (yc - p[:, 1]) * (q[:, 0] - p[:, 0]) / np.where(dy != 0, dy, 1.0)
        xl = np.where(hit, np.minimum(xl, x), xl)
        xr = np.where(hit, np.maximum(xr, x), xr)
    return xl, xr


def _zmerge(pix, z, face, zbuf, face_of_pixel) -> None:
    """Keep, per pixel, the candidate nearest the viewer (largest z)."""
    if not len(pix):
        return
    order = np.lexsort((-z, pix))
    pix, z, face = pix[order], z[order], face[order]
    first = np.ones(len(pix), bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, z, face = pix[first], z[first], face[first]
    better = z > zbuf[pix]
    zbuf[pix[better]] = z[better]
    face_of_pixel[pix[better]] = face[better]


def _outline(image: np.ndarray, pid: np.ndarray) -> None:
    """Darken pixels where the visible part changes, so touching parts stay distinguishable."""
    edge = np.zeros(pid.shape, bool)
    edge[:, 1:] |= pid[:, 1:] != pid[:, :-1]
    edge[1:, :] |= pid[1:, :] != pid[:-1, :]
    image[edge] *= 0.25


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an (h, w, 3) uint8 image as an 8-bit RGB PNG."""
    h, w, _ = image.shape
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)
