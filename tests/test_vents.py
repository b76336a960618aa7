"""Vents (paper 3.3.2): the trapped air of the sample's cast before and after the vents, the
vented mold parts and core as solids, each vent open from its pocket to the outside; and a
vent that cannot go straight up takes a tilted route that stays clear.

The sample (seed 0, 60k-triangle lumen) is designed up to the vents step once for the module.
"""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.case import load_case
from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.distance import across_frame
from moldtools.core.geometry.fill import trapped_air, voxelize
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import as_written
from moldtools.core.pipeline import run_steps
from moldtools.core.sample import SampleParams, write_sample
from moldtools.core.steps.s14_vents import VentParams, clear_routes

R = 3.0


def _tube(a, b, r: float = R) -> m3d.Manifold:
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    rot = across_frame(d / np.linalg.norm(d))
    return m3d.Manifold.cylinder(float(np.linalg.norm(d)), r, r, 96).transform(np.hstack([rot.T, a[:, None]]))


def _channel(start, d, length, r, skip: float = 0.0) -> m3d.Manifold:
    """The vent's cylinder from `skip` along it to its end, radius r."""
    return _tube(np.asarray(start) + skip * np.asarray(d), np.asarray(start) + length * np.asarray(d), r)


def test_a_vent_blocked_straight_up_takes_a_tilted_route_that_stays_clear():
    up = np.array([0.0, 0.0, 1.0])
    # an upward blind end (top at z = 40) with another branch's cast running across 8 mm above it
    cast = _tube((0, 0, 0), (0, 0, 60)) + _tube((0, 0, 10), (20, 0, 10)) + _tube((20, 0, 10), (20, 0, 40))
    across = _tube((20, -30, 48), (20, 30, 48))
    grid = voxelize(TriMesh.from_manifold(cast), up, 0.5)
    pocket = trapped_air(grid, grid.above(60.0)).pockets[0]
    params = VentParams()
    exit_mm = lambda start, d: 40.0  # noqa: E731  (out of a mold whose top is ~40 mm above)
    free = next(clear_routes(pocket.top, up, cast, exit_mm, grid.voxel_mm, params))
    assert free[0] == 0.0  # nothing above: straight up
    tilt, d, start, length = next(clear_routes(pocket.top, up, cast + across, exit_mm, grid.voxel_mm, params))
    assert 0.0 < tilt <= params.max_tilt_deg and d @ up == pytest.approx(math.cos(math.radians(tilt)))
    # the route, past its way out of the pocket's ceiling, keeps min_wall_mm from all cast
    # (a real boolean with a cylinder min_wall_mm wider than the vent)
    r = params.diameter_mm / 2 + params.min_wall_mm
    assert (_channel(start, d, length, r, skip=2.0 + r) ^ (cast + across)).volume() == 0.0
    # walled in above within every tilt tried, there is no route (the step warns, keeps the air)
    lid = m3d.Manifold.cube((200.0, 200.0, 4.0), center=True).translate((20.0, 0.0, 47.0))
    assert next(clear_routes(pocket.top, up, cast + lid, exit_mm, grid.voxel_mm, params), None) is None
    # and it opens the pocket: as an opening, it leaves no air trapped
    vented = trapped_air(grid, grid.above(60.0) | grid.near_segments(start, start + length * d, grid.voxel_mm))
    assert vented.trapped_mm3 == 0.0


@pytest.fixture(scope="module")
def vented(tmp_path_factory):
    files = write_sample(tmp_path_factory.mktemp("vents"), SampleParams(seed=0, target_triangles=60_000))
    case = load_case(files["lumen.stl"], files["centerline.csv"])
    steps, _ = run_steps(case, DesignParams(), until="vents")
    return steps


