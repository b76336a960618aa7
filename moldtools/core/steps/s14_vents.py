"""Vents (paper 3.3.2): where air would be trapped while casting, and a channel out for it.

Casting is done with the trachea vertical, basin up: `casting_up` is the connection disk's
axis (the main frame's trachea axis, pointing from the tree to the disk). Silicone poured in
at the disk fills the cast space (the TBT part, between the mold cavity and the core) from
the bottom; its air leaves through the top face of the cast space at the disk (under the core
plate's pouring basin) and through the vents. `moldtools.core.geometry.fill` finds the air
that cannot: upward blind ends, crotches, every local top of the cast space.

From the top of every trapped pocket a straight vent channel (a cylinder, `diameter_mm`)
runs to the outside of the mold: straight up along casting_up when that keeps `min_wall_mm`
of mold from every other bit of cast space and from the core's lumen (the gross shape and
the complete lumen), otherwise the least tilted direction that does (up to `max_tilt_deg`,
so the channel still rises all the way: it cannot trap air itself). It is cut from every
mold part it crosses and from the core plate (real booleans; each stays one watertight
solid). The fill is then run again with the vents as openings; pockets left (under a
sub-top of a vented pocket) get their own vents, for up to `max_rounds` rounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterator

import manifold3d as m3d
import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.distance import across_frame
from moldtools.core.geometry.fill import FillParams, FillResult, Pocket, VoxelGrid, trapped_air, voxelize
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import printable
from moldtools.core.geometry.solids import cylinder
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.steps.s04_main_body import BodyResult, body_without
from moldtools.core.geometry.placement import point_text

# the vent stands this far out of the mold's bounding box, so that its cut opens the outer
# face cleanly (no face of the cut coincides with the box's)
_OUT_MM = 1.0
# tilts tried, from casting_up, and directions around it at each tilt
_TILT_STEP_DEG = 15.0
_AZIMUTHS = 12
# points along a candidate vent are tested every this fraction of a voxel
_SAMPLE_PER_VOXEL = 0.5
# lines along the vent tested for obstacles: its axis, a ring on its surface and a ring
# min_wall_mm further out
_RING_POINTS = (8, 12)
# a solid whose volume a vent changes by more than this is crossed by it (a boolean's own
# rounding on these solids is ~1e-9 mm3)
_CROSSED_MM3 = 1e-6
# segments of the vent's circle: chord error 0.75 * (1 - cos(pi / 32)) = 0.004 mm
_SEGMENTS = 32


@dataclass(frozen=True)
class VentParams:
    """diameter_mm: the vent channel. 1.5 mm: wide enough for the Fortus 450mc to print it
    open at any tilt (holes under ~1 mm close up at 0.25 mm layers) and for air to leave
    freely, narrow enough that the silicone rising in it makes a sprue that is cut off
    flush without marking the cast. min_wall_mm: least mold between a vent and any other
    cast space or the core's lumen (the printer's least feature, as --min-mold-feature-mm).
    max_tilt_deg: a vent tilted further from casting_up is not tried (a shallow channel
    fills slowly and prints with a sagging roof). max_rounds: fill-and-vent rounds."""

    diameter_mm: float = 1.5
    min_wall_mm: float = 1.0
    max_tilt_deg: float = 60.0
    max_rounds: int = 4
    fill: FillParams = field(default_factory=FillParams)

    def validate(self) -> None:
        check_numbers(self, "vents", positive=("diameter_mm",), non_negative=("min_wall_mm", "max_tilt_deg"))
        if not (isinstance(self.max_rounds, int) and self.max_rounds >= 1):
            raise InputError(f"vents parameter max_rounds = {self.max_rounds!r} must be a whole number >= 1",
                             fix="give max_rounds as 1 or more (its default: 4)")
        if not self.max_tilt_deg < 90.0:
            raise InputError(f"vents parameter max_tilt_deg = {self.max_tilt_deg!r} must be below 90 (a vent must "
                             "rise all the way)", fix="give max_tilt_deg as e.g. 60 (its default)")
        self.fill.validate()


@dataclass
class Vent:
    """One vent channel: from `start` (in the pocket, below its top) along `direction` for
    `length_mm`, out of the mold; the parts it was cut from."""

    start: np.ndarray
    direction: np.ndarray
    length_mm: float
    tilt_deg: float
    diameter_mm: float
    pocket_mm3: float
    fill_round: int  # the fill-and-vent round that made it (1: a pocket of the unvented cast)
    parts: list[str]
    # per mold part crossed, the angle between its pull and the vent's axis: the silicone
    # that rises in the vent is a rod the part slides off at 0 deg and shears at more
    # (None: the part has no pull)
    pull_angle_deg: dict[str, float | None] = field(default_factory=dict)

    @property
    def end(self) -> np.ndarray:
        return self.start + self.length_mm * self.direction

    def to_dict(self) -> dict:
        r = lambda v: [round(float(x), 4) for x in v]  # noqa: E731
        return {"start": r(self.start), "end": r(self.end), "direction": r(self.direction),
                "length_mm": round(self.length_mm, 3), "tilt_deg": round(self.tilt_deg, 2),
                "route": "straight up" if self.tilt_deg == 0.0 else f"tilted {self.tilt_deg:g} deg from casting_up "
                         "(straight up crosses other cast space or the lumen)",
                "diameter_mm": self.diameter_mm, "pocket_mm3": round(self.pocket_mm3, 3), "round": self.fill_round,
                "parts": list(self.parts),
                "pull_angle_deg": {n: None if a is None else round(a, 2) for n, a in self.pull_angle_deg.items()}}


@dataclass
class VentReport:
    """casting_up, the trapped air before and after the vents, and the vents."""

    casting_up: np.ndarray
    before: FillResult
    after: FillResult
    vents: list[Vent]
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """Keys `casting_up`, `trapped_air_mm3` {before, after}, `vents`, `fill` for report.json."""
        return {
            "casting_up": [round(float(x), 6) for x in self.casting_up],
            "trapped_air_mm3": {"before": round(self.before.trapped_mm3, 3), "after": round(self.after.trapped_mm3, 3)},
            "vents": [v.to_dict() for v in self.vents],
            "fill": {"voxel_mm": round(self.before.voxel_mm, 4), "cast_voxels": self.before.cast_voxels,
                     "pockets_before": [p.to_dict() for p in self.before.pockets],
                     "pockets_after": [p.to_dict() for p in self.after.pockets],
                     "unresolved_mm3": {"before": round(self.before.unresolved_mm3, 3),
                                        "after": round(self.after.unresolved_mm3, 3)}},
        }


@dataclass
class VentedMold:
    """The mold parts and the core with the vents cut, the main body with the vent channels
    taken out of its box (what the parts and the cavity fill now), and the report."""

    parts: dict[str, TriMesh]
    core: TriMesh
    body: BodyResult
    report: VentReport


def casting_up(tbt: TBTResult) -> np.ndarray:
    """Unit vector up while casting: the connection disk's axis, from the tree to the disk."""
    up = np.asarray(tbt.top_axis, dtype=np.float64)
    return up / np.linalg.norm(up)


