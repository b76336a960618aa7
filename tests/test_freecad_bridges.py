"""Mesh and B-rep bridges, run in real freecadcmd (App side, venv packages via Init.py)."""

from __future__ import annotations

import math

import pytest

from conftest import LIDC
from fc.freecad_process import REPO, run_freecad

pytestmark = pytest.mark.freecad


@pytest.fixture(scope="module")
def bridges(tmp_path_factory):
    return run_freecad("app_bridges.py", {"lumen": str(LIDC / "LIDC0066_airway_gen0-4_mm.stl")},
                       tmp_path_factory.mktemp("fc-bridges")).result


@pytest.mark.shared_data
def test_venv_packages_first_in_freecadcmd(bridges):
    venv = str(REPO / ".venv" / "lib")
    assert tuple(int(x) for x in bridges["numpy_version"].split(".")[:2]) >= (2, 0)
    for key in ("numpy_file", "scipy_file", "manifold3d_file"):
        assert bridges[key].startswith(venv), (key, bridges[key])
    assert bridges["sys_path_head"][0].startswith(venv)


@pytest.mark.parametrize("name", ["lidc", "sphere"])
@pytest.mark.shared_data
def test_trimesh_mesh_round_trip(bridges, name):
    r = bridges[name]
    assert r["fc_facets"] == r["triangles"] == r["back_faces"]
    assert r["fc_solid"] and not r["fc_nonmanifold"] and r["back_watertight"]
    # STL carries float32: volumes agree to float32 precision, orientation kept (positive)
    assert r["fc_volume"] == pytest.approx(r["volume"], rel=1e-4)
    assert r["back_volume"] == pytest.approx(r["volume"], rel=1e-5)
    assert r["max_vertex_error"] is not None and r["max_vertex_error"] < 1e-4


@pytest.mark.shared_data
def test_sphere_is_200k_triangles(bridges):
    assert 190_000 < bridges["sphere"]["triangles"] < 210_000


@pytest.mark.shared_data
def test_cadquery_to_part(bridges):
    p = bridges["plate"]
    expected = 40 * 30 * 5 - math.pi * 3**2 * 5 - 4 * (4 - math.pi) * 5  # box - hole - 4 fillet corners
    assert p["part_valid"] and p["part_solids"] == 1
    assert p["part_faces"] == p["cq_faces"]
    assert p["part_volume"] == pytest.approx(p["cq_volume"], rel=1e-9)
    assert p["part_volume"] == pytest.approx(expected, rel=1e-6)


@pytest.mark.shared_data
def test_part_to_cadquery(bridges):
    c = bridges["cylinder"]
    assert c["cq_valid"] and c["cq_type"] == "Solid"
    assert c["cq_volume"] == pytest.approx(math.pi * 9 * 10, rel=1e-9)
    assert c["part_volume"] == pytest.approx(c["cq_volume"], rel=1e-12)
