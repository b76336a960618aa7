"""Geometry the steps share: triangle meshes and the manifold3d bridge (`mesh`), exact
point/segment-to-mesh distance (`distance`), the wall offset (`offset`), the centerline tree
type (`tree`), lumen checks and repair (`lumen`), float32-safe STL solids (`printable`), and
pictures (`render`, `exploded`)."""
