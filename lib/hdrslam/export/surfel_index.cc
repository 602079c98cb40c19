#include "hdrslam/export/surfel_index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "hdrslam/util/error.h"

namespace hdrslam {

double DistanceToSurfelDisc(const SurfelPlyData& s, std::size_t i, const Eigen::Vector3f& point) {
  const Eigen::Vector3f offset = point - Eigen::Vector3f(s.x[i], s.y[i], s.z[i]);
  const Eigen::Vector3f normal(s.nx[i], s.ny[i], s.nz[i]);
  const float along = offset.dot(normal);
  const float in_plane = (offset - along * normal).norm();
  const float outside = std::max(0.0f, in_plane - s.radius[i]);
  return std::sqrt(static_cast<double>(along) * along + static_cast<double>(outside) * outside);
}

SurfelIndex::SurfelIndex(const SurfelPlyData& surfels, double cell_m) : surfels_(surfels) {
  HDRSLAM_CHECK(cell_m > 0 && std::isfinite(cell_m), "SurfelIndex: cell_m must be > 0, got {}", cell_m);
  HDRSLAM_CHECK(surfels.size() < std::numeric_limits<std::uint32_t>::max(), "SurfelIndex: too many surfels");
  inv_cell_ = static_cast<float>(1.0 / cell_m);
  const std::size_t n = surfels.size();
  std::vector<std::uint64_t> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    keys[i] = Key(Cell(Eigen::Array3f(surfels.x[i], surfels.y[i], surfels.z[i])));
    max_radius_m_ = std::max(max_radius_m_, static_cast<double>(surfels.radius[i]));
  }
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0u);
  std::sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
    return keys[a] != keys[b] ? keys[a] < keys[b] : a < b;
  });
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t key = keys[order_[k]];
    if (cell_keys_.empty() || cell_keys_.back() != key) {
      cell_keys_.push_back(key);
      cell_begin_.push_back(static_cast<std::uint32_t>(k));
    }
  }
  cell_begin_.push_back(static_cast<std::uint32_t>(n));
}

std::pair<std::size_t, std::size_t> SurfelIndex::Range(std::uint64_t key) const {
  const auto it = std::lower_bound(cell_keys_.begin(), cell_keys_.end(), key);
  if (it == cell_keys_.end() || *it != key) return {0, 0};
  const std::size_t c = static_cast<std::size_t>(it - cell_keys_.begin());
  return {cell_begin_[c], cell_begin_[c + 1]};
}

double SurfelIndex::NearestDiscDistance(const Eigen::Vector3f& point, double search_m) const {
  double best = std::numeric_limits<double>::infinity();
  ForEachNear(point, search_m, [&](std::size_t i) { best = std::min(best, DistanceToSurfelDisc(surfels_, i, point)); });
  return best;
}

}  // namespace hdrslam
