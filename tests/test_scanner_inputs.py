"""Real scans' inputs: a centerline that does not fit its lumen (LPS/RAS, units, an offset) is
refused with the fix named, never trimmed into another tree; one that runs on past the lumen's
ends is trimmed and kept; `--centerline-lps` (design, inspect, batch) undoes the LPS mix-up."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from moldtools.commands.batch import read_cases
from moldtools.core.case import load_case
from moldtools.core.errors import InputError
from moldtools.core.sample import SampleParams, write_sample

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "moldtools.cli", *map(str, args)], check=False, cwd=REPO,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> dict[str, Path]:
    return write_sample(tmp_path_factory.mktemp("scan") / "sample", SampleParams(seed=0, target_triangles=60_000))


def _rows(csv_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The sample CSV's points (n, 3) and branch ids (n,)."""
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    return table[:, :3], table[:, 3].astype(int)


def _write(path: Path, points: np.ndarray, branch: np.ndarray) -> Path:
    lines = ["x,y,z,branch"] + [f"{x!r},{y!r},{z!r},{b}" for (x, y, z), b in zip(points.tolist(), branch)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _lps(sample: dict[str, Path], folder: Path) -> Path:
    points, branch = _rows(sample["centerline.csv"])
    return _write(folder / "centerline_lps.csv", points * [-1.0, -1.0, 1.0], branch)


def test_an_lps_centerline_stops_the_design_naming_the_file_and_the_option(sample, tmp_path):
    lps = _lps(sample, tmp_path)
    out = tmp_path / "mold"
    proc = _cli("design", sample["lumen.stl"], lps, "-o", out, "--no-picture")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert str(lps) in proc.stderr and "LPS" in proc.stderr and "--centerline-lps" in proc.stderr
    assert proc.stdout == "" and not out.exists()  # nothing written
    # inspect refuses it the same way (the tree is never trimmed to the few points that fit)
    proc = _cli("inspect", sample["lumen.stl"], lps)
    assert proc.returncode == 2 and "--centerline-lps" in proc.stderr


def test_centerline_lps_gives_back_the_sample_tree(sample, tmp_path):
    lps = _lps(sample, tmp_path)
    proc = _cli("inspect", sample["lumen.stl"], lps, "--centerline-lps")
    assert proc.returncode == 0, proc.stderr
    fixed = json.loads(proc.stdout)["centerline"]
    case = load_case(sample["lumen.stl"], sample["centerline.csv"])
    as_made = case.tree
    assert fixed["branches"] == len(as_made.branches) == 20
    # inspect gives the root in the file's coordinates; the case holds it in the design's place
    assert fixed["root"] == pytest.approx((as_made.root_point + case.origin_mm).tolist(), abs=1e-3)
    assert not fixed["warnings"] and not as_made.warnings


def _overlong(sample: dict[str, Path], folder: Path) -> Path:
    """The sample's centerline with each terminal branch running on 6 mm past its last point
    (through the blind end) and the trachea 6 mm above the lumen's top."""
    points, branch = _rows(sample["centerline.csv"])
    starts = {tuple(points[branch == b][0]) for b in np.unique(branch)}
    out_p, out_b = [points], [branch]
    for b in np.unique(branch):
        line = points[branch == b]
        ends = [(line[0], line[0] - line[1])] if b == branch[0] else []  # the root, upwards
        if tuple(line[-1]) not in starts:
            ends.append((line[-1], line[-1] - line[-2]))
        for end, step in ends:
            step = step / np.linalg.norm(step)
            out_p.append(end + np.arange(13)[:, None] * 0.5 * step)  # from the end on: a polyline of its own
            out_b.append(np.full(13, 1000 + len(out_b)))
    return _write(folder / "centerline_long.csv", np.vstack(out_p), np.concatenate(out_b))


def test_a_centerline_running_past_the_lumen_ends_is_trimmed_and_kept(sample, tmp_path):
    tree = load_case(sample["lumen.stl"], _overlong(sample, tmp_path)).tree
    reference = load_case(sample["lumen.stl"], sample["centerline.csv"]).tree
    assert len(tree.branches) == len(reference.branches)
    assert any("trimmed" in w for w in tree.warnings)
    assert np.linalg.norm(tree.root_point - reference.root_point) < 1.0


@pytest.mark.parametrize("change, words", [
    (lambda p: p + [8.0, 0.0, 0.0], "different frames"),  # an offset between the files
    (lambda p: p / 10.0, "unit mismatch"),  # the centerline in cm, the lumen in mm
])
def test_a_centerline_in_another_frame_or_unit_is_refused(sample, tmp_path, change, words):
    points, branch = _rows(sample["centerline.csv"])
    bad = _write(tmp_path / "centerline_bad.csv", change(points), branch)
    with pytest.raises(InputError, match=words) as err:
        load_case(sample["lumen.stl"], bad)
    assert err.value.path == str(bad) and err.value.fix


def test_batch_reads_centerline_lps_per_case(sample, tmp_path):
    lps = _lps(sample, tmp_path)
    head = "name,lumen,centerline,centerline_lps\n"
    (tmp_path / "cases.csv").write_text(head + f"a,{sample['lumen.stl']},{lps},yes\nb,{sample['lumen.stl']},{lps},\n")
    assert [c["centerline_lps"] for c in read_cases(tmp_path / "cases.csv")] == [True, False]
    (tmp_path / "bad.csv").write_text(head + f"a,{sample['lumen.stl']},{lps},maybe\n")
    with pytest.raises(InputError, match="centerline_lps"):
        read_cases(tmp_path / "bad.csv")
    # the case without the column's yes is refused inside the batch, naming the option
    (tmp_path / "one.csv").write_text(head + f"b,{sample['lumen.stl']},{lps},no\n")
    proc = _cli("batch", tmp_path / "one.csv", "-o", tmp_path / "out", "--workers", "1")
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert proc.returncode == 3 and summary["cases"][0]["status"] == 2
    assert "--centerline-lps" in summary["cases"][0]["errors"][0]


def test_a_geometric_failure_exits_4_with_the_warnings_so_far_and_nothing_written(sample, tmp_path, monkeypatch,
                                                                                   capfd):
    """A GeometryError in a step (here the TBT step made to raise one, as a part that is not
    watertight once written does) is not "written with failed checks" (3): exit 4, the
    warnings of the steps before it (the tree's trimming), one error line naming the step."""
    from moldtools import cli
    from moldtools.core import pipeline
    from moldtools.core.errors import GeometryError

    def fails(*args, **kwargs):
        raise GeometryError("A4 is not watertight once written as STL (float32); nothing written")

    monkeypatch.setattr(pipeline, "build_tbt", fails)
    out = tmp_path / "mold"
    rc = cli.main(["design", str(sample["lumen.stl"]), str(_overlong(sample, tmp_path)), "-o", str(out),
                   "--no-picture"])
    stdout, stderr = capfd.readouterr()
    assert rc == cli.GEOMETRY_FAILED == 4
    lines = stderr.splitlines()
    assert any(line.startswith("warning: trimmed ") for line in lines)
    errors = [line for line in lines if line.startswith("error: ")]
    assert errors == ["error: A4 is not watertight once written as STL (float32); nothing written (in the tbt step)"]
    assert lines[-1] == errors[0] and "Traceback" not in stderr and "wrote" not in stdout
    assert not out.exists()


# Scanner coordinates (typical of a CT: the table far from the isocentre), on a 1/8 mm grid so
# that the moved float32 lumen moved back is exactly a float32 mesh again: the two inputs are
# the same airway to the bit, and any difference is the design's dependence on where it lies.
SCANNER_OFFSET = np.array([-123.375, 87.625, -1432.125])


@pytest.fixture(scope="module")
def moved_and_not(sample, tmp_path_factory):
    """The sample (40k triangles) designed in scanner coordinates and moved back to the origin."""
    from moldtools.core.geometry.mesh import TriMesh
    from moldtools.core.io.mesh_io import read_mesh, write_stl

    root = tmp_path_factory.mktemp("moved")
    small = write_sample(root / "sample", SampleParams(seed=0, target_triangles=40_000))
    lumen = read_mesh(small["lumen.stl"])
    scanner = (lumen.vertices + SCANNER_OFFSET).astype(np.float32).astype(np.float64)
    points, branch = _rows(small["centerline.csv"])
    runs = {}
    for name, shift in (("scanner", SCANNER_OFFSET), ("origin", np.zeros(3))):
        (root / name).mkdir()
        write_stl(root / name / "lumen.stl", TriMesh(scanner - SCANNER_OFFSET + shift, lumen.faces))
        _write(root / name / "centerline.csv", points + shift, branch)
        out = root / name / "mold"
        proc = _cli("design", root / name / "lumen.stl", root / name / "centerline.csv", "-o", out, "--no-picture")
        runs[name] = (proc, out)
    return runs


_TIMED = re.compile(r"(^|_)(s|seconds|timings_s)$")  # run times: not the design
_POINT = re.compile(r"\((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\)")


def _differences(a, b, offset: np.ndarray, path: str = "", point: bool = False) -> list[str]:
    """Where report `b` is not report `a` with its points (POINT_KEYS) moved by `offset`."""
    from moldtools.core.design import POINT_KEYS

    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a if not _TIMED.search(k) for d in _differences(a[k], b[k], offset, f"{path}.{k}",
                                                                        point or k in POINT_KEYS)]
    if point and isinstance(a, list) and len(a) == 3 and all(isinstance(x, float) for x in a):
        return [] if np.allclose(np.array(b) - offset, a, rtol=0, atol=2e-6) else [f"{path}: {a} vs {b}"]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} vs {len(b)} items"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, offset, f"{path}[{i}]", point)]
    # a message naming points (rounded to 0.1 mm: two roundings apart)
    if isinstance(a, str) and isinstance(b, str) and _POINT.search(a):
        pa, pb = (np.array(_POINT.findall(t), dtype=float).reshape(-1, 3) for t in (a, b))
        same = _POINT.sub("()", a) == _POINT.sub("()", b) and pa.shape == pb.shape
        return [] if same and np.allclose(pb - offset, pa, rtol=0, atol=0.11) else [f"{path}: {a!r} vs {b!r}"]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