def _inside(solid: m3d.Manifold, points: np.ndarray) -> np.ndarray:
    return np.asarray(solid.winding_number(np.ascontiguousarray(points, dtype=np.float64))) != 0


def _box_exit(start: np.ndarray, d: np.ndarray, body: BodyResult, frame: MainFrame) -> float:
    """Distance along the unit d from `start` (in the box) to where it leaves the mold's box."""
    o, v = frame.to_local(start), frame.rotation @ d
    with np.errstate(divide="ignore"):
        t = np.where(v > 0, (body.local_max - o) / v, np.where(v < 0, (body.local_min - o) / v, np.inf))
    return float(t.min())


def _candidates(up: np.ndarray, max_tilt_deg: float) -> list[tuple[float, np.ndarray]]:
    """(tilt, direction): straight up first, then rings of growing tilt."""
    rot = across_frame(up)
    out = [(0.0, up.copy())]
    tilt = _TILT_STEP_DEG
    while tilt <= max_tilt_deg + 1e-9:
        t = math.radians(tilt)
        for a in np.arange(_AZIMUTHS) * 2 * math.pi / _AZIMUTHS:
            d = math.cos(t) * up + math.sin(t) * (math.cos(a) * rot[0] + math.sin(a) * rot[1])
            out.append((tilt, d / np.linalg.norm(d)))
        tilt += _TILT_STEP_DEG
    return out


def _ring_offsets(d: np.ndarray, radii: tuple[float, ...], counts: tuple[int, ...]) -> np.ndarray:
    """(k, 3) offsets across d: the axis (0) and rings of `counts[i]` points at `radii[i]`."""
    rot = across_frame(d)
    out = [np.zeros(3)]
    for radius, n in zip(radii, counts):
        a = np.arange(n) * 2 * math.pi / n
        out += list(radius * (np.cos(a)[:, None] * rot[0] + np.sin(a)[:, None] * rot[1]))
    return np.array(out)


