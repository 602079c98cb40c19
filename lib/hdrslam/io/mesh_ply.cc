// The mesh PLY's one fixed layout, written in chunks and read back with an exact header check.
#include "hdrslam/io/mesh_ply.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include <Eigen/Geometry>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/ply.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "mesh_ply.cc packs binary records by memcpy and assumes a little-endian host"
#endif

namespace hdrslam {
namespace {

constexpr std::size_t kVertexBytes = 9 * 4 + 3 + 4 + 1;  // 44, unpadded
constexpr std::size_t kFaceBytes = 1 + 3 * 4;            // 13
constexpr const char* kFloatNames[] = {"x", "y", "z", "nx", "ny", "nz", "radiance_r", "radiance_g", "radiance_b"};

// The header lines after `format` and the comments, up to end_header (excluded).
std::vector<std::string> PropertyLines(std::size_t vertices, std::size_t faces) {
  std::vector<std::string> lines = {fmt::format("element vertex {}", vertices)};
  for (const char* name : kFloatNames) lines.push_back(fmt::format("property float {}", name));
  for (const char* name : {"red", "green", "blue"}) lines.push_back(fmt::format("property uchar {}", name));
  lines.push_back("property float color_confidence");
  lines.push_back("property uchar color_state");
  lines.push_back(fmt::format("element face {}", faces));
  lines.push_back("property list uchar int vertex_indices");
  return lines;
}

// "element NAME N" -> N, or -1.
long long ElementCount(const std::string& line, const char* name) {
  const std::string prefix = fmt::format("element {} ", name);
  if (line.rfind(prefix, 0) != 0) return -1;
  const std::string digits = line.substr(prefix.size());
  if (digits.empty() || digits.size() > 15 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stoll(digits);
}

}  // namespace

void ColouredMesh::ResizeVertices(std::size_t n) {
  positions.resize(n, Eigen::Vector3f::Zero());
  normals.resize(n, Eigen::Vector3f::UnitZ());
  radiance.resize(n, Eigen::Vector3f::Zero());
  rgb.resize(n, {0, 0, 0});
  color_confidence.resize(n, 0.0f);
  color_state.resize(n, 0);
}

double ColouredMesh::TriangleArea(std::size_t t) const {
  const auto& [a, b, c] = triangles[t];
  return 0.5 * (positions[b] - positions[a]).cast<double>().cross((positions[c] - positions[a]).cast<double>()).norm();
}

double ColouredMesh::Area() const {
  double area = 0.0;
  for (std::size_t t = 0; t < triangles.size(); ++t) area += TriangleArea(t);
  return area;
}

std::vector<MeshSample> SampleMeshByArea(const ColouredMesh& mesh, std::size_t count, std::uint64_t seed) {
  std::vector<MeshSample> samples;
  if (mesh.triangles.empty() || count == 0) return samples;
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0.0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) cumulative[t] = total += mesh.TriangleArea(t);
  if (!(total > 0)) return samples;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  samples.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const double target = uniform(rng) * total;
    const std::size_t t = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin()),
        mesh.triangles.size() - 1);
    // Uniform in the triangle: sqrt of the first variate (Osada et al. 2002).
    const double r1 = std::sqrt(uniform(rng)), r2 = uniform(rng);
    const Eigen::Vector3f bary(static_cast<float>(1.0 - r1), static_cast<float>(r1 * (1.0 - r2)),
                               static_cast<float>(r1 * r2));
    const auto& [a, b, c] = mesh.triangles[t];
    samples.push_back({bary[0] * mesh.positions[a] + bary[1] * mesh.positions[b] + bary[2] * mesh.positions[c],
                       static_cast<std::uint32_t>(t), bary});
  }
  return samples;
}

void WriteColouredMeshPly(const std::filesystem::path& path, const ColouredMesh& mesh) {
  const std::size_t n = mesh.vertex_count();
  HDRSLAM_CHECK(mesh.normals.size() == n && mesh.radiance.size() == n && mesh.rgb.size() == n &&
                    mesh.color_confidence.size() == n && mesh.color_state.size() == n,
                "WriteColouredMeshPly: per-vertex arrays of different sizes");
  std::string header = "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& comment : mesh.comments) header += "comment " + comment + "\n";
  for (const std::string& line : PropertyLines(n, mesh.triangles.size())) header += line + "\n";
  header += "end_header\n";
  WriteFileAtomic(path, [&](const std::filesystem::path& temp) {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    if (!file) ThrowFileError(path, "cannot create the output file");
    file.write(header.data(), static_cast<std::streamsize>(header.size()));
    constexpr std::size_t kChunk = 1 << 16;
    std::string buffer;
    for (std::size_t begin = 0; begin < n; begin += kChunk) {
      const std::size_t end = std::min(n, begin + kChunk);
      buffer.resize((end - begin) * kVertexBytes);
      for (std::size_t i = begin; i < end; ++i) {
        char* out = buffer.data() + (i - begin) * kVertexBytes;
        std::memcpy(out, mesh.positions[i].data(), 12);
        std::memcpy(out + 12, mesh.normals[i].data(), 12);
        std::memcpy(out + 24, mesh.radiance[i].data(), 12);
        std::memcpy(out + 36, mesh.rgb[i].data(), 3);
        std::memcpy(out + 39, &mesh.color_confidence[i], 4);
        out[43] = static_cast<char>(mesh.color_state[i]);
      }
      file.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    }
    for (std::size_t begin = 0; begin < mesh.triangles.size(); begin += kChunk) {
      const std::size_t end = std::min(mesh.triangles.size(), begin + kChunk);
      buffer.resize((end - begin) * kFaceBytes);
      for (std::size_t t = begin; t < end; ++t) {
        char* out = buffer.data() + (t - begin) * kFaceBytes;
        out[0] = 3;
        std::memcpy(out + 1, mesh.triangles[t].data(), 12);
      }
      file.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    }
    file.close();
    if (!file) ThrowFileError(path, "write error (disk full?)");
  });
}

