"""freecadcmd: the compiled distance queries on all threads (numba's threading layer inside FreeCAD)."""

from __future__ import annotations


def queries(threads: int) -> dict:
    """Point, segment and first-entry queries on a sphere with `threads` numba threads
    (also run by the pytest side, whose answers must be the same)."""
    import manifold3d
    import numba
    import numpy as np

    from moldtools.core.geometry.distance import MeshDistance
    from moldtools.core.geometry.mesh import TriMesh

    numba.set_num_threads(threads)
    md = MeshDistance(TriMesh.from_manifold(manifold3d.Manifold.sphere(10.0, 128)))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-14.0, 14.0, (5000, 3))
    lengths = rng.uniform(0.0, 8.0, len(pts))
    d = np.array([0.3, -0.5, 0.8])
    return {"query": md.query(pts)[0].tolist(), "segments": md.segment_query(pts, d, lengths)[0].tolist(),
            "entries": md.first_within(pts, d, lengths, 0.8)[0].tolist()}


def main(args: dict) -> dict:
    import numba

    out = {"threads": numba.config.NUMBA_NUM_THREADS, "serial": queries(1),
           "parallel": queries(numba.config.NUMBA_NUM_THREADS)}
    out["threading_layer"] = numba.threading_layer()  # known once a parallel kernel has run
    return out


# freecadcmd runs this file as module "app_distance" (harness beside it); pytest imports `queries`
if __name__ in ("__main__", "app_distance"):
    import harness

    harness.run(main)