@pytest.mark.slow
def test_the_design_does_not_depend_on_where_the_scanner_put_the_patient(moved_and_not):
    from moldtools.core.io.mesh_io import read_mesh

    (p0, out0), (p1, out1) = moved_and_not["origin"], moved_and_not["scanner"]
    assert p0.returncode == p1.returncode and p0.returncode in (0, 3), p0.stderr + p1.stderr
    for proc in (p0, p1):  # no numpy noise to the user
        assert "RuntimeWarning" not in proc.stderr and "Traceback" not in proc.stderr
    r0, r1 = (json.loads((out / "report.json").read_text()) for out in (out0, out1))
    # the design is made in its own place (the box's middle at the origin), the same to the bit
    # for both: every number of the report is the same but for the points, which are moved by
    # the offset, and the timings; messages name points where the input has them
    assert r0["assembly"]["order"] == r1["assembly"]["order"] and r0["checks"]["passed"] == r1["checks"]["passed"]
    assert _differences(r0, r1, SCANNER_OFFSET) == []
    assert r0["pins"] and r0["cutting_planes"]  # the comparison covered pins and planes
    # written back where the scanner put the patient, each part watertight as its float32 STL reads
    assert np.allclose(np.array(r1["main_plane"]["origin"]) - SCANNER_OFFSET, r0["main_plane"]["origin"], atol=1e-4)
    half_step = 0.5 * float(np.spacing(np.float32(np.abs(SCANNER_OFFSET).max() + 100.0)))
    for a in r0["parts"]:
        m0, m1 = read_mesh(out0 / a["file"]), read_mesh(out1 / a["file"])
        assert m1.is_watertight(), a["name"]
        # the file's float32 corners may move by the float32 steps printable takes there
        assert abs(m1.volume() - m0.volume()) <= m0.area() * 60 * 2 * half_step, a["name"]
        assert np.allclose(m1.bbox()[0] - SCANNER_OFFSET, m0.bbox()[0], atol=1e-3), a["name"]
        assert np.allclose(m1.bbox()[1] - SCANNER_OFFSET, m0.bbox()[1], atol=1e-3), a["name"]


def test_a_root_by_hand_is_read_off_the_files_and_sized_with_them(sample):
    """--root is in the files' coordinates (where a user reads it off the scan), so with
    --scale 0.6 the same root gives the same tree as found by itself, at 0.6 of the place."""
    case = load_case(sample["lumen.stl"], sample["centerline.csv"])
    root_in_file = case.tree.root_point + case.origin_mm
    small = load_case(sample["lumen.stl"], sample["centerline.csv"], scale=0.6)
    by_hand = load_case(sample["lumen.stl"], sample["centerline.csv"], scale=0.6, root_mm=tuple(root_in_file))
    assert by_hand.tree.root_point + by_hand.origin_mm == pytest.approx(0.6 * root_in_file, abs=1e-3)
    assert by_hand.tree.to_dict() == small.tree.to_dict()
