"""The main plane and the main frame (paper 3.2.1 and 4.2).

The main plane is the least-squares plane through the centerline points. The main frame maps
world (lumen) coordinates to local ones, ``local = R2 @ R1 @ (p - origin)``:

- R1 turns the main plane into the local xz-plane: the plane's normal goes to local +y
  (the smallest rotation that does so).
- R2 then turns about local y so that the trachea axis, from its last point up to its first
  (the root at the top), points along local +z. The paper's R2 aligns the whole axis with z;
  a rotation that kept the plane on xz cannot do that when the trachea leaves the plane, so
  the trachea's projection onto the main plane goes to +z and its out-of-plane part stays
  (zero for a trachea lying in the plane).

Sign of the normal (which side is "A", the +normal side): the frame is read anatomically as
x = patient right, y = anterior, z = superior (right-handed, like RAS), so A is the anterior
side. The patient's right is found from the first bifurcation below the trachea: the right
main bronchus is shorter than the left (at every age; its angles to the trachea are nearly
symmetric in young children, so length comes first); when the two lengths differ by less
than 10 % the one making the smaller angle with the trachea (the steeper one) is the right.
Directions are chords (first to last point): a skeleton's first millimetres below the carina
bend and mislead (LIDC0066: 10 mm initial directions point the wrong way). A caller that knows
the anatomy (e.g. RAS data: anterior is +y) passes ``normal_hint`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.geometry.tree import Branch, CenterlineTree

# Main bronchi whose lengths differ by less than this fraction are told apart by angle.
_LENGTH_TIE = 0.10


@dataclass
class MainFrame:
    """World <-> main-frame transform: ``local = R2 @ R1 @ (p - origin)``.

    `origin` lies on the main plane, `normal` is its unit normal (the A side), R1 takes
    `normal` to +y, R2 is a rotation about y that takes the trachea's projection to +z.
    """

    origin: np.ndarray
    normal: np.ndarray
    R1: np.ndarray
    R2: np.ndarray

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        self.normal = np.asarray(self.normal, dtype=np.float64).reshape(3)
        self.R1 = np.asarray(self.R1, dtype=np.float64).reshape(3, 3)
        self.R2 = np.asarray(self.R2, dtype=np.float64).reshape(3, 3)

    @property
    def rotation(self) -> np.ndarray:
        """R2 @ R1: its rows are the local x, y (= normal), z axes in world coordinates."""
        return self.R2 @ self.R1

    def axis(self, index: int) -> np.ndarray:
        """World direction of local axis 0 (x), 1 (y = normal) or 2 (z = trachea, up)."""
        return self.rotation[index].copy()

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points (3,) or (n, 3) -> local coordinates, same shape."""
        p = np.asarray(points, dtype=np.float64)
        return (p - self.origin) @ self.rotation.T

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Local points (3,) or (n, 3) -> world coordinates, same shape."""
        q = np.asarray(points, dtype=np.float64)
        return q @ self.rotation + self.origin

    def world_to_local(self) -> np.ndarray:
        """4x4 homogeneous matrix of `to_local`."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = -self.rotation @ self.origin
        return m

    def local_to_world(self) -> np.ndarray:
        """4x4 homogeneous matrix of `to_world` (the inverse of `world_to_local`)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = self.origin
        return m

    def to_dict(self) -> dict:
        return {
            "origin": self.origin.tolist(),
            "normal": self.normal.tolist(),
            "R1": self.R1.tolist(),
            "R2": self.R2.tolist(),
        }

    @staticmethod
    def from_dict(d: dict) -> "MainFrame":
        return MainFrame(d["origin"], d["normal"], d["R1"], d["R2"])


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector `a` to unit vector `b` (Rodrigues)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        # opposite vectors: half a turn about any axis perpendicular to a
        helper = np.eye(3)[np.argmin(np.abs(a))]
        k = np.cross(a, helper)
        k /= np.linalg.norm(k)
        return 2.0 * np.outer(k, k) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _chord(branch: Branch) -> np.ndarray:
    """Unit direction from a branch's first point to its last."""
    d = branch.points[-1] - branch.points[0]
    return d / np.linalg.norm(d)


