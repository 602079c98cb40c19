// The surfel map (section 4.2, after Keller et al. 2013), stored as structure-of-arrays so that the per-frame
// kernels (splatting, association, fusion) stream through contiguous floats. 48 bytes per surfel: position,
// normal, radius, weight (confidence), the 64-bit HDR colour, creation and last-update frame indices.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "hdrslam/slam/hdr_colour.h"

namespace hdrslam {

struct Surfel {  // one surfel, for adding and for tests (the map does not store this struct)
  Eigen::Vector3f position{0, 0, 0};  // world frame, metres
  Eigen::Vector3f normal{0, 0, 1};    // world frame, unit
  float radius = 0.0f;                // metres
  float weight = 0.0f;                // Keller's confidence: accumulated geometric weight
  HdrColour colour;
  std::uint32_t created = 0;    // frame index of creation
  std::uint32_t last_seen = 0;  // frame index of the last update
};

class SurfelMap {
 public:
  std::size_t size() const { return x.size(); }
  bool empty() const { return x.empty(); }
  void Reserve(std::size_t n);
  void Clear();
  std::size_t Add(const Surfel& surfel);  // returns the new index
  Surfel Get(std::size_t i) const;
  void Set(std::size_t i, const Surfel& surfel);
  // Keeps the surfels whose keep[i] is true, in order (indices change).
  void Compact(const std::vector<std::uint8_t>& keep);

  static constexpr std::size_t kBytesPerSurfel = 8 * sizeof(float) + sizeof(HdrColour) + 2 * sizeof(std::uint32_t);
  std::size_t bytes() const { return size() * kBytesPerSurfel; }  // payload (excluding vector slack)

  // Structure of arrays, all of size(); kernels index them directly.
  std::vector<float> x, y, z;     // position, world frame, metres
  std::vector<float> nx, ny, nz;  // unit normal, world frame
  std::vector<float> radius;      // metres
  std::vector<float> weight;      // confidence
  std::vector<HdrColour> colour;
  std::vector<std::uint32_t> created, last_seen;
};
static_assert(SurfelMap::kBytesPerSurfel <= 48, "the issue's bound: <= 48 bytes per surfel");

}  // namespace hdrslam
