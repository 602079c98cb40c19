// The surfel map's structure-of-arrays bookkeeping: adding, reading back and compacting surfels, and the block
// table (box, largest radius, oldest unstable last update per block of 64 surfels and per group of 64 blocks)
// that every change keeps up to date.
#include "hdrslam/slam/surfel_map.h"

#include <algorithm>
#include <limits>

#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr std::uint32_t kNoUnstable = std::numeric_limits<std::uint32_t>::max();

SurfelBounds EmptyBoundsValue() { return SurfelBounds{{kInf, kInf, kInf}, {-kInf, -kInf, -kInf}, 0.0f, kNoUnstable}; }

void Include(const SurfelBounds& b, SurfelBounds* into) {
  for (int a = 0; a < 3; ++a) {
    into->lo[a] = std::min(into->lo[a], b.lo[a]);
    into->hi[a] = std::max(into->hi[a], b.hi[a]);
  }
  into->max_radius = std::max(into->max_radius, b.max_radius);
  into->unstable_seen = std::min(into->unstable_seen, b.unstable_seen);
}

// Surfel i of `map` into `into` (a NaN coordinate leaves the box as it was: such a surfel is never drawn or
// projected, as every test on it fails).
inline void IncludeSurfel(const SurfelMap& map, std::size_t i, float stable_weight, SurfelBounds* into) {
  const float p[3] = {map.x[i], map.y[i], map.z[i]};
  for (int a = 0; a < 3; ++a) {
    into->lo[a] = std::min(into->lo[a], p[a]);
    into->hi[a] = std::max(into->hi[a], p[a]);
  }
  into->max_radius = std::max(into->max_radius, map.radius[i]);
  if (map.weight[i] < stable_weight) into->unstable_seen = std::min(into->unstable_seen, map.last_seen[i]);
}

// Keeps the entries of `values` from `first` on whose slot is not a tombstone (`dead`: the map's bitmap), in
// order; whole blocks without one move at once.
template <typename T>
void CompactLive(const std::vector<std::uint64_t>& dead, std::size_t first, std::vector<T>* values) {
  T* v = values->data();
  const std::size_t n = values->size();
  std::size_t out = first, i = first;
  while (i < n) {
    const std::size_t word = i >> 6, block_end = std::min(n, (word + 1) << 6);
    const std::uint64_t bits = word < dead.size() ? dead[word] : 0;
    if (bits == 0) {  // no tombstone in the rest of this block
      if (out != i) std::copy(v + i, v + block_end, v + out);
      out += block_end - i;
      i = block_end;
      continue;
    }
    for (; i < block_end; ++i)
      if (((bits >> (i & 63)) & 1u) == 0) v[out++] = v[i];
  }
  values->resize(out);
}

}  // namespace

void SurfelMap::Reserve(std::size_t n) {
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight}) v->reserve(n);
  colour.reserve(n);
  created.reserve(n);
  last_seen.reserve(n);
  blocks_.reserve((n >> kBlockShift) + 1);
  groups_.reserve((n >> (kBlockShift + kGroupShift)) + 1);
}

void SurfelMap::ReserveForGrowth(std::size_t n) {
  if (x.capacity() >= n) return;
  Reserve(std::max(n, size() + size() / 16 + 4096));
}

std::size_t SurfelMap::capacity_bytes() const {
  std::size_t bytes = colour.capacity() * sizeof(HdrColour) +
                      (created.capacity() + last_seen.capacity()) * sizeof(std::uint32_t);
  for (const auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight}) bytes += v->capacity() * sizeof(float);
  return bytes;
}

std::size_t SurfelMap::bookkeeping_bytes() const {
  return (blocks_.capacity() + groups_.capacity()) * sizeof(SurfelBounds) +
         dead_bits_.capacity() * sizeof(std::uint64_t) + removed_blocks_.capacity() * sizeof(std::uint32_t);
}

void SurfelMap::Clear() {
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight}) v->clear();
  colour.clear();
  created.clear();
  last_seen.clear();
  blocks_.clear();
  groups_.clear();
  covered_ = 0;
  dead_bits_.clear();
  dead_ = 0;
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
  if (!chunked_) return i;
  if (covered_ != i) {  // surfels appended directly before this one
    BoundsChanged(covered_, i + 1);
    return i;
  }
  // Extend the last block and group by the new surfel.
  const std::size_t b = i >> kBlockShift, g = b >> kGroupShift;
  if (blocks_.size() <= b) blocks_.push_back(EmptyBoundsValue());
  if (groups_.size() <= g) groups_.push_back(EmptyBoundsValue());
  IncludeSurfel(*this, i, stable_weight_, &blocks_[b]);
  Include(blocks_[b], &groups_[g]);
  covered_ = i + 1;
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
  if (i < covered_) BoundsChanged(i, i + 1);
}

