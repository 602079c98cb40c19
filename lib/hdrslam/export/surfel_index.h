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

// Each surfel is entered in every cell its disc's bounding box (centre +- radius) overlaps, so a query visits only
// the cells within its radius, however large the biggest disc.
class SurfelIndex {
 public:
  // `surfels` must outlive the index. cell_m > 0.
  SurfelIndex(const SurfelPlyData& surfels, double cell_m);

  // Calls visit(i) once for every surfel whose disc's bounding box overlaps a cell within `radius_m` of `point`
  // (a superset of the surfels whose disc is within radius_m of the point). visit returns false to stop.
  template <typename Visit>
  void ForEachNear(const Eigen::Vector3f& point, double radius_m, Visit&& visit) const {
    const Eigen::Vector3i lo = Cell(point.array() - static_cast<float>(radius_m));
    const Eigen::Vector3i hi = Cell(point.array() + static_cast<float>(radius_m));
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const auto [begin, end] = Range(Key({x, y, z}));
          for (std::size_t k = begin; k < end; ++k) {
            const std::size_t i = order_[k];
            // Once per query: only in the first cell (lowest x, y, z) shared by the disc's box and the query's.
            const Eigen::Vector3i first = Cell(Position(i) - surfels_.radius[i]).cwiseMax(lo);
            if (first != Eigen::Vector3i(x, y, z)) continue;
            if (!visit(i)) return;
          }
        }
  }

  // The smallest DistanceToSurfelDisc over all surfels, if it is <= search_m; else +inf.
  double NearestDiscDistance(const Eigen::Vector3f& point, double search_m) const;
  // Whether some disc lies within distance_m of the point (stops at the first).
  bool AnyDiscWithin(const Eigen::Vector3f& point, double distance_m) const;

  const SurfelPlyData& surfels() const { return surfels_; }

 private:
  Eigen::Array3f Position(std::size_t i) const { return {surfels_.x[i], surfels_.y[i], surfels_.z[i]}; }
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
  std::vector<std::uint64_t> cell_keys_;    // occupied cells, sorted
  std::vector<std::uint32_t> cell_begin_;   // per occupied cell (+1 sentinel): its first entry in order_
  std::vector<std::uint32_t> order_;        // surfel indices by cell key (a surfel once per cell it overlaps)
};

}  // namespace hdrslam