def _clear(start: np.ndarray, d: np.ndarray, tilt_deg: float, length: float, obstacles: m3d.Manifold,
           voxel_mm: float, params: VentParams, wall_mm: float) -> bool:
    """Whether a vent from `start` along d leaves the cast within the wall (its pocket's
    ceiling is mold, not the lumen) and then keeps min_wall_mm from every cast space and
    the lumen until it is out of the mold."""
    r = params.diameter_mm / 2
    step = voxel_mm * _SAMPLE_PER_VOXEL
    s = np.arange(0.0, wall_mm + 3 * voxel_mm, step / 2)
    inside = _inside(obstacles, start + s[:, None] * d)
    out = np.flatnonzero(~inside)
    if not len(out) or inside[out[0]:].any():
        return False
    # past the ceiling by the vent's width on its lower side, the rest must be clear
    begin = s[out[0]] + (r + params.min_wall_mm) * (1.0 + math.tan(math.radians(tilt_deg))) + voxel_mm
    s = np.arange(begin, length + step, step)
    offsets = _ring_offsets(d, (r, r + params.min_wall_mm), _RING_POINTS)
    points = start + s[:, None, None] * d + offsets[None, :, :]
    return not _inside(obstacles, points.reshape(-1, 3)).any()


def _cut(solids: dict[str, m3d.Manifold], vent: m3d.Manifold) -> dict[str, m3d.Manifold] | None:
    """The solids the vent crosses, with the vent cut out; None if one falls apart."""
    box = np.asarray(vent.bounding_box(), dtype=np.float64).reshape(-1)  # (x0, y0, z0, x1, y1, z1)
    box_lo, box_hi = box[:3], box[3:]
    out = {}
    for name, solid in solids.items():
        b = np.asarray(solid.bounding_box(), dtype=np.float64).reshape(-1)
        if np.any(b[3:] < box_lo) or np.any(b[:3] > box_hi):
            continue
        cut = solid - vent
        if solid.volume() - cut.volume() <= _CROSSED_MM3:
            continue
        if cut.status() != m3d.Error.NoError or len(cut.decompose()) != 1:
            return None
        out[name] = cut
    return out


def vent_mold(parts: dict[str, TriMesh], core: TriMesh, tbt: TBTResult, body: BodyResult, frame: MainFrame,
              params: VentParams = VentParams(), wall: WallParams = WallParams(),
              pulls: dict[str, np.ndarray | None] | None = None) -> VentedMold:
    """The trapped air of the cast space before and after vents, and the mold parts and core
    with the vents cut (module docstring). `core` is the core solid (its plate is crossed by
    vents that go up); a part no vent crosses is returned as it was (the same object).
    `pulls`: the parts' pull directions, for each vent's angle to them."""
    params.validate()
    up = casting_up(tbt)
    voxel = params.fill.voxel_for(wall.wall_mm)
    grid = voxelize(tbt.part, up, voxel, params.fill.max_voxels)
    warnings = list(grid.warnings)
    openings = grid.above(float(up @ tbt.top_point))
    before = trapped_air(grid, openings)
    # what a vent must keep min_wall_mm away from: the cast space and the core's lumen
    obstacles = (tbt.solids.get("gross") or tbt.gross.to_manifold()) + (
        tbt.solids.get("complete_lumen") or tbt.complete_lumen.to_manifold())
    solids = {name: mesh.to_manifold() for name, mesh in parts.items()}
    lumen = tbt.solids.get("complete_lumen") or tbt.complete_lumen.to_manifold()
    r = params.diameter_mm / 2
    result, vents, channels = before, [], []
    for rnd in range(1, params.max_rounds + 1):
        made = 0
        for pocket in result.pockets:
            checkpoint()
            vent = _vent(pocket, up, grid, obstacles, solids, lumen, body, frame, params, wall, rnd)
            if vent is None:
                warnings.append(f"vents: no straight vent within {params.max_tilt_deg:g} deg of casting_up leaves the "
                                f"{pocket.volume_mm3:.1f} mm3 of air trapped at {point_text(pocket.top)} without crossing "
                                "other cast space or the lumen; vent it by hand")
                continue
            vent.pull_angle_deg = {n: _angle_deg(vent.direction, (pulls or {}).get(n)) for n in vent.parts
                                   if n in parts}
            vents.append(vent)
            channels.append(cylinder(vent.start, vent.direction, vent.length_mm, r, _SEGMENTS))
            made += 1
            openings |= grid.near_segments(vent.start, vent.end, max(r, grid.voxel_mm))
        if not made:
            break
        result = trapped_air(grid, openings)
        if not result.pockets:
            break
    if result.pockets:
        warnings.append(f"vents: {result.trapped_mm3:.1f} mm3 of air stays trapped in {len(result.pockets)} pocket(s), "
                        f"the largest at {point_text(result.pockets[0].top)}")
    crossed = {name for v in vents for name in v.parts}
    out = {name: printable(name, TriMesh.from_manifold(solids[name])) if name in crossed else mesh
           for name, mesh in parts.items()}
    through_plate = [c for v, c in zip(vents, channels) if "core" in v.parts]
    vented_core = _vented_core(core, through_plate) if through_plate else core
    report = VentReport(up, before, result, vents, warnings)
    return VentedMold(out, vented_core, body_without(body, channels), report)


