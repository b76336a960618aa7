"""Main body (paper 3.2.2, 4.2) and the core plate's gross shape (paper 3.4)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from test_tbt_shapes import FAST, lidc_case, sample_tree, synthetic_case

from moldtools.core.steps.s04_main_body import BodyParams, build_main_body
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.steps.s02_main_plane import fit_main_frame
from moldtools.core.sample import SampleParams, make_sample
from moldtools.core.steps.s03_tbt_part import TBTResult, build_tbt


def _check_body(frame, tbt: TBTResult, params: BodyParams = BodyParams()) -> None:
    body = build_main_body(tbt, frame, params)
    lo, hi = body.local_min, body.local_max
    h = frame.to_local(tbt.top_point)[2]  # the disk's top face

    # the box is axis-aligned in the main frame, with the reported bounds, its twelve edges
    # chamfered at 45 deg: its corners are those of its six faces, each inset by the chamfer
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    c = params.chamfer_mm
    inward = np.where(corners == lo, 1.0, -1.0) * c
    expected_corners = np.vstack([corners + (1.0 - np.eye(3)[k]) * inward for k in range(3)]) if c else corners
    box_local = frame.to_local(body.box.vertices)
    assert len(box_local) == len(expected_corners) == (24 if c else 8)
    assert np.abs(box_local[:, None, :] - expected_corners[None]).sum(axis=2).min(axis=1).max() < 1e-4
    assert body.box.volume() == pytest.approx(ConvexHull(expected_corners).volume, rel=1e-9)
    assert np.allclose(box_local.min(axis=0), lo, atol=1e-4) and np.allclose(box_local.max(axis=0), hi, atol=1e-4)
    # it encloses the gross shape (offset lumen + disk, not just the centerline) by the
    # margin on five sides; the top is the disk top + the plate
    g = frame.to_local(tbt.gross.vertices)
    assert (g.min(axis=0) - lo).min() == pytest.approx(params.margin_mm, abs=1e-4)
    assert (hi[:2] - g.max(axis=0)[:2]).min() == pytest.approx(params.margin_mm, abs=1e-4)
    assert hi[2] - g[:, 2].max() == pytest.approx(params.plate_thickness_mm, abs=1e-4)
    assert hi[2] == pytest.approx(h + params.plate_thickness_mm, abs=1e-9)
    assert (frame.to_local(tbt.part.vertices).min(axis=0) - lo).min() >= params.margin_mm - 1e-4

    # the plate: the upper face inset on every side, extruded down to the disk top (+/- 1 um)
    p = frame.to_local(body.plate_gross.vertices)
    np.testing.assert_allclose(p.min(axis=0), [lo[0] + params.plate_inset_mm, lo[1] + params.plate_inset_mm,
                                               h - 1e-3], atol=1e-4)
    np.testing.assert_allclose(p.max(axis=0), [hi[0] - params.plate_inset_mm, hi[1] - params.plate_inset_mm,
                                               hi[2] + 1e-3], atol=1e-4)

    # body = box − plate − gross, every solid closed, the body one shell: the cavity opens
    # into the plate pocket (no film of mold left over the disk top)
    for mesh in (body.box, body.plate_gross, body.body):
        assert mesh.is_watertight()
    expected = body.box.volume() - body.plate_gross.volume() - tbt.gross.volume()
    assert body.body.volume() == pytest.approx(expected, rel=1e-4)
    assert len(body.solids["body"].decompose()) == 1
    assert body.solids["body"].genus() == tbt.solids["part"].genus()

    # the core (complete lumen ∪ plate) is one piece: the loft runs loft_mm into the plate
    core = tbt.solids["complete_lumen"] + body.solids["plate_gross"]
    assert len(core.decompose()) == 1
    loft_in_plate = tbt.complete_lumen.volume() - tbt.lumen.volume()
    assert core.volume() == pytest.approx(
        tbt.complete_lumen.volume() + body.plate_gross.volume() - loft_in_plate, rel=1e-4)


@pytest.mark.parametrize("kind", ["square", "oblique"])
def test_synthetic_body(kind):
    _, frame, tbt = synthetic_case(kind)
    _check_body(frame, tbt)


def test_other_margins_and_plate():
    _, frame, tbt = synthetic_case("square")
    _check_body(frame, tbt, BodyParams(margin_mm=8.0, plate_thickness_mm=6.0, plate_inset_mm=3.0))
    _check_body(frame, tbt, BodyParams(chamfer_mm=0.0))  # sharp edges
    _check_body(frame, tbt, BodyParams(chamfer_mm=2.0))


def test_a_chamfer_the_margin_or_inset_cannot_hold_is_refused():
    _, frame, tbt = synthetic_case("square")
    for bad in (-0.5, 5.0, float("nan")):
        with pytest.raises(InputError, match="chamfer_mm"):
            build_main_body(tbt, frame, BodyParams(chamfer_mm=bad))


def test_plate_inset_beyond_the_opening_is_refused():
    _, frame, tbt = synthetic_case("square")
    # an inset wider than the margin leaves the trachea's opening (or all) uncovered
    with pytest.raises(InputError, match="plate"):
        build_main_body(tbt, frame, BodyParams(plate_inset_mm=25.0))
    with pytest.raises(InputError, match="margin_mm"):
        build_main_body(tbt, frame, BodyParams(margin_mm=0.0))


def test_a_tbt_from_another_frame_is_refused():
    _, _, tbt = synthetic_case("oblique")
    moved = fit_main_frame(synthetic_case("square")[0].tree)  # posed differently: another +z
    with pytest.raises(GeometryError, match="another main frame"):
        build_main_body(tbt, moved, BodyParams())


@pytest.mark.slow
def test_sample_tbt_and_body():
    # the built-in sample (reduced to 40k triangles): its square top cut, the part, the body
    sample = make_sample(SampleParams(seed=0, target_triangles=40_000))
    tree = sample_tree(sample.truth)
    frame = fit_main_frame(tree)
    tbt = build_tbt(sample.lumen, tree, frame, FAST)
    assert tbt.top_trim_mm < 1.0  # cut square to the trachea, ~2 deg off the frame's +z
    assert tbt.warnings == []
    for name in ("lumen", "offset", "gross", "complete_lumen", "part"):
        assert getattr(tbt, name).is_watertight(), name
        assert len(tbt.solids[name].decompose()) == 1, name
    assert tbt.solids["part"].genus() == 0
    assert tbt.part.volume() == pytest.approx(tbt.gross.volume() - tbt.lumen.volume(), rel=1e-4)
    _check_body(frame, tbt)


@pytest.mark.slow
@pytest.mark.shared_data
def test_lidc_child_size_body():
    _, _, frame, tbt = lidc_case()
    _check_body(frame, tbt)
