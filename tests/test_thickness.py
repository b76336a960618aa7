"""Ray thickness (moldtools.core.geometry.thickness) on solids whose walls are known: the ray
kernel against the exact exit distance of a box, a thin slab, a fin on a block, and the band
by the cavity's edge that is exempt."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.thickness import ray_thickness, thinnest_place


def _box(size, at=(0.0, 0.0, 0.0)) -> m3d.Manifold:
    return m3d.Manifold.cube(size, center=True).translate(at)


@pytest.mark.parametrize("n", [50, 5000])  # on the calling thread, and in parallel chunks
def test_rays_leave_a_box_where_its_walls_are(n):
    half = np.array([5.0, 2.0, 3.0])
    box = MeshDistance(TriMesh.from_manifold(_box(tuple(2 * half))))
    rng = np.random.default_rng(1)
    starts = rng.uniform(-0.9, 0.9, (n, 3)) * half
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    exit_t = np.min(np.where(d > 0, (half - starts) / d, (-half - starts) / d), axis=1)
    t, face = box.first_hits(starts, d)
    assert np.allclose(t, exit_t, atol=1e-9) and np.all(face >= 0)
    # outside, pointing away: no hit; a limit shorter than the exit: none either
    t, face = box.first_hits(starts + 20.0 * d, d)
    assert np.all(np.isinf(t)) and np.all(face == -1)
    assert np.all(np.isinf(box.first_hits(starts, d, t_max=0.5 * exit_t.min())[0]))


def test_a_thin_slab_is_as_thin_as_it_is_and_a_block_is_not_thin_at_its_edges():
    slab = TriMesh.from_manifold(_box((20.0, 20.0, 0.4)))
    t = ray_thickness(slab)[0]
    big = np.abs(slab.face_normals()[:, 2]) > 0.99
    assert np.allclose(t[big], 0.4, atol=1e-9) and np.allclose(t[~big], 20.0, atol=1e-9)
    thin = thinnest_place("slab", slab, np.zeros((0, 3)), 1.0, 1.0, 0.25)
    assert thin.thickness_mm == pytest.approx(0.4) and thin.thinner_area_mm2 == pytest.approx(800.0)
    block = TriMesh.from_manifold(_box((10.0, 10.0, 10.0)))
    solid = thinnest_place("block", block, np.zeros((0, 3)), 1.0, 1.0, 0.25)
    assert solid.thickness_mm == pytest.approx(10.0) and solid.thinner_area_mm2 == 0.0


def test_a_fin_is_found_unless_it_stands_by_the_cavity_edge():
    fin_at = (0.0, 0.0, 7.5)
    part = TriMesh.from_manifold(_box((10.0, 10.0, 10.0)) + _box((0.3, 8.0, 5.0), fin_at))
    thin = thinnest_place("part", part, np.zeros((0, 3)), 1.0, 1.0, 0.25)
    assert thin.thickness_mm == pytest.approx(0.3)
    assert abs(thin.location_mm[0]) == pytest.approx(0.15) and 5.0 <= thin.location_mm[2] <= 10.0
    assert thin.thinner_area_mm2 == pytest.approx(2 * 8.0 * 5.0, rel=1e-6)
    # the fin's faces within 1 mm of edge points along it are exempt: the block is left
    edge = np.array([[x, y, z] for x in (-0.15, 0.15) for y in np.linspace(-4, 4, 33) for z in np.linspace(5, 10, 21)])
    exempt = thinnest_place("part", part, edge, 1.0, 1.0, 0.25)
    assert exempt.thickness_mm > 4.0 and exempt.thinner_area_mm2 == 0.0


def _prism(angle_deg: float, length: float = 20.0) -> TriMesh:
    """A bar 10 mm x 3 mm ending in one corner of `angle_deg` (its others 90 deg and obtuse),
    extruded `length` along z, its faces cut into triangles of ~0.1 mm (the checks shoot one
    ray per face)."""
    tan = np.tan(np.radians(angle_deg))
    outline = [(0.0, 0.0), (10.0, 0.0), (10.0, 3.0), (3.0 / tan, 3.0)]
    return TriMesh.from_manifold(m3d.Manifold.extrude(m3d.CrossSection([outline]), length).refine_to_length(0.1))


@pytest.mark.parametrize("angle,thin", [(80.0, False), (70.0, False), (45.0, True), (20.0, True)])
def test_a_corner_is_thin_only_if_sharper_than_its_road_allows(angle, thin):
    """A corner's rays within one road (half the 1 mm feature) of its edge are the corner's own
    tip; past it a wedge is thinner than the feature only if its angle is under atan(2) = 63.4
    deg: a 45 deg wedge is under 1 mm over 1 mm from its edge, a 20 deg one over 2.7 mm."""
    wedge = _prism(angle)
    place = thinnest_place("wedge", wedge, np.zeros((0, 3)), 1.0, 1.0, 0.25)
    tan = np.tan(np.radians(angle))
    if thin:
        # the band past the road, on both faces of the corner: between 0.5 mm and 1 / tan(a)
        band = 2 * 20.0 * (1.0 / tan - 0.5)
        assert 0.5 * tan <= place.thickness_mm < 1.0
        assert place.thinner_area_mm2 == pytest.approx(band, rel=0.25)
    else:
        assert place.thinner_area_mm2 == 0.0 and place.thickness_mm >= 1.0
