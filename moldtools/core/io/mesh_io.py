"""Mesh files: reading STL (ASCII and binary), OBJ and PLY (ASCII and binary, either byte
order), plain or gzipped, into a `TriMesh`; and binary STL writing.

Parsing is vectorised (numpy on the raw bytes); no per-triangle Python loop runs on the
usual layouts. Every unreadable, truncated, empty or oversized file raises `InputError`
naming the file, what is wrong and how to fix it.
"""

from __future__ import annotations

import gzip
import io
import operator
import re
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh

_STL_DTYPE = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])

# Refuse inputs beyond these: an airway lumen from CT needs 10^4-10^6 triangles, and 5M
# triangles already take ~1 GB during the later booleans. A file above the byte limit
# (after decompression) cannot hold a sensible lumen in any of the formats.
MAX_TRIANGLES = 5_000_000
MAX_BYTES = 2_000_000_000

MESH_FORMATS = (".stl", ".obj", ".ply")
_EXPORT_FIX = "export the lumen again as STL, OBJ or PLY from your segmentation tool"

# whitespace lookup table for byte arrays (space, tab, CR, LF, VT, FF)
_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 11, 12, 13, 32]] = True

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def write_stl(path: str | Path, mesh: TriMesh, name: str = "moldtools") -> None:
    """Write a binary STL (mm, float32, outward normals)."""
    data = np.zeros(mesh.n_faces, dtype=_STL_DTYPE)
    data["normal"] = mesh.face_normals()
    data["v"] = mesh.triangles
    header = name.encode("ascii", "replace")[:80].ljust(80, b" ")
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(np.uint32(mesh.n_faces).tobytes())
        fh.write(data.tobytes())


def read_mesh(path: str | Path) -> TriMesh:
    """Read an STL (ASCII or binary), OBJ or PLY file, optionally gzipped (`.stl.gz`).

    STL corners are welded into shared vertices (exactly equal coordinates). Faces are
    returned as stored (polygons fan-triangulated); no repair happens here. Raises
    `InputError` for a missing, unreadable, truncated, empty or oversized file.
    """
    path = Path(path)
    fmt = mesh_format(path)
    data = _read_bytes(path)
    if fmt == ".stl":
        mesh = weld_vertices(TriMesh(*_parse_stl(data, path)))
    elif fmt == ".obj":
        mesh = TriMesh(*_parse_obj(data, path))
    else:
        mesh = TriMesh(*_parse_ply(data, path))
    _check_mesh(mesh, path)
    return mesh


def mesh_format(path: Path) -> str:
    """The mesh format of `path` from its name (".stl", ".obj" or ".ply"; a ".gz" is looked through)."""
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes.pop()
    fmt = suffixes[-1] if suffixes else ""
    if fmt not in MESH_FORMATS:
        raise InputError(
            f"unsupported mesh format '{fmt or path.name}' (readable: STL, OBJ, PLY, also gzipped)",
            path=path,
            fix=_EXPORT_FIX,
        )
    return fmt


