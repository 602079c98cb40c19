// PLY meshes (ascii and binary_little_endian): scene files reference meshes by path, and exports write
// point clouds and meshes in the same format. Only the elements hdrslam needs are interpreted.
#pragma once

#include <array>
#include <filesystem>
#include <functional>
#include <istream>
#include <string>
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

// The header of hdrslam's own fixed-layout PLYs (surfel and mesh PLY): reads lines up to `end_header`; the first
// must be `ply`, the second `format binary_little_endian 1.0`; `comment` lines go to `comments` (text after
// "comment "), `obj_info` lines are skipped, and every other line is handed to `on_line(text, line_number)` in
// order, which throws for a line it does not expect. Throws hdrslam::Error naming the file (and line). Returns
// the header's size in bytes; `last_line` gets the number of the end_header line.
std::size_t ReadBinaryPlyHeader(const std::filesystem::path& path, std::istream& file,
                                const std::function<void(const std::string&, int)>& on_line,
                                std::vector<std::string>* comments, int* last_line);

}  // namespace hdrslam
