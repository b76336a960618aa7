"""Mesh readers: every format reads the real LIDC0066 surfaces identically; broken,
truncated, empty and oversized files get an InputError naming the file and the fix."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from conftest import LIDC, SHARED
from moldtools.core.errors import InputError
from moldtools.core.io import mesh_io
from moldtools.core.io.mesh_io import read_mesh, weld_vertices, write_stl
from moldtools.core.geometry.mesh import TriMesh

GEN04 = LIDC / "LIDC0066_airway_gen0-4_mm.stl"
FULL = LIDC / "LIDC0066_airway_full_mm.stl"
OPEN_CM = SHARED / "data" / "bad" / "trachea_patch_open_cm.stl.gz"


# --- writers of the other formats (test fixtures, independent of the readers) ----------------


def write_ascii_stl(path: Path, mesh: TriMesh, solid: str = "lumen 1") -> None:
    """ASCII STL with repr() coordinates (exact round trip), CRLF line ends, mixed indentation."""
    n = mesh.face_normals().tolist()
    with open(path, "w", newline="\r\n") as fh:
        fh.write(f"solid {solid}\n")
        for normal, tri in zip(n, mesh.triangles.tolist()):
            fh.write("  facet normal %r %r %r\n    outer loop\n" % tuple(normal))
            for v in tri:
                fh.write("\tvertex %r %r %r\n" % tuple(v))
            fh.write("    endloop\n  endfacet\n")
        fh.write(f"endsolid {solid}\n")


def write_obj(path: Path, mesh: TriMesh) -> None:
    """OBJ with vt/vn lines and 'f v/vt/vn' corners; the second half of the faces uses
    negative (relative) indices, written after all vertices."""
    nv = len(mesh.vertices)
    lines = ["# test OBJ", "o lumen"]
    lines += ["v %r %r %r" % tuple(v) for v in mesh.vertices.tolist()]
    lines += ["vt 0.5 0.5", "vn 0 0 1"]
    half = mesh.n_faces // 2
    for k, f in enumerate(mesh.faces):
        if k < half:
            lines.append("f " + " ".join(f"{i + 1}/1/1" for i in f))
        else:
            lines.append("f " + " ".join(f"{i - nv}//1" for i in f))
    path.write_text("\n".join(lines) + "\n")


def write_ply(path: Path, mesh: TriMesh, fmt: str, vtype: str = "float", ctype: str = "uchar",
              itype: str = "int") -> None:
    """PLY with an extra vertex property and an extra element before the faces."""
    code = {"float": "f4", "double": "f8", "uchar": "u1", "int": "i4", "uint": "u4", "ushort": "u2"}
    header = ["ply", f"format {fmt} 1.0", "comment written by the test",
              f"element vertex {len(mesh.vertices)}", f"property {vtype} x", f"property {vtype} y",
              f"property {vtype} z", "property uchar quality",
              "element material 1", "property uchar red",
              f"element face {mesh.n_faces}", f"property list {ctype} {itype} vertex_indices", "end_header"]
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode())
        if fmt == "ascii":
            body = [("%r %r %r 7" % tuple(v)) for v in mesh.vertices.tolist()] + ["200"]
            body += [f"3 {a} {b} {c}" for a, b, c in mesh.faces]
            fh.write(("\n".join(body) + "\n").encode())
            return
        e = "<" if fmt == "binary_little_endian" else ">"
        vd = np.dtype([("xyz", e + code[vtype], 3), ("q", "u1")])
        vr = np.zeros(len(mesh.vertices), vd)
        vr["xyz"] = mesh.vertices
        fd = np.dtype([("n", e + code[ctype]), ("i", e + code[itype], 3)])
        fr = np.zeros(mesh.n_faces, fd)
        fr["n"], fr["i"] = 3, mesh.faces
        fh.write(vr.tobytes() + b"\xc8" + fr.tobytes())


def canonical(mesh: TriMesh) -> np.ndarray:
    """Triangles as sorted rows, each rotated to start at its smallest corner (keeps winding)."""
    t, v = mesh.triangles, mesh.vertices
    rank = np.empty(len(v), dtype=np.int64)
    rank[np.lexsort((v[:, 2], v[:, 1], v[:, 0]))] = np.arange(len(v))
    first = np.argmin(rank[mesh.faces], axis=1)
    rolled = np.stack([t[np.arange(len(t)), (first + k) % 3] for k in range(3)], axis=1).reshape(-1, 9)
    return rolled[np.lexsort(rolled.T[::-1])]


@pytest.fixture(scope="module")
def gen04() -> TriMesh:
    return read_mesh(GEN04)


# --- the real files -------------------------------------------------------------------------


@pytest.mark.shared_data
def test_lidc_binary_stl_figures(gen04):
    assert gen04.n_faces == 44_316
    assert len(gen04.vertices) == 22_160  # closed genus 0: V = F/2 + 2
    assert gen04.is_watertight()
    assert gen04.volume() == pytest.approx(57_010, rel=2e-3)
    ext = gen04.bbox()[1] - gen04.bbox()[0]
    np.testing.assert_allclose(ext, [102.6, 91.5, 215.5], atol=0.1)
    full = read_mesh(FULL)
    assert full.n_faces == 59_364 and full.is_watertight()
    assert full.volume() == pytest.approx(61_970, rel=2e-3)


@pytest.mark.shared_data
def test_real_ascii_stl_gz_in_cm():
    mesh = read_mesh(OPEN_CM)
    assert mesh.n_faces == 11_491
    ext = mesh.bbox()[1] - mesh.bbox()[0]
    assert 8.0 < ext.max() < 10.0  # centimetres: a trachea ~9 cm long
    assert not mesh.is_watertight()


# --- every format reads the same surface ----------------------------------------------------


@pytest.mark.parametrize(
    "name, writer",
    [
        ("ascii.stl", write_ascii_stl),
        ("mesh.obj", write_obj),
        ("ascii.ply", lambda p, m: write_ply(p, m, "ascii")),
        ("le.ply", lambda p, m: write_ply(p, m, "binary_little_endian", "float", "uchar", "int")),
        ("be.ply", lambda p, m: write_ply(p, m, "binary_big_endian", "double", "int", "uint")),
        ("binary.stl.gz", None),
    ],
)
@pytest.mark.shared_data
def test_formats_read_identically(tmp_path, gen04, name, writer):
    path = tmp_path / name
    if writer is None:
        write_stl(tmp_path / "b.stl", gen04)
        path.write_bytes(gzip.compress((tmp_path / "b.stl").read_bytes()))
    else:
        writer(path, gen04)
    mesh = read_mesh(path)
    assert mesh.n_faces == gen04.n_faces
    assert len(mesh.vertices) == len(gen04.vertices)
    np.testing.assert_array_equal(canonical(mesh), canonical(gen04))


@pytest.mark.shared_data
def test_binary_stl_whose_header_starts_with_solid(tmp_path, gen04):
    path = tmp_path / "solid_header.stl"
    write_stl(path, gen04, name="solid lumen exported by a CAD tool")
    assert path.read_bytes()[:5] == b"solid"
    mesh = read_mesh(path)
    np.testing.assert_array_equal(canonical(mesh), canonical(gen04))


def test_obj_polygons_fan_triangulated(tmp_path):
    """A 40 mm cube of six quads (one written as a pentagon with a collinear extra corner)."""
    s = 40.0
    v = [(0, 0, 0), (s, 0, 0), (s, s, 0), (0, s, 0), (0, 0, s), (s, 0, s), (s, s, s), (0, s, s), (s / 2, 0, 0)]
    quads = ["1 4 3 2 9", "5 6 7 8", "1 9 2 6 5", "2 3 7 6", "3 4 8 7", "4 1 5 8"]
    text = "\n".join(["v %g %g %g" % p for p in v] + ["g cube", "usemtl x"] + [f"f {q}" for q in quads])
    (tmp_path / "cube.obj").write_text(text)
    mesh = read_mesh(tmp_path / "cube.obj")
    assert mesh.n_faces == 3 + 2 + 3 + 2 + 2 + 2
    assert mesh.volume() == pytest.approx(s**3)


def test_ply_quads_and_mixed_polygons(tmp_path):
    """Binary PLY with all quads (fixed layout) and with mixed triangles/quads (record walk)."""
    s = 30.0
    v = np.array([(0, 0, 0), (s, 0, 0), (s, s, 0), (0, s, 0), (0, 0, s), (s, 0, s), (s, s, s), (0, s, s)], float)
    quads = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    for name, polys in (("quads", quads), ("mixed", quads[:-1] + [[3, 0, 4], [3, 4, 7]])):
        header = (f"ply\nformat binary_big_endian 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
                  f"property float z\nelement face {len(polys)}\nproperty list uchar int vertex_indices\nend_header\n")
        body = v.astype(">f4").tobytes()
        for p in polys:
            body += np.uint8(len(p)).tobytes() + np.asarray(p, ">i4").tobytes()
        (tmp_path / f"{name}.ply").write_bytes(header.encode() + body)
        mesh = read_mesh(tmp_path / f"{name}.ply")
        assert mesh.n_faces == 12
        assert mesh.is_watertight()
        assert mesh.volume() == pytest.approx(s**3)


def test_weld_merges_exact_duplicates_only():
    v = np.array([[0, 0, 0], [1, 0, 0], [-0.0, 0, 0], [1, 0, 1e-12]], float)
    mesh = weld_vertices(TriMesh(v, [[0, 1, 3], [2, 3, 1]]))
    assert len(mesh.vertices) == 3  # -0.0 == 0.0 merged; 1e-12 apart kept
    assert mesh.faces[0, 0] == mesh.faces[1, 0]


# --- bad files --------------------------------------------------------------------------------


def _error(path: Path) -> str:
    with pytest.raises(InputError) as exc:
        read_mesh(path)
    msg = exc.value.message()
    assert str(path) in msg and exc.value.fix
    return msg


@pytest.mark.shared_data
def test_truncated_binary_stl(tmp_path):
    data = GEN04.read_bytes()
    (tmp_path / "cut.stl").write_bytes(data[: 84 + 50 * 1000 + 17])
    msg = _error(tmp_path / "cut.stl")
    assert "truncated" in msg and "44,316" in msg and "1,000" in msg


@pytest.mark.shared_data
def test_truncated_ascii_stl_and_gzip(tmp_path, gen04):
    write_ascii_stl(tmp_path / "a.stl", TriMesh(gen04.vertices, gen04.faces[:100]))
    text = (tmp_path / "a.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(text[: len(text) // 2])
    assert "truncated" in _error(tmp_path / "cut.stl")
    gz = OPEN_CM.read_bytes()
    (tmp_path / "cut.stl.gz").write_bytes(gz[: len(gz) // 2])
    assert "gzip" in _error(tmp_path / "cut.stl.gz")


@pytest.mark.shared_data
def test_empty_and_broken_files(tmp_path):
    (tmp_path / "empty.stl").write_bytes(b"")
    assert "empty" in _error(tmp_path / "empty.stl")
    (tmp_path / "nofacets.stl").write_text("solid x\nendsolid x\n")
    assert "no facets" in _error(tmp_path / "nofacets.stl")
    (tmp_path / "noise.stl").write_bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    assert "truncated binary STL, or no STL" in _error(tmp_path / "noise.stl")
    (tmp_path / "long.stl").write_bytes(GEN04.read_bytes() + b"extra")
    assert "not a valid STL" in _error(tmp_path / "long.stl")
    (tmp_path / "words.obj").write_text("this is not a mesh\n")
    assert "0 vertices" in _error(tmp_path / "words.obj")
    (tmp_path / "bad.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n")
    assert "no 'vertex' or no 'face'" in _error(tmp_path / "bad.ply")
    (tmp_path / "idx.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    assert "do not exist" in _error(tmp_path / "idx.obj")
    (tmp_path / "lumen.vtk").write_text("# vtk")
    assert "unsupported mesh format" in _error(tmp_path / "lumen.vtk")
    assert "not found" in _error(tmp_path / "missing.stl")


@pytest.mark.shared_data
def test_truncated_binary_ply(tmp_path, gen04):
    write_ply(tmp_path / "a.ply", gen04, "binary_little_endian")
    data = (tmp_path / "a.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[:-100])
    assert "truncated" in _error(tmp_path / "cut.ply")


@pytest.mark.shared_data
def test_too_many_triangles_refused(monkeypatch, tmp_path):
    monkeypatch.setattr(mesh_io, "MAX_TRIANGLES", 10_000)
    msg = _error(GEN04)
    assert "too large" in msg and "44,316" in msg
