#!/usr/bin/env python3
"""Reads hdrslam-export's mesh.ply with Open3D (Debian's python3-open3d): vertices, triangles and colours.

usage: open3d_mesh_check.py MESH.ply VERTICES TRIANGLES
Prints 'open3d_mesh_check: ok' and exits 0 when Open3D reads that many vertices and triangles, with vertex colours
and normals, every index in range; otherwise prints what differs and exits 1.
"""
import sys

import numpy as np
import open3d as o3d


def main():
    path, vertices, triangles = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    mesh = o3d.io.read_triangle_mesh(path)
    errors = []
    if len(mesh.vertices) != vertices:
        errors.append(f"{len(mesh.vertices)} vertices, expected {vertices}")
    if len(mesh.triangles) != triangles:
        errors.append(f"{len(mesh.triangles)} triangles, expected {triangles}")
    if not mesh.has_vertex_colors():
        errors.append("no vertex colours")
    if not mesh.has_vertex_normals():
        errors.append("no vertex normals")
    if len(mesh.triangles) and np.asarray(mesh.triangles).max() >= len(mesh.vertices):
        errors.append("a triangle index out of range")
    if errors:
        print("open3d_mesh_check: " + "; ".join(errors))
        return 1
    print("open3d_mesh_check: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
