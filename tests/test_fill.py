"""The casting fill simulation (moldtools.core.geometry.fill) on shapes whose trapped air is
known: real manifold3d solids, voxelised, flooded from their openings.

- a straight vertical tube open at the top traps nothing;
- an upward blind end off a side arm (the airway's upward blind branch) traps the cylinder
  above the arm's ceiling: pi r^2 (z_top - z_arm - r);
- an inverted U hung from a riser by a low arm traps all of the U above that arm's ceiling,
  measured on the same solid with a real boolean (trim by the ceiling plane); a vent at the
  bend's top releases all of it.
The volumes agree within the voxelisation's error: one layer of the pocket's cross-section
at the sealing plane and half a layer at its top, i.e. 1.5 x area x voxel.
"""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.distance import across_frame
from moldtools.core.geometry.fill import trapped_air, voxelize
from moldtools.core.geometry.mesh import TriMesh

R = 3.0  # tube radius, mm
UP = np.array([0.0, 0.0, 1.0])


def _tube(a, b, r: float = R) -> m3d.Manifold:
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    rot = across_frame(d / np.linalg.norm(d))
    return m3d.Manifold.cylinder(float(np.linalg.norm(d)), r, r, 96).transform(np.hstack([rot.T, a[:, None]]))


def _tilted(solid: m3d.Manifold, up: np.ndarray) -> tuple[TriMesh, np.ndarray]:
    """The solid turned so that its +z goes to `up` (a grid not aligned with the world)."""
    rot = across_frame(up)
    return TriMesh.from_manifold(solid.transform(np.hstack([rot.T, np.zeros((3, 1))]))), rot


def test_a_straight_vertical_tube_traps_nothing():
    mesh = TriMesh.from_manifold(_tube((0, 0, 0), (0, 0, 40)))
    grid = voxelize(mesh, UP, 0.5)
    result = trapped_air(grid, grid.above(40.0))
    assert result.trapped_mm3 == 0.0 and not result.pockets
    # the grid holds the tube: the surface voxels' +-h/2 errors average out, to well under
    # a twentieth of one layer of surface (measured: 0.025)
    assert abs(result.cast_voxels * 0.5**3 - mesh.volume()) < 0.05 * mesh.area() * 0.5


@pytest.mark.parametrize("voxel", [0.5, 0.3])
def test_an_upward_blind_end_traps_the_cylinder_above_the_arm(voxel):
    z_arm, z_top = 10.0, 40.0
    solid = _tube((0, 0, 0), (0, 0, 60)) + _tube((0, 0, z_arm), (20, 0, z_arm)) + _tube((20, 0, z_arm), (20, 0, z_top))
    # an oblique 'up': the grid is not aligned with the solid's axes
    up = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    mesh, rot = _tilted(solid, up)
    grid = voxelize(mesh, up, voxel)
    result = trapped_air(grid, grid.above(60.0))
    expected = math.pi * R**2 * (z_top - z_arm - R)
    assert len(result.pockets) == 1
    assert abs(result.trapped_mm3 - expected) <= 1.5 * math.pi * R**2 * voxel
    pocket = result.pockets[0]
    top = pocket.top @ rot.T  # back in the solid's own frame
    # the top is the blind end's cap, on its axis, within a voxel
    assert abs(top[2] - z_top) <= voxel and np.hypot(top[0] - 20.0, top[1]) <= R
    assert abs(pocket.seal_height_mm - (z_arm + R)) <= voxel
    # a vent from the top releases all of it
    vented = trapped_air(grid, grid.above(60.0) | grid.near_segments(pocket.top, pocket.top + 30 * up, voxel))
    assert vented.trapped_mm3 == 0.0


def _hung_inverted_u() -> tuple[m3d.Manifold, float]:
    """A riser (0..60 mm, open at the top), a low arm at z = 5 to leg A (x = 15, up to
    z = 30), a half-torus bend over to leg B (x = 35), which hangs down to a blind end at
    z = 10; and the arm's ceiling height."""
    bend = m3d.Manifold.revolve(m3d.CrossSection.circle(R, 96).translate((10.0, 0.0)), 192, 180.0)
    # revolve turns the section about z from +x through +y: turn that half ring into the xz
    # plane, its top up, centred over the legs
    bend = bend.rotate((90.0, 0.0, 0.0)).translate((25.0, 0.0, 30.0))
    solid = (_tube((0, 0, 0), (0, 0, 60)) + _tube((0, 0, 5), (15, 0, 5)) + _tube((15, 0, 5), (15, 0, 30))
             + bend + _tube((35, 0, 30), (35, 0, 10)))
    assert len(solid.decompose()) == 1
    return solid, 5.0 + R


def test_an_inverted_u_hung_from_a_riser_traps_the_u_above_the_arm():
    solid, ceiling = _hung_inverted_u()
    lo, hi = np.asarray(solid.bounding_box()).reshape(2, 3)
    assert hi[2] == pytest.approx(60.0) and np.isclose(lo[0], -R)
    # the reference: the U above the arm's ceiling (every piece of the solid above that plane
    # but the riser), by a real boolean on the same solid
    above = solid.trim_by_plane((0.0, 0.0, 1.0), ceiling).decompose()
    expected = sum(p.volume() for p in above if np.asarray(p.bounding_box())[0] > R)
    assert len(above) == 2 and expected > 2000.0
    mesh = TriMesh.from_manifold(solid)
    grid = voxelize(mesh, UP, 0.5)
    result = trapped_air(grid, grid.above(60.0))
    assert len(result.pockets) == 1
    assert abs(result.trapped_mm3 - expected) <= 1.5 * math.pi * R**2 * 0.5
    top = result.pockets[0].top
    assert abs(top[0] - 25.0) < 1.5 and top[2] > 30.0 + 10.0 + R - 0.5  # the bend's top
    vented = trapped_air(grid, grid.above(60.0) | grid.near_segments(top, top + 20 * UP, 0.5))
    assert vented.trapped_mm3 == 0.0


def test_a_cast_space_no_opening_touches_is_an_error():
    grid = voxelize(TriMesh.from_manifold(_tube((0, 0, 0), (0, 0, 40))), UP, 0.5)
    with pytest.raises(GeometryError, match="no opening"):
        trapped_air(grid, grid.above(80.0))


def test_a_grid_too_large_is_coarsened_with_a_warning():
    mesh = TriMesh.from_manifold(_tube((0, 0, 0), (0, 0, 40)))
    grid = voxelize(mesh, UP, 0.1, max_voxels=200_000)
    assert grid.inside.size <= 200_000 and grid.voxel_mm > 0.1
    assert grid.warnings and "voxels" in grid.warnings[0]
    assert trapped_air(grid, grid.above(40.0)).trapped_mm3 == 0.0
