"""The exploded-view picture of a design: each part moved along its pull around the silicone piece."""

from __future__ import annotations


import numpy as np

from moldtools.core.design import DesignResult
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.render import View, render

REPORT_VERSION = 1




# Part colours of the picture (RGB 0..1): A side warm, B side cool, the silicone piece yellow.
_COLOURS = {"A": [(0.90, 0.45, 0.20), (0.95, 0.62, 0.30), (0.80, 0.35, 0.25), (0.98, 0.75, 0.45)],
            "B": [(0.45, 0.35, 0.75), (0.30, 0.55, 0.85), (0.55, 0.50, 0.90), (0.35, 0.70, 0.80)]}
_SILICONE = (0.95, 0.85, 0.30)


def exploded_view(result: DesignResult, width_px: int = 1400, height_px: int = 1000) -> np.ndarray:
    """Picture of the parts moved apart along their pull directions around the TBT part."""
    size = float(np.linalg.norm(result.body.local_max - result.body.local_min))
    rot = result.frame.rotation  # world -> local
    nominal = {"A": result.frame.normal, "B": -result.frame.normal}
    items = [(result.tbt.part, _SILICONE)]
    used = {"A": 0, "B": 0}
    for part in result.parts:
        side = part.name[0] if part.name[0] in nominal else "A"
        d = part.pull.direction if part.pull.direction is not None else nominal[side]
        centre = part.mesh.vertices.mean(axis=0) - result.tbt.part.vertices.mean(axis=0)
        # move along the pull, and a little away from the middle so sub-parts separate
        shift = 0.45 * size * d + 0.15 * centre
        colour = _COLOURS[side][used[side] % len(_COLOURS[side])]
        used[side] += 1
        items.append((TriMesh(part.mesh.vertices + shift, part.mesh.faces), colour))
    view = View(toward_viewer=rot.T @ np.array([0.9, 1.0, 0.45]), up=rot.T @ np.array([0.0, 0.0, 1.0]),
                width_px=width_px, height_px=height_px)
    return render(items, view)
