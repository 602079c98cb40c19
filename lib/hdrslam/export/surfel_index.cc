#include "hdrslam/export/surfel_index.h"

#include <algorithm>
#include <cmath>
#include <limits>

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
  std::vector<std::pair<std::uint64_t, std::uint32_t>> entries;
  entries.reserve(surfels.size() * 4);
  for (std::size_t i = 0; i < surfels.size(); ++i) {
    const Eigen::Vector3i lo = Cell(Position(i) - surfels.radius[i]), hi = Cell(Position(i) + surfels.radius[i]);
    HDRSLAM_CHECK(((hi - lo).array() < 1024).all(), "SurfelIndex: surfel {} spans more than 1024 cells", i);
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) entries.push_back({Key({x, y, z}), static_cast<std::uint32_t>(i)});
  }
  HDRSLAM_CHECK(entries.size() < std::numeric_limits<std::uint32_t>::max(), "SurfelIndex: too many entries");
  std::sort(entries.begin(), entries.end());
  order_.resize(entries.size());
  for (std::size_t k = 0; k < entries.size(); ++k) {
    order_[k] = entries[k].second;
    if (cell_keys_.empty() || cell_keys_.back() != entries[k].first) {
      cell_keys_.push_back(entries[k].first);
      cell_begin_.push_back(static_cast<std::uint32_t>(k));
    }
  }
  cell_begin_.push_back(static_cast<std::uint32_t>(entries.size()));
}

std::pair<std::size_t, std::size_t> SurfelIndex::Range(std::uint64_t key) const {
  const auto it = std::lower_bound(cell_keys_.begin(), cell_keys_.end(), key);
  if (it == cell_keys_.end() || *it != key) return {0, 0};
  const std::size_t c = static_cast<std::size_t>(it - cell_keys_.begin());
  return {cell_begin_[c], cell_begin_[c + 1]};
}

double SurfelIndex::NearestDiscDistance(const Eigen::Vector3f& point, double search_m) const {
  double best = std::numeric_limits<double>::infinity();
  ForEachNear(point, search_m, [&](std::size_t i) {
    best = std::min(best, DistanceToSurfelDisc(surfels_, i, point));
    return true;
  });
  return best <= search_m ? best : std::numeric_limits<double>::infinity();
}

bool SurfelIndex::AnyDiscWithin(const Eigen::Vector3f& point, double distance_m) const {
  bool found = false;
  ForEachNear(point, distance_m, [&](std::size_t i) { return !(found = DistanceToSurfelDisc(surfels_, i, point) <= distance_m); });
  return found;
}

}  // namespace hdrslam
