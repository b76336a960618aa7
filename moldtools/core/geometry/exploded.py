"""Pictures of a design for the bench (software-rendered, no display needed): the exploded
view (each part moved along its pull, the core lifted out of the silicone piece), the
assembled mold with its core, and the critical edges and cutting planes on the silicone."""

from __future__ import annotations


import numpy as np

from moldtools.core.design import DesignResult
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.render import View, render

# Part colours of the pictures (RGB 0..1): A side warm, B side cool, the silicone piece
# yellow, the soluble core pink (the paper's figures: core pink/orange, silicone yellow/blue).
_COLOURS = {"A": [(0.90, 0.45, 0.20), (0.95, 0.62, 0.30), (0.80, 0.35, 0.25), (0.98, 0.75, 0.45)],
            "B": [(0.45, 0.35, 0.75), (0.30, 0.55, 0.85), (0.55, 0.50, 0.90), (0.35, 0.70, 0.80)]}
_SILICONE = (0.95, 0.85, 0.30)
_CORE = (0.92, 0.50, 0.70)
_EDGE = (0.85, 0.10, 0.10)
# cutting-plane colours, in the order the planes were applied (the report's table repeats them)
PLANE_COLOURS = [(0.10, 0.45, 0.85), (0.10, 0.65, 0.30), (0.60, 0.20, 0.70), (0.95, 0.55, 0.05),
                 (0.00, 0.60, 0.65), (0.55, 0.35, 0.15), (0.85, 0.20, 0.50), (0.35, 0.35, 0.35)]


def part_colours(result: DesignResult) -> dict[str, tuple[float, float, float]]:
    """One colour per part: its side's palette, in the parts' order."""
    used = {"A": 0, "B": 0}
    colours = {}
    for part in result.parts:
        side = part.name[0] if part.name[0] in used else "A"
        colours[part.name] = _COLOURS[side][used[side] % len(_COLOURS[side])]
        used[side] += 1
    return colours


def _view(result: DesignResult, width_px: int, height_px: int) -> View:
    rot = result.frame.rotation  # world -> local
    return View(toward_viewer=rot.T @ np.array([0.9, 1.0, 0.45]), up=rot.T @ np.array([0.0, 0.0, 1.0]),
                width_px=width_px, height_px=height_px)


def _size(result: DesignResult) -> float:
    return float(np.linalg.norm(result.body.local_max - result.body.local_min))


def exploded_view(result: DesignResult, width_px: int = 1400, height_px: int = 1000) -> np.ndarray:
    """Picture of the parts moved apart along their pull directions around the TBT part,
    and the core lifted out of it along the trachea (up while casting)."""
    size = _size(result)
    nominal = {"A": result.frame.normal, "B": -result.frame.normal}
    colours = part_colours(result)
    items = [(result.tbt.part, _SILICONE)]
    core = result.core.core
    items.append((TriMesh(core.vertices + 0.6 * size * result.tbt.top_axis, core.faces), _CORE))
    for part in result.parts:
        side = part.name[0] if part.name[0] in nominal else "A"
        d = part.pull.direction if part.pull.direction is not None else nominal[side]
        centre = part.mesh.vertices.mean(axis=0) - result.tbt.part.vertices.mean(axis=0)
        # move along the pull, and a little away from the middle so sub-parts separate
        shift = 0.45 * size * d + 0.15 * centre
        items.append((TriMesh(part.mesh.vertices + shift, part.mesh.faces), colours[part.name]))
    return render(items, _view(result, width_px, height_px))


def assembled_view(result: DesignResult, width_px: int = 1000, height_px: int = 750) -> np.ndarray:
    """Picture of the closed mold: every part in place, with the core's plate in its recess."""
    colours = part_colours(result)
    items = [(p.mesh, colours[p.name]) for p in result.parts] + [(result.core.core, _CORE)]
    return render(items, _view(result, width_px, height_px))


def planes_view(result: DesignResult, width_px: int = 1000, height_px: int = 1000) -> np.ndarray:
    """The silicone piece seen along the main plane's normal, the critical centerline edges
    drawn on it in red and each applied cutting plane's outline within the main body in its
    colour (`PLANE_COLOURS`, in order). A cutting plane contains the normal, so it shows
    as a line across the tree, as in the paper's Fig. 8."""
    rot = result.frame.rotation
    view = View(toward_viewer=result.frame.normal, up=rot.T @ np.array([0.0, 0.0, 1.0]),
                width_px=width_px, height_px=height_px)
    basis = view.basis()
    size = _size(result)
    # lines drawn as ribbons facing the viewer, in front of the silicone piece
    front = float((result.tbt.part.vertices @ basis[2]).max()) + 0.05 * size
    items = [(result.tbt.part, _SILICONE)]
    for k, plane in enumerate(p for p in result.cutting_planes if p.enabled):
        corners = _plane_in_box(plane.origin, plane.normal, result)
        if len(corners) >= 2:
            loop = np.vstack([corners, corners[:1]])
            items.append((_ribbons(loop[:-1], loop[1:], 0.006 * size, basis, front), PLANE_COLOURS[k % len(PLANE_COLOURS)]))
    edges = result.critical_edges
    if edges:
        p0 = np.array([e.p0 for e in edges])
        p1 = np.array([e.p1 for e in edges])
        items.append((_ribbons(p0, p1, 0.012 * size, basis, front + 0.01 * size), _EDGE))
    return render(items, view)


def _plane_in_box(origin: np.ndarray, normal: np.ndarray, result: DesignResult) -> np.ndarray:
    """The polygon where a plane meets the main body's box (world), in order around it."""
    rot = result.frame.rotation
    lo, hi = result.body.local_min, result.body.local_max
    o = rot @ (np.asarray(origin, float) - result.frame.origin)
    n = rot @ np.asarray(normal, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    points = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) != 1:
                continue  # not a box edge
            di, dj = (corners[i] - o) @ n, (corners[j] - o) @ n
            if di * dj < 0 or (di == 0) != (dj == 0):
                t = di / (di - dj) if di != dj else 0.0
                points.append(corners[i] + t * (corners[j] - corners[i]))
    if len(points) < 3:
        return np.empty((0, 3))
    pts = np.unique(np.round(np.array(points), 9), axis=0)
    c = pts.mean(axis=0)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    order = np.argsort(np.arctan2((pts - c) @ w, (pts - c) @ u))
    return pts[order] @ rot + result.frame.origin  # local -> world


def _ribbons(a: np.ndarray, b: np.ndarray, width: float, basis: np.ndarray, depth: float) -> TriMesh:
    """Segments a[i]-b[i] as flat quads of `width` facing the viewer at camera depth `depth`
    (so they lie in front of the scene), wound front-facing for the renderer."""
    cam_a, cam_b = a @ basis.T, b @ basis.T
    cam_a[:, 2] = cam_b[:, 2] = depth
    d = cam_b[:, :2] - cam_a[:, :2]
    length = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(length > 0, d / np.where(length > 0, length, 1.0), [[1.0, 0.0]])
    side = np.column_stack([-d[:, 1], d[:, 0], np.zeros(len(d))]) * (width / 2)
    quad = np.stack([cam_a - side, cam_b - side, cam_b + side, cam_a + side], axis=1)  # counter-clockwise on screen
    vertices = quad.reshape(-1, 3) @ basis  # camera -> world
    start = 4 * np.arange(len(a))[:, None]
    faces = np.vstack([start + [0, 1, 2], start + [0, 2, 3]])
    return TriMesh(vertices, faces)