void SurfelMap::Compact(const std::vector<std::uint8_t>& keep, std::size_t first_dropped) {
  HDRSLAM_CHECK(keep.size() == size(), "SurfelMap::Compact: {} keep flags for {} surfels", keep.size(), size());
  // Surfels before the first dropped one stay in place (fusion drops mostly recent surfels, near the end).
  const std::size_t first =
      first_dropped != kFind ? std::min(first_dropped, keep.size())
                             : static_cast<std::size_t>(std::find(keep.begin(), keep.end(), 0) - keep.begin());
  // The dropped surfels become tombstones (only in the bitmap: they go at once), then every tombstone goes.
  for (std::size_t i = first; i < keep.size(); ++i)
    if (!keep[i] && alive(i)) {
      if (dead_bits_.size() <= (i >> kBlockShift)) dead_bits_.resize((i >> kBlockShift) + 1, 0);
      dead_bits_[i >> kBlockShift] |= std::uint64_t{1} << (i & (kBlockSurfels - 1));
      ++dead_;
    }
  CompactDead();
}

void SurfelMap::CompactDead() {
  std::size_t first = 0;
  while (first < dead_bits_.size() && dead_bits_[first] == 0) ++first;
  if (first == dead_bits_.size()) return;
  CompactFrom((first << kBlockShift) + static_cast<std::size_t>(__builtin_ctzll(dead_bits_[first])));
}

void SurfelMap::SetCompactionSlack(double slack) {
  HDRSLAM_CHECK(slack >= 0.0 && slack < 1.0, "SurfelMap::SetCompactionSlack: {} is not in [0, 1)", slack);
  compaction_slack_ = slack;
}

void SurfelMap::Remove(std::vector<std::uint32_t>* indices) {
  std::vector<std::uint32_t>& list = *indices;
  if (list.empty()) return;
  std::sort(list.begin(), list.end());
  const std::size_t n = size();
  HDRSLAM_CHECK(list.back() < n, "SurfelMap::Remove: index {} out of range (size {})", list.back(), n);
  for (std::size_t k = 0; k < list.size(); ++k)  // checked before any change
    HDRSLAM_CHECK((k == 0 || list[k] != list[k - 1]) && alive(list[k]),
                  "SurfelMap::Remove: surfel {} is already removed (or listed twice)", list[k]);
  if (dead_bits_.size() <= (list.back() >> kBlockShift)) dead_bits_.resize((list.back() >> kBlockShift) + 1, 0);
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  removed_blocks_.clear();
  for (std::uint32_t i : list) {
    dead_bits_[i >> kBlockShift] |= std::uint64_t{1} << (i & (kBlockSurfels - 1));
    x[i] = y[i] = z[i] = kNaN;
    radius[i] = 0.0f;
    weight[i] = kNaN;
    if (i < covered_ && (removed_blocks_.empty() || removed_blocks_.back() != (i >> kBlockShift)))
      removed_blocks_.push_back(i >> kBlockShift);
  }
  dead_ += list.size();
  BlocksChanged(removed_blocks_);  // the summaries without the tombstones

  // The longest suffix from a block's start whose tombstones reach the slack (with no slack: any tombstone).
  std::size_t dead_in_suffix = 0, start = kFind;
  for (std::size_t word = dead_bits_.size(); word-- > 0;) {
    dead_in_suffix += static_cast<std::size_t>(__builtin_popcountll(dead_bits_[word]));
    const std::size_t slots = n - (word << kBlockShift);
    if (dead_in_suffix > 0 && static_cast<double>(dead_in_suffix) >= compaction_slack_ * static_cast<double>(slots))
      start = word;
  }
  if (start == kFind) return;
  while (dead_bits_[start] == 0) ++start;  // the suffix's first tombstone
  CompactFrom((start << kBlockShift) + static_cast<std::size_t>(__builtin_ctzll(dead_bits_[start])));
}

void SurfelMap::CompactFrom(std::size_t first) {
  std::size_t removed = 0;
  for (std::size_t word = first >> kBlockShift; word < dead_bits_.size(); ++word)
    removed += static_cast<std::size_t>(__builtin_popcountll(dead_bits_[word]));
  // The eleven arrays are independent: compact them in parallel (each in order, so the result is deterministic).
  std::vector<float>* floats[] = {&x, &y, &z, &nx, &ny, &nz, &radius, &weight};
  ParallelFor(0, 11, [&](std::size_t a) {
    if (a < 8) CompactLive(dead_bits_, first, floats[a]);
    else if (a == 8) CompactLive(dead_bits_, first, &colour);
    else if (a == 9) CompactLive(dead_bits_, first, &created);
    else CompactLive(dead_bits_, first, &last_seen);
  });
  // No tombstone from `first` on now (the bits below it in its word stay).
  const std::size_t word = first >> kBlockShift;
  if (word < dead_bits_.size()) {
    dead_bits_[word] &= (std::uint64_t{1} << (first & (kBlockSurfels - 1))) - 1;
    dead_bits_.resize(word + 1);
  }
  while (!dead_bits_.empty() && dead_bits_.back() == 0) dead_bits_.pop_back();
  dead_ -= removed;
  ++compactions_;
  // The blocks from the first dropped surfel's on hold other surfels now.
  covered_ = std::min(covered_, first);
  RecomputeBlocks(covered_ >> kBlockShift, (size() + kBlockSurfels - 1) >> kBlockShift);
}

