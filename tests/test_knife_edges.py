"""Knife edges cut off the parts away from the cast (s15_knife_edges): a 20 deg wedge, as two cutting
planes or a plane and the box's side leave one, loses its tip, cut flat, where it is thinner than
the printer makes; only material is taken, and nothing within the feature of the cast changes."""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s15_knife_edges import _thin_places, _without_walls, trim_part, trim_parts

ANGLE = math.radians(20.0)
LENGTH = 20.0  # along the edge (z)
FEATURE = 1.0


def _wedge() -> TriMesh:
    """A 20 deg wedge, its edge along z at x = 0: thinner than 1 mm within ~2.7 mm of it."""
    section = [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0 * math.tan(ANGLE)]]
    return TriMesh.from_manifold(m3d.Manifold.extrude(m3d.CrossSection([section]), LENGTH))


def _cast_at_the_edge_end() -> TriMesh:
    """A stand-in for the cast: a cube just off the edge, by its last 2 mm (z 18-20)."""
    return TriMesh.from_manifold(m3d.Manifold.cube((2.0, 2.0, 2.0)).translate((-2.5, -1.0, 18.0)))


@pytest.fixture(scope="module")
def trimmed():
    wedge, cast = _wedge(), MeshDistance(_cast_at_the_edge_end())
    return wedge, cast, trim_part("W", wedge, cast, FEATURE)


def test_the_knife_edge_is_cut_off_where_thinner_than_the_feature(trimmed):
    wedge, cast, (part, removed, record) = trimmed
    _, _, before, _ = _thin_places(wedge, MeshDistance(wedge), cast, FEATURE)
    left, _, after, _ = _thin_places(part, MeshDistance(part), cast, FEATURE)
    # both faces are thinner than 1 mm within 1 / tan 20 deg = 2.7 mm of the edge, over ~18 mm
    assert before > 2 * 2.5 * 15.0 and record.thin_area_mm2 == pytest.approx(before)
    # what is left thin is by the cast's end of the edge (z 18-20), where cutting would have
    # left the tip by the cast standing apart (the cut keeps farther from it there); along the
    # rest nothing: the flat cut leaves obtuse corners
    assert after < 0.25 * before and len(left.points) and np.all(left.points[:, 2] > 15.0), (before, after)
    assert part.is_watertight() and len(part.to_manifold().decompose()) == 1
    # the tip up to where it is 1.05 mm thick (1.05 / tan 20 deg = 2.9 mm from the edge): a
    # 1.51 mm2 triangle, along the 14-17 mm of the edge that are not by the cast
    tip = 0.5 * (1.05 / math.tan(ANGLE)) * 1.05
    assert 14.0 * tip < record.volume_mm3 < 17.0 * tip and record.volume_mm3 == pytest.approx(removed.volume(), rel=1e-6)
    assert wedge.volume() - part.volume() == pytest.approx(record.volume_mm3, rel=1e-6)


def test_only_material_is_taken_and_nothing_by_the_cast_changes(trimmed):
    wedge, cast, (part, _, _) = trimmed
    assert (part.to_manifold() - wedge.to_manifold()).volume() < 1e-6  # the part lies in the wedge
    # the edge within the feature of the cast keeps its place: its surface there is the wedge's
    edge = np.array([[0.0, 0.0, z] for z in np.linspace(18.6, 20.0, 8)])
    assert np.all(MeshDistance(part).query(edge)[0] < 1e-6)
    # and the edge away from the cast is gone, to where the wedge is ~1 mm thick
    away = np.array([[x, 0.0, 10.0] for x in (0.0, 1.0, 2.0)])
    assert np.all(MeshDistance(part).signed_distance(away + [0.0, 0.05, 0.0]) > 0.0)
    # and no farther: 3.2 mm from the edge the wedge is 1.1 mm thick, kept
    assert MeshDistance(part).signed_distance(np.array([[3.2, 0.05, 10.0]]))[0] < 0.0


def test_a_thin_fin_is_cut_off_and_the_block_it_stands_on_is_not():
    """A 0.4 mm slab standing 6 mm out of a block (two parallel faces, no wedge): it goes, to
    its root, and the block keeps its faces (at most a notch of the rays' spacing)."""
    block = m3d.Manifold.cube((10.0, 10.0, 10.0))
    fin = m3d.Manifold.cube((6.0, 0.4, 8.0)).translate((10.0, 4.8, 1.0))
    part = TriMesh.from_manifold(block + fin)
    far_cast = MeshDistance(TriMesh.from_manifold(m3d.Manifold.cube((2.0, 2.0, 2.0)).translate((-20.0, 0.0, 0.0))))
    trimmed, removed, record = trim_part("F", part, far_cast, FEATURE)
    _, _, before, _ = _thin_places(part, MeshDistance(part), far_cast, FEATURE)
    _, _, after, _ = _thin_places(trimmed, MeshDistance(trimmed), far_cast, FEATURE)
    assert before > 2 * 5.0 * 7.0 and after == 0.0
    assert trimmed.is_watertight() and len(trimmed.to_manifold().decompose()) == 1
    # the fin (19.2 mm3) goes; of the block at most its root's notch, 0.4 x 8 x 0.25 mm
    assert 19.2 - 1e-6 < record.volume_mm3 < 19.2 + 0.4 * 8.0 * 0.25 + 1e-6
    assert (block - trimmed.to_manifold()).volume() < 0.4 * 8.0 * 0.25 + 1e-6


def test_a_wall_left_between_two_cuts_goes_and_the_part_s_own_faces_stay():
    """Two cuts whose boxes nearly meet leave the part between them as a wall (0.05 mm here, as
    two tips' boxes did on sample seed 3): it goes; a slot of the part's own (its faces on the
    part as it was) is not a wall and stays."""
    block = m3d.Manifold.cube((10.0, 10.0, 10.0))
    cut = (block - m3d.Manifold.cube((2.9, 6.0, 4.0)).translate((2.0, 2.0, 6.0))
           - m3d.Manifold.cube((3.05, 6.0, 4.0)).translate((4.95, 2.0, 6.0)))
    before = MeshDistance(TriMesh.from_manifold(block))
    kept = _without_walls(cut, before, FEATURE)
    assert cut.volume() - kept.volume() == pytest.approx(0.05 * 6.0 * 4.0, rel=1e-3)  # the wall, no more
    assert len(kept.decompose()) == 1 and TriMesh.from_manifold(kept).is_watertight()
    # the same cuts in a part that had the wall: its faces are the part's own, not the cut's
    assert _without_walls(cut, MeshDistance(TriMesh.from_manifold(cut)), FEATURE).volume() == pytest.approx(cut.volume())


def test_a_part_without_thin_places_is_the_same_object_and_a_repeat_is_recalled():
    block = TriMesh.from_manifold(m3d.Manifold.cube((10.0, 10.0, 10.0)))
    cast = MeshDistance(_cast_at_the_edge_end())
    memo: dict = {}
    out = trim_parts({"B": block, "W": _wedge()}, cast, FEATURE, memo)
    assert out.parts["B"] is block and [t.part for t in out.trims] == ["W"] and len(out.removed) == 1
    again = trim_parts({"B": block, "W": _wedge()}, cast, FEATURE, memo)
    assert again.parts["W"] is out.parts["W"]  # the same mesh content: the last run's answer
