"""TBT part (paper 2.2): cut top, connection disk, gross shape, complete lumen, silicone part."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest
from test_offset import facet_points
from test_tbt_shapes import FAST, lidc_case, synthetic_case, y_airway

from moldtools.core.errors import InputError
from moldtools.core.steps.s02_main_plane import fit_main_frame
from moldtools.core.params import WallParams
from moldtools.core.steps.s03_tbt_part import TBTParams, build_tbt

SOLIDS = ("lumen", "offset", "disk", "gross", "complete_lumen", "part")


def _ngon_area(r: float, n: int) -> float:
    return 0.5 * n * r * r * np.sin(2 * np.pi / n)


def _capsule_distance(points: np.ndarray, tubes) -> np.ndarray:
    """Distance from outside points to the Y airway (a union of capsules)."""
    d = np.full(len(points), np.inf)
    for t in tubes:
        s = np.clip((points - t.start) @ t.direction, 0.0, t.length_mm)
        foot = t.start + s[:, None] * t.direction
        d = np.minimum(d, np.linalg.norm(points - foot, axis=1) - t.radius_mm)
    return d


def _local_z(frame, mesh) -> np.ndarray:
    return frame.to_local(mesh.vertices)[:, 2]


@pytest.mark.parametrize("kind", ["square", "oblique"])
def test_every_solid_is_closed_and_the_part_is_one_open_shell(kind):
    _, _, tbt = synthetic_case(kind)
    for name in SOLIDS:
        mesh = getattr(tbt, name)
        assert mesh.is_watertight(), name
        assert mesh.volume() > 0, name
        assert len(tbt.solids[name].decompose()) == 1, name
    # open at the top: the cavity's surface joins the outside (one shell, no inner void),
    # and the part stays a sphere with a mouth (genus 0) like the lumen
    assert tbt.solids["part"].genus() == 0


def test_square_top_is_flush_and_the_disk_sits_on_the_trachea_axis():
    airway, frame, tbt = synthetic_case("square")
    axis = airway.tubes[0].direction
    p = tbt.params
    np.testing.assert_allclose(tbt.top_axis, axis, atol=1e-12)  # disk axis = trachea axis
    np.testing.assert_allclose(tbt.top_axis, frame.axis(2), atol=1e-12)
    assert tbt.top_trim_mm == pytest.approx(0.1, abs=1e-6)  # a square cut only loses the clearance
    np.testing.assert_allclose(tbt.top_point, airway.trachea_top - 0.1 * axis, atol=1e-5)
    assert tbt.top_radius_mm == pytest.approx(5.0, abs=1e-5)
    assert tbt.top_tilt_deg == pytest.approx(0.0, abs=1e-6)
    assert tbt.warnings == []
    h = frame.to_local(tbt.top_point)[2]
    # disk: 5 mm thick, top face in the cut plane, the polygon of the requested diameter
    z = _local_z(frame, tbt.disk)
    assert z.max() == pytest.approx(h, abs=1e-4) and z.min() == pytest.approx(h - p.disk_thickness_mm, abs=1e-4)
    n_side = int(np.sum(np.abs(z - h) < 1e-4))  # the top face is the rim polygon, no centre
    assert tbt.disk.volume() == pytest.approx(
        _ngon_area(p.disk_diameter_mm / 2, n_side) * p.disk_thickness_mm, rel=1e-5)
    radial = np.linalg.norm(np.cross(tbt.disk.vertices - tbt.top_point, axis), axis=1)
    assert radial.max() == pytest.approx(p.disk_diameter_mm / 2, abs=1e-4)
    # lumen, gross and disk share the flat top; the complete lumen rises loft_mm above it
    for name in ("lumen", "gross", "disk"):
        assert _local_z(frame, getattr(tbt, name)).max() == pytest.approx(h, abs=1e-4), name
    assert _local_z(frame, tbt.complete_lumen).max() == pytest.approx(h + p.loft_mm, abs=1e-4)
    np.testing.assert_allclose(tbt.loft_top, tbt.top_point + p.loft_mm * axis)


@pytest.mark.parametrize("kind", ["square", "oblique"])
def test_volumes_add_up(kind):
    _, frame, tbt = synthetic_case(kind)
    h = frame.to_local(tbt.top_point)[2]
    w2l = frame.world_to_local()[:3, :]
    section = tbt.solids["lumen"].transform(w2l).slice(h - 0.05).area()
    # complete lumen = cut lumen + the loft above the cut
    assert tbt.complete_lumen.volume() == pytest.approx(
        tbt.lumen.volume() + section * tbt.params.loft_mm, rel=1e-4)
    # part = gross − complete lumen, and the complete lumen inside the gross is the lumen
    assert tbt.part.volume() == pytest.approx(tbt.gross.volume() - tbt.lumen.volume(), rel=1e-4)
    # gross = offset ∪ disk below the cut: the disk is inside, the offset's lid is not
    gross_and_disk = (tbt.solids["gross"] + tbt.solids["disk"]).volume()
    assert gross_and_disk == pytest.approx(tbt.solids["gross"].volume(), rel=1e-9)
    assert tbt.gross.volume() < tbt.offset.volume() + tbt.disk.volume()
    below = tbt.solids["offset"].transform(w2l).trim_by_plane((0.0, 0.0, -1.0), -h)
    lid = tbt.offset.volume() - below.volume()
    assert lid > 0
    overlap = (below ^ tbt.solids["disk"].transform(w2l)).volume()
    assert tbt.gross.volume() == pytest.approx(below.volume() + tbt.disk.volume() - overlap, rel=1e-6)


def test_the_part_opens_through_the_disk():
    _, frame, tbt = synthetic_case("square")
    h = frame.to_local(tbt.top_point)[2]
    part = tbt.solids["part"].transform(frame.world_to_local()[:3, :])
    ring = part.slice(h - 0.5 * tbt.params.disk_thickness_mm)  # across the disk
    polys = ring.to_polygons()
    assert len(polys) == 2  # the disk's outline and the lumen's hole
    centre = frame.to_local(tbt.top_point)[:2]
    reach = [float(np.linalg.norm(np.asarray(q) - centre, axis=1).max()) for q in polys]
    inner, outer = (polys[0], polys[1]) if reach[0] < reach[1] else (polys[1], polys[0])
    assert min(reach) == pytest.approx(5.0, abs=0.01)  # the hole is the lumen (r 5)
    assert max(reach) == pytest.approx(tbt.params.disk_diameter_mm / 2, abs=0.01)
    assert ring.area() == pytest.approx(
        _ngon_area(tbt.params.disk_diameter_mm / 2, len(outer)) - _ngon_area(5.0, len(inner)), rel=1e-3)
    assert part.slice(h + 0.01).is_empty()  # nothing above the top
    # the mouth is the whole lumen section: a ray down the axis meets no silicone
    probe = m3d.Manifold.cylinder(tbt.params.disk_thickness_mm + 2, 4.5, 4.5, 32).translate(
        (float(centre[0]), float(centre[1]), h - tbt.params.disk_thickness_mm - 1))
    assert (part ^ probe).volume() == pytest.approx(0.0, abs=1e-6)


def test_oblique_cut_is_squared_below_its_lowest_point():
    airway = y_airway(top_tilt_deg=15)  # planar: the frame's +z is the trachea
    frame = fit_main_frame(airway.tree)
    tbt = build_tbt(airway.lumen, airway.tree, frame, FAST)
    # the lowest wall top is found per 10 deg sector: up to 0.02 mm high, within the clearance
    assert tbt.top_trim_mm == pytest.approx(2 * 5.0 * np.tan(np.radians(15)) + 0.1, abs=0.02)
    assert any("cut square" in w for w in tbt.warnings)
    h = frame.to_local(tbt.top_point)[2]
    section = tbt.solids["lumen"].transform(frame.world_to_local()[:3, :]).slice(h - 0.05)
    assert section.area() == pytest.approx(np.pi * 25.0, rel=2e-3)  # whole: a full circle
    on_axis = frame.to_local(airway.tubes[0].start)[:2]  # the disk is centred on the trachea
    np.testing.assert_allclose(frame.to_local(tbt.top_point)[:2], on_axis, atol=1e-3)


def test_offset_is_the_wall_away_from_the_lumen():
    airway, frame, tbt = synthetic_case("oblique")
    pts = facet_points(tbt.offset)  # every facet, not only the vertices: the chords are what strays
    h = frame.to_local(tbt.top_point)[2]
    side = frame.to_local(pts)[:, 2] < h - 3.0  # away from the offset's lid over the cut
    assert side.sum() > 0.8 * len(pts)
    d = _capsule_distance(pts[side], airway.tubes)
    # +/- 0.05 mm offset, + the 96-gon's deviation from the true circle (<= 0.003 mm)
    assert np.abs(d - tbt.wall.wall_mm).max() < 0.055


def test_disk_too_small_and_bad_parameters_are_refused():
    airway, frame, _ = synthetic_case("square")
    with pytest.raises(InputError, match="disk"):
        build_tbt(airway.lumen, airway.tree, frame, TBTParams(disk_diameter_mm=13.0))  # OD is 14
    with pytest.raises(InputError, match="wall_mm"):
        build_tbt(airway.lumen, airway.tree, frame, TBTParams(), WallParams(wall_mm=-1.0))
    with pytest.raises(InputError, match="offset_voxel_mm"):
        build_tbt(airway.lumen, airway.tree, frame, TBTParams(offset_voxel_mm=0.0))


@pytest.mark.shared_data
def test_lidc_child_size():
    lumen, tree, frame, tbt = lidc_case()
    for name in SOLIDS:
        assert getattr(tbt, name).is_watertight(), name
        assert len(tbt.solids[name].decompose()) == 1, name
    assert tbt.solids["part"].genus() == 0  # open at the top
    # the CT's top slice cuts the trachea obliquely: squared 2-4 mm lower, with a warning
    assert 2.0 < tbt.top_trim_mm < 4.0
    assert any("cut square" in w for w in tbt.warnings)
    h = frame.to_local(tbt.top_point)[2]
    for name in ("lumen", "gross", "disk"):
        assert _local_z(frame, getattr(tbt, name)).max() == pytest.approx(h, abs=1e-3), name
    np.testing.assert_allclose(tbt.top_axis, frame.axis(2), atol=1e-12)
    assert tbt.part.volume() == pytest.approx(tbt.gross.volume() - tbt.lumen.volume(), rel=1e-4)
    # child-size trachea: radius ~4-6 mm at the top, the 30 mm disk covers it with walls
    assert 4.0 < tbt.top_radius_mm < 6.5
    assert tbt.lumen.volume() < lumen.volume()
