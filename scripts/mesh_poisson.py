#!/usr/bin/env python3
"""The study's baseline mesher (docs/export.md "Choosing the mesher"): Open3D's screened Poisson reconstruction
(Kazhdan & Hoppe 2013, the same code as Open3D's C++ library) of a surfel PLY's positions and normals, then the
usual density trim: vertices whose Poisson density is below the --trim quantile are removed.

usage: mesh_poisson.py MODEL.ply OUT.ply [--depth D] [--trim Q]
Run with Debian's python3-open3d (/usr/bin/python3). Prints 'poisson: N vertices, M triangles, S s'.
"""
import argparse
import sys
import time

import numpy as np
import open3d as o3d


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("model")
    parser.add_argument("output")
    parser.add_argument("--depth", type=int, default=10, help="octree depth (default 10)")
    parser.add_argument("--trim", type=float, default=0.05, help="density quantile removed (default 0.05)")
    args = parser.parse_args()
    cloud = o3d.io.read_point_cloud(args.model, format="ply")
    if not cloud.has_normals() or len(cloud.points) == 0:
        print(f"{args.model}: no points with normals", file=sys.stderr)
        return 1
    start = time.time()
    mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=args.depth)
    densities = np.asarray(densities)
    if args.trim > 0:
        mesh.remove_vertices_by_mask(densities < np.quantile(densities, args.trim))
    seconds = time.time() - start
    mesh.compute_vertex_normals()
    o3d.io.write_triangle_mesh(args.output, mesh, write_ascii=False, write_vertex_colors=False)
    print(f"poisson: {len(mesh.vertices)} vertices, {len(mesh.triangles)} triangles, {seconds:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
