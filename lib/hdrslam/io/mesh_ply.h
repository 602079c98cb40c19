// The exported HDR mesh (docs/formats.md "Mesh PLY"): a triangle mesh whose vertices carry linear radiance, a
// tonemapped colour, the colour's confidence and state. Here (io/), so that export/ writes it and eval/ reads it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace hdrslam {

// color_state of a vertex: as the surfel PLY's (0 valid, 1 always underexposed, 2 always overexposed).
struct ColouredMesh {
  std::vector<Eigen::Vector3f> positions;           // world frame, metres
  std::vector<Eigen::Vector3f> normals;             // unit
  std::vector<Eigen::Vector3f> radiance;            // linear, the model's scale; 0 where invalid
  std::vector<std::array<std::uint8_t, 3>> rgb;     // tonemapped sRGB
  std::vector<float> color_confidence;              // 0 where invalid
  std::vector<std::uint8_t> color_state;
  std::vector<std::array<int, 3>> triangles;        // vertex indices, counter-clockwise seen from the normal side
  std::vector<std::string> comments;                // header comments, without "comment "

  std::size_t vertex_count() const { return positions.size(); }
  void ResizeVertices(std::size_t n);  // every per-vertex array to n
  double TriangleArea(std::size_t t) const;
  double Area() const;  // m^2
};

// Points drawn uniformly by area over the triangles (fixed seed: the same mesh gives the same points).
struct MeshSample {
  Eigen::Vector3f position;
  std::uint32_t triangle = 0;
  Eigen::Vector3f barycentric;  // weights of the triangle's vertices 0, 1, 2
};
std::vector<MeshSample> SampleMeshByArea(const ColouredMesh& mesh, std::size_t count, std::uint64_t seed = 1);

// Binary little-endian PLY: vertex float x y z nx ny nz radiance_r radiance_g radiance_b, uchar red green blue,
// float color_confidence, uchar color_state; face list uchar int vertex_indices. Atomic (AtomicFile).
void WriteColouredMeshPly(const std::filesystem::path& path, const ColouredMesh& mesh);

// Reads a file of exactly that layout (comments may vary). Throws hdrslam::Error naming the file (and the header
// line) on any other header, truncated data, non-finite values, a color_state outside 0..2, faces that are not
// triangles or indices out of range.
ColouredMesh ReadColouredMeshPly(const std::filesystem::path& path);

}  // namespace hdrslam
