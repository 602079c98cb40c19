// A uniform grid over surfel centres for the mesh export's neighbour queries (trimming and vertex colour): surfels
// sorted by cell key, one range per occupied cell. Built once, queried from many threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "hdrslam/slam/surfel_ply.h"

namespace hdrslam {

// The distance from `point` to surfel i's disc (centre, normal, radius): sqrt(d_n^2 + max(0, d_t - r)^2), with d_n
// the offset along the normal and d_t the distance in the disc's plane. Metres.
double DistanceToSurfelDisc(const SurfelPlyData& surfels, std::size_t i, const Eigen::Vector3f& point);

class SurfelIndex {
 public:
  // `surfels` must outlive the index. cell_m > 0.
  SurfelIndex(const SurfelPlyData& surfels, double cell_m);

  // Calls visit(i) for every surfel whose centre lies in a cell within `radius_m` of `point` (a superset of the
  // surfels whose centre is within radius_m).
  template <typename Visit>
  void ForEachNear(const Eigen::Vector3f& point, double radius_m, Visit&& visit) const {
    const Eigen::Vector3i lo = Cell(point.array() - static_cast<float>(radius_m));
    const Eigen::Vector3i hi = Cell(point.array() + static_cast<float>(radius_m));
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const auto [begin, end] = Range(Key({x, y, z}));
          for (std::size_t k = begin; k < end; ++k) visit(static_cast<std::size_t>(order_[k]));
        }
  }

  // The smallest DistanceToSurfelDisc over surfels whose centre is within search_m (+inf when none).
  double NearestDiscDistance(const Eigen::Vector3f& point, double search_m) const;

  const SurfelPlyData& surfels() const { return surfels_; }
  double max_radius_m() const { return max_radius_m_; }

 private:
  Eigen::Vector3i Cell(const Eigen::Array3f& p) const {
    return (p * inv_cell_).floor().cast<int>().matrix();
  }
  static std::uint64_t Key(const Eigen::Vector3i& c) {  // 21 bits per axis (cells of 1 cm: +-10 km)
    constexpr std::uint64_t kMask = (1u << 21) - 1;
    return ((static_cast<std::uint64_t>(c.x()) & kMask) << 42) | ((static_cast<std::uint64_t>(c.y()) & kMask) << 21) |
           (static_cast<std::uint64_t>(c.z()) & kMask);
  }
  std::pair<std::size_t, std::size_t> Range(std::uint64_t key) const;

  const SurfelPlyData& surfels_;
  float inv_cell_ = 1.0f;
  double max_radius_m_ = 0.0;
  std::vector<std::uint64_t> cell_keys_;    // occupied cells, sorted
  std::vector<std::uint32_t> cell_begin_;   // per occupied cell (+1 sentinel): its first entry in order_
  std::vector<std::uint32_t> order_;        // surfel indices sorted by cell key
};

}  // namespace hdrslam