@pytest.mark.slow
def test_the_sample_traps_air_that_the_vents_release(vented):
    report, tbt = vented["vents"].report, vented["pulls"].tbt
    up = report.casting_up
    assert np.isclose(np.linalg.norm(up), 1.0) and np.allclose(up, tbt.top_axis)
    # up points from the tree to the disk
    assert (tbt.top_point - tbt.lumen.vertices.mean(axis=0)) @ up > 0
    # upward blind ends and crotches trap air; every pocket gets a vent, and none is left
    assert report.before.trapped_mm3 > 0 and report.before.pockets
    assert len(report.vents) >= len(report.before.pockets)
    assert report.after.trapped_mm3 == 0.0 and not report.after.pockets
    d = report.to_dict()
    assert d["trapped_air_mm3"] == {"before": round(report.before.trapped_mm3, 3), "after": 0.0}
    assert len(d["vents"]) == len(report.vents) and all(v["parts"] for v in d["vents"])
    # each crossed mold part's pull against the vent's axis (the sprue it slides off or shears)
    pulls = {p.name: p.pull.direction for p in vented["pulls"].parts}
    for v in report.vents:
        assert set(v.pull_angle_deg) == set(v.parts) - {"core"}
        for name, angle in v.pull_angle_deg.items():
            assert angle == pytest.approx(math.degrees(math.acos(np.clip(v.direction @ pulls[name], -1, 1))), abs=1e-6)


@pytest.mark.slow
def test_vented_parts_and_core_are_one_watertight_solid_each(vented):
    step, pulls = vented["vents"], vented["pulls"]
    report = step.report
    crossed = {name for v in report.vents for name in v.parts}
    channels = sum(math.pi * (v.diameter_mm / 2) ** 2 * v.length_mm for v in report.vents)
    before = {p.name: p.mesh for p in pulls.parts}
    for part in step.pulls.parts:
        if part.name not in crossed:
            assert part.mesh is before[part.name]
            continue
        lost = before[part.name].volume() - part.mesh.volume()
        assert 0.0 < lost <= channels, part.name
        assert part.mesh.is_watertight() and as_written(part.mesh).is_watertight(), part.name
        assert len(part.mesh.to_manifold().decompose()) == 1, part.name
    core = step.core.core
    assert "core" in crossed  # the plate covers the top: every vent that goes up crosses it
    assert core.is_watertight() and as_written(core).is_watertight() and len(core.to_manifold().decompose()) == 1
    lumen = pulls.tbt.solids["lumen"]
    assert (lumen - core.to_manifold()).volume() <= 1e-6 * lumen.volume()
    # the parts and the cavity still fill the body less the channels
    assert step.body.body.volume() < vented["body"].body.volume()


@pytest.mark.slow
def test_each_vent_runs_clear_from_its_pocket_to_the_outside(vented):
    step = vented["vents"]
    frame, body, tbt = vented["frame"], vented["body"], vented["pulls"].tbt
    cast = tbt.solids["gross"] + tbt.solids["complete_lumen"]
    mold = m3d.Manifold.batch_boolean([p.mesh.to_manifold() for p in step.pulls.parts] + [step.core.core.to_manifold()],
                                      m3d.OpType.Add)
    wall = DesignParams().wall.wall_mm
    for vent in step.report.vents:
        r = vent.diameter_mm / 2
        # the end is out of the mold's box
        end = frame.to_local(vent.end)
        assert np.any(end > body.local_max) or np.any(end < body.local_min)
        assert vent.direction @ step.report.casting_up >= math.cos(math.radians(VentParams().max_tilt_deg)) - 1e-9
        # its start is in the cast space (the pocket), past the wall it is in no cast space
        assert (cast ^ _tube(vent.start, vent.start + 0.01 * vent.direction, 0.05)).volume() > 0
        assert (_channel(vent.start, vent.direction, vent.length_mm, r, skip=wall + r) ^ cast).volume() == 0.0
        # and no mold is left in it, from the pocket to the outside: the channel is open
        open_channel = _channel(vent.start, vent.direction, vent.length_mm, r - 0.05)
        assert (open_channel ^ mold).volume() < 1e-6
