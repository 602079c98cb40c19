#!/usr/bin/env python3
"""Reads hdrslam-export mesh --texture's mesh.obj with Open3D (Debian's python3-open3d): triangles, per-corner
texture coordinates and the PNG atlas that mesh.mtl's map_Kd names.

usage: open3d_obj_check.py MESH.obj TRIANGLES SIZE
Prints 'open3d_obj_check: ok' and exits 0 when Open3D reads that many triangles, 3 texture coordinates per
triangle inside [0, 1], and one SIZE x SIZE RGB texture that is not all black; 'open3d_obj_check: skipped' (exit 0)
when Open3D is not installed; otherwise prints what differs and exits 1.
"""
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError:
    print("open3d_obj_check: skipped (no python3-open3d)")
    sys.exit(0)


def main():
    path, triangles, size = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    mesh = o3d.io.read_triangle_mesh(path, enable_post_processing=True)  # merges the per-material textures
    errors = []
    if len(mesh.triangles) != triangles:
        errors.append(f"{len(mesh.triangles)} triangles, expected {triangles}")
    uvs = np.asarray(mesh.triangle_uvs)
    if len(uvs) != 3 * triangles:
        errors.append(f"{len(uvs)} texture coordinates, expected {3 * triangles}")
    elif len(uvs) and (uvs.min() < 0 or uvs.max() > 1):
        errors.append(f"texture coordinates outside [0, 1]: {uvs.min()} .. {uvs.max()}")
    if not mesh.has_textures():
        errors.append("no texture (mesh.mtl's map_Kd not read)")
    else:
        image = np.asarray(mesh.textures[0])
        if image.shape[:2] != (size, size):
            errors.append(f"texture of {image.shape}, expected {size} x {size}")
        elif image.max() == 0:
            errors.append("the texture is all black")
    if len(mesh.triangles) and np.asarray(mesh.triangles).max() >= len(mesh.vertices):
        errors.append("a triangle index out of range")
    if errors:
        print("open3d_obj_check: " + "; ".join(errors))
        return 1
    print("open3d_obj_check: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