def _main_bronchi(tree: CenterlineTree) -> tuple[Branch, list[Branch]]:
    """The branch holding the first bifurcation (the trachea, or the end of a chain of
    single children below it) and its children."""
    by_id = {b.id: b for b in tree.branches}
    b = tree.root_branch
    while len(b.children) == 1:
        b = by_id[b.children[0]]
    if len(b.children) < 2:
        raise InputError(
            "the centerline has no bifurcation, so it defines no main plane",
            fix="give the centerline of the whole tracheo-bronchial tree (trachea and bronchi)",
        )
    return b, [by_id[c] for c in b.children]


def _patient_right(tree: CenterlineTree, down: np.ndarray) -> np.ndarray:
    """A world vector pointing from the left main bronchus towards the right one."""
    _, children = _main_bronchi(tree)
    dirs = [_chord(c) for c in children]
    lengths = np.array([c.length_mm for c in children])
    order = np.argsort(lengths)
    if lengths[order[1]] - lengths[order[0]] < _LENGTH_TIE * lengths[order[1]]:
        order = np.argsort([-(d @ down) for d in dirs])  # steeper first
    right = int(order[0])
    others = [d for i, d in enumerate(dirs) if i != right]
    return dirs[right] - np.mean(others, axis=0)


def fit_main_frame(tree: CenterlineTree, normal_hint: np.ndarray | None = None) -> MainFrame:
    """Main plane (SVD least squares through all centerline points) and R1, R2 (paper 4.2).

    `normal_hint`: optional world direction on the A side; by default the anatomical rule
    of the module docstring makes A the anterior side.
    """
    pts = tree.all_points()
    origin = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - origin, full_matrices=False)
    if len(s) < 2 or s[1] < 1e-9 * max(s[0], 1.0):
        raise InputError(
            "the centerline points lie on a line, so they define no main plane",
            fix="give the centerline of the whole tracheo-bronchial tree (trachea and bronchi)",
        )
    normal = vt[2] if len(vt) == 3 else np.cross(vt[0], vt[1])
    normal = normal / np.linalg.norm(normal)

    trachea = tree.root_branch.points
    up = trachea[0] - trachea[-1]
    up_in_plane = up - (up @ normal) * normal
    if np.linalg.norm(up_in_plane) < 0.1 * np.linalg.norm(up):
        raise InputError(
            "the trachea is (nearly) perpendicular to the best-fit plane of the centerline",
            fix="check that the centerline's root is the upper end of the trachea",
        )
    z_axis = up_in_plane / np.linalg.norm(up_in_plane)

    if normal_hint is not None:
        side = float(np.asarray(normal_hint, dtype=np.float64) @ normal)
    else:
        right = _patient_right(tree, -up / np.linalg.norm(up))
        side = float(np.cross(z_axis, right) @ normal)  # anterior = superior x right
    if side < 0:
        normal = -normal

    x_axis = np.cross(normal, z_axis)  # right-handed: x = y x z
    rotation = np.vstack([x_axis, normal, z_axis])
    R1 = rotation_between(normal, np.array([0.0, 1.0, 0.0]))
    R2 = rotation @ R1.T
    return MainFrame(origin, normal, R1, R2)



def brep_to_world(shape, frame: MainFrame):
    """A cadquery Shape built in `frame`'s local coordinates (right-handed: x, y, normal),
    moved rigidly to world coordinates."""
    import cadquery as cq

    r = frame.rotation
    plane = cq.Plane(cq.Vector(*map(float, frame.origin)), cq.Vector(*map(float, r[0])), cq.Vector(*map(float, r[2])))
    return shape.transformShape(plane.rG)