def equal_point_groups(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Groups of exactly equal points (-0.0 equals 0.0): (group index per point, index of one
    point per group)."""
    v = np.ascontiguousarray(points, dtype=np.float64) + 0.0  # turns -0.0 into 0.0
    # sort by a 64-bit hash of the coordinate bits (5x faster than a 3-key lexsort, and a
    # unique over rows is slower still), then verify that equal hashes really are equal
    # points; fall back to lexsort if not
    bits = v.view(np.uint64)
    key = (bits[:, 0] * _H1) ^ (bits[:, 1] * _H2) ^ (bits[:, 2] * _H3)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    first = np.empty(len(v), dtype=bool)
    first[:1] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=first[1:])
    group = np.cumsum(first) - 1
    if not (v[order[first][group]] == v[order]).all():
        order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
        sv = v[order]
        first[1:] = np.any(sv[1:] != sv[:-1], axis=1)
        group = np.cumsum(first) - 1
    index = np.empty(len(v), dtype=np.int64)
    index[order] = group
    return index, order[first]


def weld_vertices(mesh: TriMesh) -> TriMesh:
    """Merge vertices with exactly equal coordinates (-0.0 equals 0.0); faces are re-indexed.

    Exact equality is the safe merge: it never joins two distinct points, and STL corners
    of one vertex are written identically by every exporter.
    """
    if len(mesh.vertices) == 0:
        return TriMesh(mesh.vertices, mesh.faces)
    index, keep = equal_point_groups(mesh.vertices)
    return TriMesh(mesh.vertices[keep] + 0.0, index[mesh.faces])


_H1, _H2, _H3 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xC2B2AE3D27D4EB4F), np.uint64(0x165667B19E3779F9)


# --- bytes -------------------------------------------------------------------------------


def _read_bytes(path: Path) -> bytes:
    """The file's bytes, gunzipped when it is gzip, within MAX_BYTES."""
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise InputError("is a folder, not a mesh file", path=path, fix="give the path of the lumen file")
        if size > MAX_BYTES:
            raise _too_large(path, f"{size / 1e9:.1f} GB")
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise InputError("file not found", path=path, fix="check the path and the file name") from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", path=path, fix="check the file's permissions") from None
    if data[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=io.BytesIO(data)) as gz:
                data = gz.read(MAX_BYTES + 1)
        except (OSError, EOFError, zlib.error) as exc:
            raise InputError(
                f"is not a complete gzip file ({exc})", path=path, fix="copy or download the file again, or unzip it yourself"
            ) from None
        if len(data) > MAX_BYTES:
            raise _too_large(path, f"more than {MAX_BYTES / 1e9:.0f} GB unzipped")
    elif path.suffix.lower() == ".gz":
        raise InputError("is named .gz but is not gzip-compressed", path=path, fix="rename it without .gz")
    if not data.strip():
        raise InputError("is empty", path=path, fix=_EXPORT_FIX)
    return data


def _too_large(path: Path, what: str) -> InputError:
    return InputError(
        f"is too large ({what}; the limit is {MAX_TRIANGLES:,} triangles)",
        path=path,
        fix="decimate the lumen to at most 1-2 million triangles (e.g. Meshmixer Reduce, Slicer Surface Toolbox Decimation)",
    )


def _check_mesh(mesh: TriMesh, path: Path) -> None:
    if mesh.n_faces == 0:
        raise InputError("contains no triangles", path=path, fix=_EXPORT_FIX)
    if mesh.n_faces > MAX_TRIANGLES:
        raise _too_large(path, f"{mesh.n_faces:,} triangles")
    if not np.isfinite(mesh.vertices).all():
        bad = int((~np.isfinite(mesh.vertices).all(axis=1)).sum())
        raise InputError(f"has {bad} vertices with NaN or infinite coordinates", path=path, fix=_EXPORT_FIX)
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise InputError(
            f"has faces that refer to vertices that do not exist ({len(mesh.vertices)} vertices, "
            f"indices {mesh.faces.min()}..{mesh.faces.max()})",
            path=path,
            fix=_EXPORT_FIX,
        )


def _parse_floats(text: bytes) -> np.ndarray | None:
    """All whitespace-separated numbers of `text` (C speed), or None if a token is no number."""
    try:
        with warnings.catch_warnings():
            # numpy < 2.3 only warns and returns the numbers before the bad token
            warnings.simplefilter("error", DeprecationWarning)
            return np.fromstring(text, dtype=np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        return None


def _numbers_per_line(text: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """Numbers of `text` and how many there are on each line; None if a token is no number."""
    b = np.frombuffer(text, dtype=np.uint8)
    ws = _WS[b]
    starts = ~ws
    starts[1:] &= ws[:-1]
    tokens = np.flatnonzero(starts)
    before_newline = np.searchsorted(tokens, np.flatnonzero(b == 10))
    counts = np.diff(np.concatenate(([0], before_newline, [len(tokens)])))
    values = _parse_floats(text)
    if values is None or len(values) != len(tokens):
        return None
    return values, counts


def _polygons(values: np.ndarray, first: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons whose corner indices are values[first[i] : first[i] + sizes[i]]."""
    n_tri = sizes - 2
    poly = np.repeat(np.arange(len(sizes)), n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    base = first[poly]
    return np.stack([values[base], values[base + k], values[base + k + 1]], axis=1)


# --- STL ---------------------------------------------------------------------------------


def _parse_stl(data: bytes, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a binary or ASCII STL (not yet welded: see `weld_vertices`).

    Binary is recognised by its size (84 + 50 n bytes), not by the header, since many
    binary exporters start the header with "solid" too.
    """
    claimed = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if claimed >= 0 and len(data) == 84 + 50 * claimed:
        if claimed > MAX_TRIANGLES:
            raise _too_large(path, f"{claimed:,} triangles")
        records = np.frombuffer(data, dtype=_STL_DTYPE, count=claimed, offset=84)
        return records["v"].reshape(-1, 3).astype(np.float64), np.arange(3 * claimed).reshape(-1, 3)
    text = data.lstrip().removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark from some Windows tools
    if text[:5].lower() == b"solid" and b"\0" not in data[:1024]:
        return _parse_ascii_stl(text, path)
    if claimed < 0:
        raise InputError(
            f"is too short for a binary STL ({len(data)} bytes, the header alone has 84) and is not ASCII STL",
            path=path,
            fix=_EXPORT_FIX,
        )
    if len(data) < 84 + 50 * claimed:
        held = (len(data) - 84) // 50
        raise InputError(
            f"is a truncated binary STL, or no STL: its header claims {claimed:,} triangles ({84 + 50 * claimed:,} bytes) "
            f"but the file has {len(data):,} bytes (room for {held:,})",
            path=path,
            fix="copy or download the file again, or export it again",
        )
    raise InputError(
        f"is not a valid STL: binary size should be 84 + 50 x {claimed:,} = {84 + 50 * claimed:,} bytes "
        f"but the file has {len(data):,}, and it is not ASCII STL either",
        path=path,
        fix=_EXPORT_FIX,
    )


_ASCII_VERTEX = re.compile(rb"vertex([^\n]*)")


def _parse_ascii_stl(data: bytes, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """ASCII STL: the numbers after each `vertex` keyword, checked against the facet count.

    Identical vertex lines are merged before their numbers are parsed: each vertex is
    written ~6 times (once per triangle around it) and float parsing is the slow part.
    """
    if b"vertex" not in data and b"VERTEX" in data:
        data = data.lower()
    n_facets = data.count(b"endfacet")
    if n_facets > MAX_TRIANGLES:
        raise _too_large(path, f"{n_facets:,} facets")
    rows = _ASCII_VERTEX.findall(data)
    unique = dict.fromkeys(rows)  # insertion-ordered distinct vertex texts
    number = dict(zip(unique, range(len(unique))))
    corners = np.fromiter(map(number.__getitem__, rows), dtype=np.int64, count=len(rows))
    values = _parse_floats(b"\n".join(unique))
    ended = b"endsolid" in data[-512:]
    if n_facets == 0 and not rows:
        raise InputError("ASCII STL holds no facets", path=path, fix=_EXPORT_FIX)
    if not ended or len(rows) != 3 * n_facets or values is None or len(values) != 3 * len(unique):
        if not ended:
            problem = (f"ASCII STL is truncated: it ends without 'endsolid' after {n_facets:,} complete facets "
                       f"and {len(rows):,} vertex lines")
        elif len(rows) != 3 * n_facets:
            problem = (f"ASCII STL is malformed: {n_facets:,} facets but {len(rows):,} vertex lines "
                       "(every facet needs exactly 3; polygons are not allowed in STL)")
        else:
            problem = "ASCII STL is malformed: some vertex lines do not hold three numbers"
        raise InputError(problem, path=path, fix="copy the file again, or export it again (binary STL is smaller and exact)")
    return values.reshape(-1, 3), corners.reshape(-1, 3)


# --- OBJ ---------------------------------------------------------------------------------


def _parse_obj(data: bytes, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Wavefront OBJ: `v x y z [w]` and `f a b c ...` with a, a/t, a//n or a/t/n corners,
    1-based or negative (relative) indices; polygons fan-triangulated; other lines ignored."""
    c0, c1 = _line_heads(data)
    if ((c0 == 32) | (c0 == 9)).any():  # indented lines (rare): unindent, then look again
        data = re.sub(rb"(?m)^[ \t]+", b"", data)
        c0, c1 = _line_heads(data)
    lines = data.split(b"\n")
    sep = (c1 == 32) | (c1 == 9)
    v_lines = np.flatnonzero((c0 == ord("v")) & sep)
    f_lines = np.flatnonzero((c0 == ord("f")) & sep)
    if len(v_lines) == 0 or len(f_lines) == 0:
        raise InputError(f"OBJ has {len(v_lines)} vertices and {len(f_lines)} faces", path=path, fix=_EXPORT_FIX)
    if len(f_lines) > MAX_TRIANGLES:
        raise _too_large(path, f"{len(f_lines):,} faces")

    v_text = b"\n".join(_pick(lines, v_lines)).translate(_V_TO_SPACE)
    parsed = _numbers_per_line(v_text)
    if parsed is None or (parsed[1] < 3).any():
        raise InputError("OBJ has vertex lines ('v') that are not three or more numbers", path=path, fix=_EXPORT_FIX)
    values, counts = parsed
    first = np.cumsum(counts) - counts
    vertices = values[first[:, None] + np.arange(3)]

    f_text = _drop_slash_suffixes(b"\n".join(_pick(lines, f_lines)).translate(_F_TO_SPACE))
    parsed = _numbers_per_line(f_text)
    if parsed is None or (parsed[1] < 3).any():
        raise InputError("OBJ has face lines ('f') with fewer than three vertex indices or non-numbers",
                         path=path, fix=_EXPORT_FIX)
    idx, sizes = parsed
    idx = idx.astype(np.int64)
    if (idx == 0).any():
        raise InputError("OBJ has a face index 0 (OBJ indices start at 1)", path=path, fix=_EXPORT_FIX)
    # a negative index counts back from the vertices defined before its face line
    defined_before = np.repeat(np.searchsorted(v_lines, f_lines), sizes)
    idx = np.where(idx > 0, idx - 1, defined_before + idx)
    faces = _polygons(idx, np.cumsum(sizes) - sizes, sizes)
    return vertices, faces


def _line_heads(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """First and second byte of every line (newline if the line is shorter)."""
    b = np.frombuffer(data, dtype=np.uint8)
    starts = np.concatenate(([0], np.flatnonzero(b == 10) + 1))
    padded = np.concatenate((b, [10, 10]))
    return padded[starts], padded[starts + 1]


_V_TO_SPACE = bytes(32 if c == ord("v") else c for c in range(256))
_F_TO_SPACE = bytes(32 if c == ord("f") else c for c in range(256))


def _pick(lines: list[bytes], index: np.ndarray) -> tuple[bytes, ...]:
    picked = operator.itemgetter(*index.tolist())(lines)
    return picked if isinstance(picked, tuple) else (picked,)


def _drop_slash_suffixes(text: bytes) -> bytes:
    """'12/5/7' -> '12': blank every byte from a token's first '/' up to its end."""
    b = np.frombuffer(text, dtype=np.uint8)
    slash = np.flatnonzero(b == 47)
    if not len(slash):
        return text
    ws = np.append(np.flatnonzero(_WS[b]), len(b))
    end = ws[np.searchsorted(ws, slash)]  # the whitespace ending each slash's token
    first = np.ones(len(slash), dtype=bool)
    first[1:] = end[1:] != end[:-1]
    start, length = slash[first], end[first] - slash[first]
    out = b.copy()
    out[np.repeat(start - np.cumsum(length) + length, length) + np.arange(int(length.sum()))] = 32
    return out.tobytes()


# --- PLY ---------------------------------------------------------------------------------


def _parse_ply(data: bytes, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """PLY 1.0, ascii or binary (little/big endian): vertex x, y, z of any numeric type and
    the face element's index list (any count/index type); other elements are skipped."""
    end = re.search(rb"end_header[ \t]*\r?\n", data[:65536])
    if not data.startswith(b"ply") or end is None:
        raise InputError("is not a PLY file (no 'ply' ... 'end_header' header)", path=path, fix=_EXPORT_FIX)
    fmt, elements = _ply_header(data[: end.start()].decode("ascii", "replace"), path)
    names = [e[0] for e in elements]
    if "vertex" not in names or "face" not in names:
        raise InputError("PLY has no 'vertex' or no 'face' element (a point cloud is not a surface)",
                         path=path, fix=_EXPORT_FIX)
    face_count = elements[names.index("face")][1]
    if face_count > MAX_TRIANGLES:
        raise _too_large(path, f"{face_count:,} faces")
    body = data[end.end():]
    if fmt == "ascii":
        columns = _ply_ascii(body, elements, path)
    else:
        columns = _ply_binary(body, elements, "<" if fmt == "binary_little_endian" else ">", path)
    vertex = columns["vertex"]
    if not all(k in vertex for k in "xyz"):
        raise InputError("PLY vertex element has no x, y, z properties", path=path, fix=_EXPORT_FIX)
    vertices = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in "xyz"], axis=1)
    if "__list__" not in columns["face"]:
        raise InputError("PLY face element has no vertex index list", path=path, fix=_EXPORT_FIX)
    values, first, sizes = columns["face"]["__list__"]
    if (sizes < 3).any():
        raise InputError(f"PLY has {int((sizes < 3).sum())} faces with fewer than 3 vertices", path=path, fix=_EXPORT_FIX)
    return vertices, _polygons(values.astype(np.int64), first, sizes)


def _ply_header(text: str, path: Path) -> tuple[str, list[tuple[str, int, list[tuple[str, tuple[str, ...]]]]]]:
    """Format and elements [(name, count, [(prop name, types)])]; types is (t,) or (count_t, item_t)."""
    fmt = None
    elements: list[tuple[str, int, list]] = []
    try:
        for line in text.splitlines()[1:]:
            words = line.split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                types = (words[2], words[3]) if words[1] == "list" else (words[1],)
                name = words[4] if words[1] == "list" else words[2]
                if any(t not in _PLY_TYPES for t in types):
                    raise ValueError(f"unknown type in '{line}'")
                elements[-1][2].append((name, tuple(_PLY_TYPES[t] for t in types)))
            else:
                raise ValueError(f"unexpected header line '{line}'")
    except (IndexError, ValueError) as exc:
        raise InputError(f"PLY header is malformed ({exc})", path=path, fix=_EXPORT_FIX) from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"PLY format '{fmt}' is unknown", path=path, fix=_EXPORT_FIX)
    return fmt, elements


def _face_list_prop(props: list) -> int:
    """Position of the face index list among the face element's properties."""
    lists = [i for i, (name, t) in enumerate(props) if len(t) == 2]
    named = [i for i in lists if props[i][0] in ("vertex_indices", "vertex_index")]
    return (named or lists or [-1])[0]


def _ply_ascii(body: bytes, elements: list, path: Path) -> dict:
    """Columns of the vertex and face elements of an ASCII PLY body (one record per line)."""
    lines = body.split(b"\n")
    out: dict = {}
    row = 0
    for name, count, props in elements:
        if name in ("vertex", "face"):
            if row + count > len(lines):
                raise InputError(f"PLY is truncated: the '{name}' element needs {count:,} lines, "
                                 f"{max(len(lines) - row, 0):,} are left", path=path, fix="copy or export the file again")
            parsed = _numbers_per_line(b"\n".join(lines[row:row + count]))
            if parsed is None or len(parsed[1]) != count:
                raise InputError(f"PLY '{name}' lines hold something other than numbers", path=path, fix=_EXPORT_FIX)
            values, counts = parsed
            first = np.cumsum(counts) - counts
            if name == "vertex":
                if any(len(t) == 2 for _, t in props) or (counts != len(props)).any():
                    raise InputError("PLY vertex lines do not match the header's properties", path=path, fix=_EXPORT_FIX)
                out[name] = {p: values[first + i] for i, (p, _) in enumerate(props)}
            else:
                at = _face_list_prop(props)
                if at < 0 or any(len(t) == 2 for _, t in props[:at]):
                    raise InputError("PLY face element has no vertex index list", path=path, fix=_EXPORT_FIX)
                sizes = values[first + at].astype(np.int64)
                if (counts < at + 1 + sizes).any():
                    raise InputError("PLY face lines are shorter than their vertex counts say", path=path, fix=_EXPORT_FIX)
                out[name] = {"__list__": (values, first + at + 1, sizes)}
        row += count
    return out


def _ply_binary(body: bytes, elements: list, endian: str, path: Path) -> dict:
    """Columns of the vertex and face elements of a binary PLY body."""
    out: dict = {}
    offset = 0
    for name, count, props in elements:
        if all(len(t) == 1 for _, t in props):
            dtype = np.dtype([(f"p{i}", endian + t[0]) for i, (_, t) in enumerate(props)])
            if offset + count * dtype.itemsize > len(body):
                raise _ply_truncated(path, name, count)
            records = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
            offset += count * dtype.itemsize
            out[name] = {p: records[f"p{i}"] for i, (p, _) in enumerate(props)}
        else:
            lists, offset = _ply_binary_lists(body, offset, count, props, endian, path, name)
            at = _face_list_prop(props)
            out[name] = {"__list__": lists[at]} if at >= 0 else {}
    return out


def _ply_binary_lists(body: bytes, offset: int, count: int, props: list, endian: str, path: Path,
                      name: str) -> tuple[dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]], int]:
    """Read an element with list properties: vectorised when every record has the same list
    lengths as the first (all-triangle or all-quad meshes), else record by record."""
    if count == 0:
        empty = (np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        return {i: empty for i, (_, t) in enumerate(props) if len(t) == 2}, offset
    sizes_first: list[int] = []
    pos = offset
    for _, t in props:  # list lengths of the first record give a candidate fixed layout
        if pos + np.dtype(t[0]).itemsize > len(body):
            raise _ply_truncated(path, name, count)
        if len(t) == 2:
            k = int(np.frombuffer(body, dtype=endian + t[0], count=1, offset=pos)[0])
            sizes_first.append(k)
            pos += np.dtype(t[0]).itemsize + k * np.dtype(t[1]).itemsize
        else:
            pos += np.dtype(t[0]).itemsize
    fields, k_iter = [], iter(sizes_first)
    for i, (_, t) in enumerate(props):
        if len(t) == 2:
            fields += [(f"n{i}", endian + t[0]), (f"p{i}", endian + t[1], (next(k_iter),))]
        else:
            fields.append((f"p{i}", endian + t[0]))
    dtype = np.dtype(fields)
    if offset + count * dtype.itemsize <= len(body):
        records = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
        list_idx = [i for i, (_, t) in enumerate(props) if len(t) == 2]
        if all((records[f"n{i}"] == records[f"n{i}"][0]).all() for i in list_idx):
            lists = {}
            for i in list_idx:
                items = records[f"p{i}"].reshape(count, -1)
                k = items.shape[1]
                lists[i] = (items.ravel(), np.arange(count) * k, np.full(count, k, dtype=np.int64))
            return lists, offset + count * dtype.itemsize
    return _ply_binary_walk(body, offset, count, props, endian, path, name)


def _ply_binary_walk(body: bytes, offset: int, count: int, props: list, endian: str, path: Path,
                     name: str) -> tuple[dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]], int]:
    """Record-by-record reading for mixed polygon sizes (rare; a Python loop per record)."""
    items: dict[int, list] = {i: [] for i, (_, t) in enumerate(props) if len(t) == 2}
    sizes: dict[int, list[int]] = {i: [] for i in items}
    pos = offset
    try:
        for _ in range(count):
            for i, (_, t) in enumerate(props):
                if len(t) == 2:
                    k = struct.unpack_from(endian + np.dtype(t[0]).char, body, pos)[0]
                    pos += np.dtype(t[0]).itemsize
                    items[i].append(np.frombuffer(body, dtype=endian + t[1], count=k, offset=pos))
                    sizes[i].append(k)
                    pos += k * np.dtype(t[1]).itemsize
                else:
                    pos += np.dtype(t[0]).itemsize
    except (struct.error, ValueError):
        raise _ply_truncated(path, name, count) from None
    if pos > len(body):
        raise _ply_truncated(path, name, count)
    lists = {}
    for i in items:
        s = np.asarray(sizes[i], dtype=np.int64)
        lists[i] = (np.concatenate(items[i]) if items[i] else np.zeros(0), np.cumsum(s) - s, s)
    return lists, pos


def _ply_truncated(path: Path, name: str, count: int) -> InputError:
    return InputError(f"PLY is truncated: the file ends inside the '{name}' element ({count:,} records declared)",
                      path=path, fix="copy or export the file again")
