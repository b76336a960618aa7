"""report.json["materials"]: silicone volume, mass and amount to mix from the cast, the core's
volume, each printed solid's box and whether it fits the Fortus 450mc."""

from __future__ import annotations

import manifold3d as m3d
import pytest

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.materials import MaterialsParams, fits_envelope, materials_report

FORTUS = (406.0, 355.0, 406.0)


def _box(x: float, y: float, z: float, at=(0.0, 0.0, 0.0)) -> TriMesh:
    return TriMesh.from_manifold(m3d.Manifold.cube((x, y, z)).translate(at))


@pytest.mark.parametrize("size, fits", [
    ((400.0, 400.0, 300.0), True),   # 400 deep does not fit y (355), but laid on its side it does
    ((300.0, 406.0, 406.0), True),   # exactly the envelope, turned
    ((360.0, 360.0, 360.0), False),  # no side fits the 355 axis
    ((10.0, 10.0, 410.0), False),    # longer than the envelope's longest side
])
def test_a_box_fits_in_some_axis_aligned_orientation(size, fits):
    assert fits_envelope(size, FORTUS) is fits


def test_materials_are_the_cast_times_the_density_plus_the_excess():
    cast = TriMesh.from_manifold(m3d.Manifold.sphere(15.0, 64))  # ~14 cm3 of silicone
    core = _box(10.0, 20.0, 30.0)
    parts = {"A1": _box(50.0, 40.0, 30.0, at=(-500.0, 200.0, 900.0)), "B1": _box(400.0, 400.0, 300.0)}
    params = MaterialsParams(silicone_density_g_cm3=1.12, mix_excess_percent=25.0)
    m = materials_report(cast, core, parts, params)
    s = m["silicone"]
    assert s["volume_mm3"] == pytest.approx(cast.volume(), abs=1e-3)
    assert s["mass_g"] == pytest.approx(cast.volume() / 1000 * 1.12, abs=1e-3)
    assert s["to_mix_g"] == pytest.approx(cast.volume() / 1000 * 1.12 * 1.25, abs=1e-3)
    assert m["core"]["volume_mm3"] == pytest.approx(6000.0, abs=1e-3)
    assert m["mold_parts"] == {"count": 2, "volume_mm3": pytest.approx(50 * 40 * 30 + 400 * 400 * 300, abs=1e-2)}
    boxes = {b["name"]: b for b in m["solids"]}
    assert sorted(boxes) == ["A1", "B1", "core"]
    assert boxes["A1"]["bbox_min_mm"] == [-500.0, 200.0, 900.0] and boxes["A1"]["size_mm"] == [50.0, 40.0, 30.0]
    assert all(b["fits_printer"] for b in boxes.values()) and m["printer"]["all_fit"]
    too_big = materials_report(cast, core, {"A1": _box(360.0, 360.0, 360.0)}, params)
    assert not too_big["printer"]["all_fit"]
    assert [b["fits_printer"] for b in too_big["solids"]] == [False, True]


@pytest.mark.parametrize("change", [{"silicone_density_g_cm3": 0.0}, {"mix_excess_percent": -5.0},
                                    {"silicone_density_g_cm3": float("nan")}, {"printer_envelope_mm": (406.0, 355.0)},
                                    {"printer_envelope_mm": (406.0, -1.0, 406.0)}])
def test_nonsense_materials_parameters_are_refused(change):
    with pytest.raises(InputError, match="materials parameter"):
        MaterialsParams(**change).validate()