void SurfelMap::SetChunked(bool chunked) {
  if (chunked == chunked_) return;
  chunked_ = chunked;
  blocks_.clear();
  groups_.clear();
  covered_ = 0;
  if (chunked_) RecomputeBlocks(0, (size() + kBlockSurfels - 1) >> kBlockShift);
}

void SurfelMap::BoundsChanged(std::size_t first, std::size_t last) {
  if (!chunked_) return;
  last = std::min(last, size());
  if (first >= last && last <= covered_) return;
  RecomputeBlocks(std::min(first, covered_) >> kBlockShift, (last + kBlockSurfels - 1) >> kBlockShift);
}

void SurfelMap::SetStableWeight(float stable_weight) {
  if (stable_weight == stable_weight_) return;
  stable_weight_ = stable_weight;
  RecomputeBlocks(0, blocks_.size());
}

void SurfelMap::RecomputeBlocks(std::size_t first_block, std::size_t end_block) {
  if (!chunked_) return;
  const std::size_t n = size();
  end_block = std::min(end_block, (n + kBlockSurfels - 1) >> kBlockShift);
  first_block = std::min(first_block, covered_ >> kBlockShift);  // never leave a hole below the covered surfels
  const std::size_t new_covered = std::max(covered_, std::min(n, end_block << kBlockShift));
  const std::size_t blocks = (new_covered + kBlockSurfels - 1) >> kBlockShift;
  blocks_.resize(blocks);  // shrinks after a compaction
  groups_.resize((blocks + kGroupBlocks - 1) >> kGroupShift);
  const std::size_t count = std::min(blocks, std::max(end_block, first_block)) - std::min(first_block, blocks);
  covered_ = new_covered;
  if (count == 0) return;
  constexpr std::size_t kSerial = 256;  // blocks below which threads cost more than they save
  if (count < kSerial) {
    for (std::size_t b = first_block; b < first_block + count; ++b) RecomputeBlock(b);
  } else {
    const std::size_t tasks = 64;
    ParallelFor(0, tasks, [&](std::size_t t) {
      for (std::size_t b = first_block + count * t / tasks, end = first_block + count * (t + 1) / tasks; b < end; ++b)
        RecomputeBlock(b);
    });
  }
  for (std::size_t g = first_block >> kGroupShift, g_end = ((first_block + count - 1) >> kGroupShift) + 1; g < g_end; ++g)
    RecomputeGroup(g);
}

void SurfelMap::BlocksChanged(const std::vector<std::uint32_t>& blocks) {
  if (!chunked_) return;
  const std::size_t limit = (covered_ + kBlockSurfels - 1) >> kBlockShift;
  auto block = [&](std::size_t k) {
    HDRSLAM_CHECK(blocks[k] < limit, "SurfelMap::BlocksChanged: block {} beyond the {} covered", blocks[k], limit);
    RecomputeBlock(blocks[k]);
  };
  if (blocks.size() < 256) {
    for (std::size_t k = 0; k < blocks.size(); ++k) block(k);
  } else {
    const std::size_t tasks = 64;
    ParallelFor(0, tasks, [&](std::size_t t) {
      for (std::size_t k = blocks.size() * t / tasks, end = blocks.size() * (t + 1) / tasks; k < end; ++k) block(k);
    });
  }
  std::size_t last_group = ~std::size_t{0};
  for (std::uint32_t b : blocks) {
    const std::size_t g = b >> kGroupShift;
    if (g != last_group) RecomputeGroup(g);
    last_group = g;
  }
}

void SurfelMap::RecomputeBlock(std::size_t b) {
  SurfelBounds s = EmptyBoundsValue();
  for (std::size_t i = b << kBlockShift, end = std::min(covered_, (b + 1) << kBlockShift); i < end; ++i)
    IncludeSurfel(*this, i, stable_weight_, &s);
  blocks_[b] = s;
}

void SurfelMap::RecomputeGroup(std::size_t g) {
  SurfelBounds s = EmptyBoundsValue();
  for (std::size_t b = g << kGroupShift, end = std::min(blocks_.size(), (g + 1) << kGroupShift); b < end; ++b)
    Include(blocks_[b], &s);
  groups_[g] = s;
}

}  // namespace hdrslam