def _vented_core(core: TriMesh, channels: list[m3d.Manifold]) -> TriMesh:
    """The core with the vents through its plate: cut once, with all of them (a cut per vent
    costs ~2 s on a 1M-triangle core); each vent was checked to miss the complete lumen."""
    cut = core.to_manifold() - m3d.Manifold.batch_boolean(channels, m3d.OpType.Add)
    if cut.status() != m3d.Error.NoError or len(cut.decompose()) != 1:
        raise GeometryError(f"vents: the core is not one solid once its plate is vented ({cut.status()})")
    return printable("core", TriMesh.from_manifold(cut))


def clear_routes(top: np.ndarray, up: np.ndarray, obstacles: m3d.Manifold, exit_mm: Callable[[np.ndarray, np.ndarray], float],
                 voxel_mm: float, params: VentParams = VentParams(), wall_mm: float = WallParams.wall_mm
                 ) -> Iterator[tuple[float, np.ndarray, np.ndarray, float]]:
    """Straight vent routes from a pocket's `top` (the centre of its highest voxel), least
    tilted from `up` first: (tilt deg, direction, start, length) of each that leaves the
    `obstacles` (the cast space and the lumen) within the wall and then keeps min_wall_mm from
    them up to `exit_mm(start, direction)` + 1 mm, where it is out of the mold."""
    for tilt, d in _candidates(up, params.max_tilt_deg):
        # from a voxel below the top voxel's centre: the channel opens into the pocket
        start = top - voxel_mm * d
        length = exit_mm(start, d) + _OUT_MM
        if _clear(start, d, tilt, length, obstacles, voxel_mm, params, wall_mm):
            yield tilt, d, start, length


def _vent(pocket: Pocket, up: np.ndarray, grid: VoxelGrid, obstacles: m3d.Manifold, solids: dict[str, m3d.Manifold],
          lumen: m3d.Manifold, body: BodyResult, frame: MainFrame, params: VentParams, wall: WallParams,
          rnd: int) -> Vent | None:
    """The least tilted clear vent from the pocket's top that opens neither the lumen nor a
    part into two, cut from `solids` (updated in place); None if there is none."""
    r = params.diameter_mm / 2
    exit_mm = lambda start, d: _box_exit(start, d, body, frame)  # noqa: E731
    for tilt, d, start, length in clear_routes(pocket.top, up, obstacles, exit_mm, grid.voxel_mm, params,
                                               wall.wall_mm):
        checkpoint()  # each route tried costs booleans with the lumen and the parts
        vent_solid = cylinder(start, d, length, r, _SEGMENTS)
        if (vent_solid ^ lumen).volume() > _CROSSED_MM3:
            continue  # the vent would open the core's lumen
        cut = _cut(solids, vent_solid)
        if cut is None:
            continue
        solids.update(cut)
        # the core is cut at the end (`_vented_core`); it is crossed where its plate is
        plate = body.solid("plate_gross")
        core = ["core"] if (vent_solid ^ plate).volume() > _CROSSED_MM3 else []
        return Vent(start, d, length, tilt, params.diameter_mm, pocket.volume_mm3, rnd, sorted(cut) + core)
    return None


def _angle_deg(d: np.ndarray, pull: np.ndarray | None) -> float | None:
    if pull is None:
        return None
    return math.degrees(math.acos(float(np.clip(d @ pull / np.linalg.norm(pull), -1.0, 1.0))))