ColouredMesh ReadColouredMeshPly(const std::filesystem::path& path) {
  CheckInputFile(path, "mesh PLY");
  std::error_code ec;
  const auto file_size = std::filesystem::file_size(path, ec);
  std::ifstream file(path, std::ios::binary);
  if (ec || !file) ThrowFileError(path, "cannot open mesh PLY");
  ColouredMesh mesh;
  std::size_t lines = 0;  // the element and property lines so far
  int line_number = 0;
  long long vertices = -1, faces = -1;
  const std::size_t pos = ReadBinaryPlyHeader(path, file, [&](const std::string& line, int number) {
    const std::size_t index = lines++;
    if (index == 0 && (vertices = ElementCount(line, "vertex")) < 0)
      ThrowFileError(path, number, "expected 'element vertex N', got '" + Excerpt(line) + "'");
    const std::vector<std::string> expected = PropertyLines(static_cast<std::size_t>(vertices), 0);
    const std::size_t face_line = expected.size() - 2;
    if (index == face_line) {
      if ((faces = ElementCount(line, "face")) < 0)
        ThrowFileError(path, number, "expected 'element face N', got '" + Excerpt(line) + "'");
      return;
    }
    if (index >= expected.size())
      ThrowFileError(path, number, "unexpected header line '" + Excerpt(line) + "' (a mesh PLY has two elements)");
    if (line != expected[index])
      ThrowFileError(path, number, "expected '" + expected[index] + "', got '" + Excerpt(line) +
                                       "' (docs/formats.md \"Mesh PLY\")");
  }, &mesh.comments, &line_number);
  if (faces < 0)
    ThrowFileError(path, line_number, "the header ends before the face element (docs/formats.md \"Mesh PLY\")");
  // Before allocating: corrupt counts must not exhaust memory.
  const unsigned long long need = static_cast<unsigned long long>(vertices) * kVertexBytes +
                                  static_cast<unsigned long long>(faces) * kFaceBytes;
  if (need != file_size - pos)
    ThrowFileError(path, fmt::format("{}: {} vertices and {} faces need {} bytes of data, the file has {}",
                                     need > file_size - pos ? "truncated" : "trailing data", vertices, faces, need,
                                     file_size - pos));
  const std::size_t n = static_cast<std::size_t>(vertices);
  mesh.ResizeVertices(n);
  mesh.triangles.resize(static_cast<std::size_t>(faces));
  std::string bytes(n * kVertexBytes, '\0');
  if (!file.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) ThrowFileError(path, "read error");
  for (std::size_t i = 0; i < n; ++i) {
    const char* in = bytes.data() + i * kVertexBytes;
    float a[10];
    std::memcpy(a, in, 36);
    std::memcpy(&a[9], in + 39, 4);
    for (int k = 0; k < 10; ++k)
      if (!std::isfinite(a[k]))
        ThrowFileError(path, fmt::format("vertex {}: {} is {} (every float must be finite)", i,
                                         k < 9 ? kFloatNames[k] : "color_confidence", a[k]));
    mesh.positions[i] = {a[0], a[1], a[2]};
    mesh.normals[i] = {a[3], a[4], a[5]};
    mesh.radiance[i] = {a[6], a[7], a[8]};
    std::memcpy(mesh.rgb[i].data(), in + 36, 3);
    mesh.color_confidence[i] = a[9];
    mesh.color_state[i] = static_cast<std::uint8_t>(in[43]);
    if (mesh.color_state[i] > 2)
      ThrowFileError(path, fmt::format("vertex {}: color_state {} is not 0, 1 or 2", i, mesh.color_state[i]));
  }
  bytes.assign(mesh.triangles.size() * kFaceBytes, '\0');
  if (!file.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) ThrowFileError(path, "read error");
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const char* in = bytes.data() + t * kFaceBytes;
    if (in[0] != 3) ThrowFileError(path, fmt::format("face {}: {} vertices (the mesh PLY holds triangles)", t, +in[0]));
    std::memcpy(mesh.triangles[t].data(), in + 1, 12);
    for (int v : mesh.triangles[t])
      if (v < 0 || static_cast<std::size_t>(v) >= n)
        ThrowFileError(path, fmt::format("face {}: vertex index {} is out of range (0..{})", t, v, n - 1));
  }
  return mesh;
}

}  // namespace hdrslam
