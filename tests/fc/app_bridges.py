"""freecadcmd: TriMesh <-> Mesh.Mesh and cadquery <-> Part.Shape round trips, with timings."""

from __future__ import annotations

import sys
import time

import harness


def main(args: dict) -> dict:
    import numpy as np

    import FreeCAD
    import Part
    import manifold3d
    import scipy.spatial

    from moldtools.core.geometry.lumen import load_lumen
    from moldtools.core.geometry.mesh import TriMesh
    from moldtools.fc.mesh_bridge import from_fc_mesh, to_fc_mesh

    out: dict = {
        "numpy_version": np.__version__,
        "numpy_file": np.__file__,
        "scipy_file": scipy.spatial.__file__,
        "manifold3d_file": manifold3d.__file__,
        "sys_path_head": sys.path[:3],
        "freecad_version": FreeCAD.Version()[:3],
    }
    meshes = {"lidc": load_lumen(args["lumen"])[0],
              "sphere": TriMesh.from_manifold(manifold3d.Manifold.sphere(10.0, 632))}
    for name, mesh in meshes.items():
        t = time.perf_counter()
        fc = to_fc_mesh(mesh)
        t_to = time.perf_counter() - t
        t = time.perf_counter()
        back = from_fc_mesh(fc)
        t_from = time.perf_counter() - t
        out[name] = {
            "triangles": mesh.n_faces, "volume": mesh.volume(),
            "fc_facets": fc.CountFacets, "fc_points": fc.CountPoints, "fc_volume": fc.Volume,
            "fc_solid": fc.isSolid(), "fc_nonmanifold": fc.hasNonManifolds(),
            "back_faces": back.n_faces, "back_volume": back.volume(), "back_watertight": back.is_watertight(),
            "max_vertex_error": float(np.abs(np.sort(back.vertices, axis=0) - np.sort(mesh.vertices, axis=0)).max())
            if len(back.vertices) == len(mesh.vertices) else None,
            "to_fc_s": t_to, "from_fc_s": t_from,
        }

    t = time.perf_counter()
    import cadquery as cq
    out["cadquery_import_s"] = time.perf_counter() - t
    from moldtools.fc.brep_bridge import cq_to_part, part_to_cq

    plate = cq.Workplane("XY").box(40, 30, 5).faces(">Z").workplane().hole(6).edges("|Z").fillet(2).val()
    t = time.perf_counter()
    part = cq_to_part(plate)
    out["cq_to_part_s"] = time.perf_counter() - t
    out["plate"] = {"cq_volume": plate.Volume(), "cq_faces": len(plate.Faces()),
                    "part_volume": part.Volume, "part_faces": len(part.Faces), "part_valid": part.isValid(),
                    "part_solids": len(part.Solids)}
    cyl = Part.makeCylinder(3.0, 10.0)
    t = time.perf_counter()
    back = part_to_cq(cyl)
    out["part_to_cq_s"] = time.perf_counter() - t
    out["cylinder"] = {"part_volume": cyl.Volume, "cq_volume": back.Volume(), "cq_valid": back.isValid(),
                       "cq_type": back.ShapeType()}
    return out


harness.run(main)
