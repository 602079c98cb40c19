// PLY meshes (ascii and binary_little_endian): scene files reference meshes by path, and exports write
// point clouds and meshes in the same format. Only the elements hdrslam needs are interpreted.
#pragma once

#include <array>
#include <filesystem>
#include <vector>

#include <Eigen/Core>

namespace hdrslam {

struct PlyMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;  // vertex indices; polygons are fan-triangulated on reading
};

enum class PlyEncoding { kAscii, kBinaryLittleEndian };

// Reads `vertex` x y z (float or double; other vertex properties are skipped) and `face` with a list property
// `vertex_indices` or `vertex_index` (count uchar/char/ushort/short/int/uint, indices int/uint/short/ushort).
// Other elements are skipped. Throws hdrslam::Error naming the file (and, for ascii, the line) on malformed
// headers, truncated data, non-finite coordinates, out-of-range indices and faces with fewer than 3 vertices.
PlyMesh ReadPlyMesh(const std::filesystem::path& path);

// Writes vertices as float x y z and faces as `vertex_indices` (uchar count, int indices); atomic.
void WritePlyMesh(const std::filesystem::path& path, const PlyMesh& mesh,
                  PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian);

}  // namespace hdrslam
