#!/usr/bin/env python3
"""Reads an exported PLY with Open3D (Debian's python3-open3d) and compares it with the expected vertices.

usage: open3d_check.py MODEL.ply EXPECTED.txt   (EXPECTED: one 'x y z red green blue' line per vertex, in order)
Prints 'open3d_check: ok' and exits 0 when the count, every position (1e-6 m) and every colour (exact, 8 bits)
match; otherwise prints what differs and exits 1.
"""
import sys

import numpy as np
import open3d as o3d


def main():
    ply, expected_path = sys.argv[1], sys.argv[2]
    expected = np.loadtxt(expected_path, ndmin=2)
    cloud = o3d.io.read_point_cloud(ply, format="ply")
    points = np.asarray(cloud.points)
    colours = np.rint(np.asarray(cloud.colors) * 255.0)
    errors = []
    if len(points) != len(expected):
        errors.append(f"{len(points)} points, expected {len(expected)}")
    elif len(points) == 0:
        errors.append("no points")
    else:
        if not cloud.has_colors():
            errors.append("no colours")
        if not cloud.has_normals():
            errors.append("no normals")
        position_error = np.abs(points - expected[:, :3]).max()
        if position_error > 1e-6:
            errors.append(f"positions differ by up to {position_error} m")
        if cloud.has_colors():
            wrong = np.nonzero(np.any(colours != expected[:, 3:6], axis=1))[0]
            if len(wrong):
                i = wrong[0]
                errors.append(f"{len(wrong)} colours differ, first vertex {i}: {colours[i]} != {expected[i, 3:6]}")
    if errors:
        print("open3d_check: " + "; ".join(errors))
        return 1
    print(f"open3d_check: ok ({len(points)} points)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
