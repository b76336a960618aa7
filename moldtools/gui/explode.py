"""The Explode toggle: each mold part drawn moved along its pull, in the removal order."""

from __future__ import annotations

import FreeCAD as App

from moldtools.fc.mold_part import part_objects


def explode_offsets(parts) -> dict[str, "App.Vector"]:
    """Offset of each part (by object name): along its pull, farther the later it comes off in
    the assembly check's order (parts not in the order after those that are), in steps of
    half the largest part's size so neighbours clear each other."""
    if not parts:
        return {}
    size = max(max(p.Mesh.BoundBox.XLength, p.Mesh.BoundBox.YLength, p.Mesh.BoundBox.ZLength) for p in parts)
    ranked = sorted(parts, key=lambda p: (p.RemovalOrder == 0, p.RemovalOrder, p.PartName))
    out = {}
    for rank, part in enumerate(ranked):
        distance = 0.5 * size * (1 + rank / max(len(parts), 1))
        out[part.Name] = part.PullDirection * distance if part.HasPull else App.Vector(0, 0, 0)
    return out


def toggle_explode(project) -> bool:
    """Explode the project's parts, or put them back if they are exploded; returns the new state."""
    parts = [p for p in part_objects(project) if p.ViewObject is not None and hasattr(p.ViewObject.Proxy, "explode")]
    exploded = any(any(abs(c) > 0 for c in p.ViewObject.Proxy.exploded()) for p in parts)
    offsets = explode_offsets(parts)
    for part in parts:
        part.ViewObject.Proxy.explode(part.ViewObject, App.Vector(0, 0, 0) if exploded else offsets[part.Name])
    return not exploded
