"""Pure parts of the FreeCAD layer (no FreeCAD needed): polylines drawn per branch, colours."""

from __future__ import annotations

import numpy as np
import pytest

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.tree import Branch, CenterlineTree
from moldtools.fc.centerline import branch_polylines
from moldtools.gui.view_providers import GENERATION_COLOURS, generation_colour


def _tree(points_by_branch: list[list[list[float]]]) -> CenterlineTree:
    branches = [Branch(id=i, parent=i - 1, generation=i, points=np.array(p, dtype=float),
                       children=[i + 1] if i + 1 < len(points_by_branch) else [])
                for i, p in enumerate(points_by_branch)]
    return CenterlineTree(branches, branches[0].points[0])


def test_consecutive_duplicates_dropped():
    tree = _tree([[[0, 0, 10], [0, 0, 5], [0, 0, 5], [0, 0, 0]], [[0, 0, 0], [3, 0, -3]]])
    lines = branch_polylines(tree)
    assert [len(p) for p in lines] == [3, 2]
    assert np.array_equal(lines[0], [[0, 0, 10], [0, 0, 5], [0, 0, 0]])


def test_degenerate_branch_refused():
    tree = _tree([[[0, 0, 10], [0, 0, 0]], [[0, 0, 0], [0, 0, 0]]])
    with pytest.raises(GeometryError, match="branch 1"):
        branch_polylines(tree)


def test_generation_colours_distinct_and_cycling():
    assert len(set(GENERATION_COLOURS)) == len(GENERATION_COLOURS)
    assert generation_colour(0) == GENERATION_COLOURS[0]
    assert generation_colour(len(GENERATION_COLOURS) + 2) == GENERATION_COLOURS[2]
    assert all(0.0 <= c <= 1.0 for col in GENERATION_COLOURS for c in col)
