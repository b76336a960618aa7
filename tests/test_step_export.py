"""STEP export with the venv's OCCT 7.9: every file reads back with OCCT, named, one solid per
part (and all of them in assembly.step), each with the STL's volume; the B-rep kind merges
coplanar facets into planar faces."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.io.step_brep import faceted_solid
from moldtools.core.io.step_write import count_shapes, export_step, read_step, solid_volume

# where a scanner puts a patient: float32 steps of ~1e-4 mm, the case the tolerances are for
FAR = (1400.0, -518.0, 1134.0)


def _solids() -> dict[str, TriMesh]:
    """A planar-faced part with a square hole (refined: many coplanar facets on each face), a
    curved part, and a 'core' far from the origin."""
    holed = (m3d.Manifold.cube((30.0, 20.0, 10.0)) - m3d.Manifold.cube((6.0, 6.0, 30.0)).translate((12.0, 7.0, -5.0)))
    sphere = m3d.Manifold.sphere(6.0, 48).translate((50.0, 0.0, 0.0))
    core = m3d.Manifold.cylinder(40.0, 4.0, 4.0, 64).translate(FAR)
    return {"A1": TriMesh.from_manifold(holed.refine(6)), "B1": TriMesh.from_manifold(sphere),
            "core": TriMesh.from_manifold(core)}


def _write_stls(tmp_path, solids):
    files = {}
    for name, mesh in solids.items():
        files[name] = tmp_path / (f"{name}.stl" if name == "core" else f"part_{name}.stl")
        write_stl(files[name], mesh)
    return files


@pytest.mark.parametrize("kind", ["tessellated", "brep"])
def test_every_step_file_reads_back_with_the_stl_volume(tmp_path, kind):
    solids = _solids()
    stls = _write_stls(tmp_path, solids)
    written = export_step(tmp_path, stls, solids, kind)
    assert sorted(p.name for p in tmp_path.glob("*.step")) == ["assembly.step", "core.step", "part_A1.step",
                                                                "part_B1.step"]
    for name in solids:
        back = read_step(tmp_path / written[name].path.name)
        assert list(back) == [name]  # one solid, named as the part
        stl_volume = read_mesh(stls[name]).volume()
        assert solid_volume(back[name]) == pytest.approx(stl_volume, rel=1e-3), name
    assembly = read_step(tmp_path / "assembly.step")
    assert sorted(assembly) == sorted(solids)  # parts + core, each one named solid
    for name, shape in assembly.items():
        assert solid_volume(shape) == pytest.approx(read_mesh(stls[name]).volume(), rel=1e-3), name
    text = (tmp_path / "part_B1.step").read_text()
    if kind == "tessellated":
        assert "AP242_MANAGED_MODEL_BASED_3D_ENGINEERING" in text and "TRIANGULATED_FACE" in text
        assert "ADVANCED_FACE" not in text
    else:
        assert "AUTOMOTIVE_DESIGN" in text and "ADVANCED_FACE" in text and "TRIANGULATED_FACE" not in text
    assert written["assembly"].to_dict()["solids"] == 3


def test_brep_merges_coplanar_facets_into_planar_faces():
    solids = _solids()
    holed = solids["A1"]
    # a box with a square hole through it has 10 planar faces (6 outside, 4 in the hole),
    # however many triangles the refinement put on them
    assert holed.n_faces > 500
    assert count_shapes(faceted_solid(holed, "A1"), "FACE") == 10
    # the same far from the origin, as float32 corners: still 10
    far = TriMesh((holed.vertices + FAR).astype(np.float32).astype(float), holed.faces)
    solid = faceted_solid(far, "A1 far")
    assert count_shapes(solid, "FACE") == 10
    assert solid_volume(solid) == pytest.approx(far.volume(), rel=1e-6)
    # a curved surface keeps one face per triangle (nothing there is coplanar)
    sphere = solids["B1"]
    assert count_shapes(faceted_solid(sphere, "B1"), "FACE") == sphere.n_faces


def test_the_process_wide_step_settings_are_left_as_they_were(tmp_path):
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Controller

    STEPControl_Controller.Init_s()
    before = Interface_Static.CVal_s("write.step.schema"), Interface_Static.IVal_s("write.step.tessellated")
    solids = {"B1": _solids()["B1"]}
    export_step(tmp_path, _write_stls(tmp_path, solids), solids, "tessellated")
    assert (Interface_Static.CVal_s("write.step.schema"), Interface_Static.IVal_s("write.step.tessellated")) == before


def test_an_unknown_kind_is_refused(tmp_path):
    with pytest.raises(InputError, match="STEP kind 'iges'"):
        export_step(tmp_path, {}, {}, "iges")
