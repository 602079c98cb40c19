// The surfel map's structure-of-arrays bookkeeping: adding, reading back and compacting surfels.
#include "hdrslam/slam/surfel_map.h"

#include <algorithm>

#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/soa.h"

namespace hdrslam {

void SurfelMap::Reserve(std::size_t n) {
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight}) v->reserve(n);
  colour.reserve(n);
  created.reserve(n);
  last_seen.reserve(n);
}

void SurfelMap::Clear() {
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight}) v->clear();
  colour.clear();
  created.clear();
  last_seen.clear();
}

std::size_t SurfelMap::Add(const Surfel& surfel) {
  const std::size_t i = size();
  x.push_back(surfel.position.x());
  y.push_back(surfel.position.y());
  z.push_back(surfel.position.z());
  nx.push_back(surfel.normal.x());
  ny.push_back(surfel.normal.y());
  nz.push_back(surfel.normal.z());
  radius.push_back(surfel.radius);
  weight.push_back(surfel.weight);
  colour.push_back(surfel.colour);
  created.push_back(surfel.created);
  last_seen.push_back(surfel.last_seen);
  return i;
}

Surfel SurfelMap::Get(std::size_t i) const {
  HDRSLAM_CHECK(i < size(), "SurfelMap::Get: index {} out of range (size {})", i, size());
  Surfel s;
  s.position = {x[i], y[i], z[i]};
  s.normal = {nx[i], ny[i], nz[i]};
  s.radius = radius[i];
  s.weight = weight[i];
  s.colour = colour[i];
  s.created = created[i];
  s.last_seen = last_seen[i];
  return s;
}

void SurfelMap::Set(std::size_t i, const Surfel& surfel) {
  HDRSLAM_CHECK(i < size(), "SurfelMap::Set: index {} out of range (size {})", i, size());
  x[i] = surfel.position.x();
  y[i] = surfel.position.y();
  z[i] = surfel.position.z();
  nx[i] = surfel.normal.x();
  ny[i] = surfel.normal.y();
  nz[i] = surfel.normal.z();
  radius[i] = surfel.radius;
  weight[i] = surfel.weight;
  colour[i] = surfel.colour;
  created[i] = surfel.created;
  last_seen[i] = surfel.last_seen;
}

void SurfelMap::Compact(const std::vector<std::uint8_t>& keep) {
  HDRSLAM_CHECK(keep.size() == size(), "SurfelMap::Compact: {} keep flags for {} surfels", keep.size(), size());
  // Surfels before the first dropped one stay in place (fusion drops mostly recent surfels, near the end).
  const std::size_t first = static_cast<std::size_t>(std::find(keep.begin(), keep.end(), 0) - keep.begin());
  if (first == keep.size()) return;
  // The eleven arrays are independent: compact them in parallel (each in order, so the result is deterministic).
  std::vector<float>* floats[] = {&x, &y, &z, &nx, &ny, &nz, &radius, &weight};
  ParallelFor(0, 11, [&](std::size_t a) {
    if (a < 8) CompactArray(keep, floats[a], first);
    else if (a == 8) CompactArray(keep, &colour, first);
    else if (a == 9) CompactArray(keep, &created, first);
    else CompactArray(keep, &last_seen, first);
  });
}

}  // namespace hdrslam
