// The surfel map (section 4.2, after Keller et al. 2013), stored as structure-of-arrays so that the per-frame
// kernels (splatting, association, fusion) stream through contiguous floats. 48 bytes per surfel: position,
// normal, radius, weight (confidence), the 64-bit HDR colour, creation and last-update frame indices.
//
// Chunks (issue 22, item 1): the arrays stay in creation order (the order the PLY documents, and the order every
// kernel's ties follow), cut into blocks of kBlockSurfels consecutive surfels; each block keeps the box around
// its surfels' positions, their largest radius and the oldest last update of its unstable surfels, and groups of
// kGroupBlocks blocks keep the same over their blocks. A surfel's index range within one frame's new surfels is
// a strip of that frame's pixels, so a block lies in a small part of the space; prediction and fusion test the
// boxes against the view frustum and visit only the blocks that can reach the view (VisibleRanges,
// surfel_projection.h), and the removal of stale unstable surfels only the blocks that hold one.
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

// The summary of a block of surfels (or of a group of blocks): an empty block has lo > hi.
struct SurfelBounds {
  float lo[3], hi[3];       // box around the positions, world frame, metres
  float max_radius;         // the largest radius
  std::uint32_t unstable_seen;  // the oldest last_seen of a surfel with weight < the map's stable weight (or max)
};

class SurfelMap {
 public:
  static constexpr std::size_t kBlockShift = 6, kBlockSurfels = std::size_t{1} << kBlockShift;  // 64
  static constexpr std::size_t kGroupShift = 6, kGroupBlocks = std::size_t{1} << kGroupShift;   // 4096 surfels

  // The arrays' length: live surfels and tombstones (removed surfels not yet compacted away, see Remove). Kernels
  // iterate [0, size()); counts of surfels are live().
  std::size_t size() const { return x.size(); }
  std::size_t live() const { return x.size() - dead_; }
  std::size_t dead() const { return dead_; }
  bool empty() const { return live() == 0; }
  // Whether slot i holds a live surfel (not a tombstone).
  bool alive(std::size_t i) const {
    const std::size_t word = i >> kBlockShift;
    return word >= dead_bits_.size() || ((dead_bits_[word] >> (i & (kBlockSurfels - 1))) & 1u) == 0;
  }
  void Reserve(std::size_t n);
  void Clear();
  std::size_t Add(const Surfel& surfel);  // returns the new index
  Surfel Get(std::size_t i) const;
  void Set(std::size_t i, const Surfel& surfel);
  // Keeps the live surfels whose keep[i] is true, in order, at once (indices change; tombstones go too).
  // `first_dropped`, where given, is the first index whose flag is 0 (the flags before it are not searched).
  void Compact(const std::vector<std::uint8_t>& keep, std::size_t first_dropped = kFind);
  static constexpr std::size_t kFind = ~std::size_t{0};
  // Deferred compaction (issue 22): removes the listed live surfels (any order, no repeats; the list is sorted
  // in place) as tombstones: a bit in the dead bitmap, and fields that every pass rejects (position NaN, radius
  // 0, weight NaN: no projection, splat, association, removal or block bound takes them), their blocks'
  // summaries recomputed without them. Indices do not change, unless the tombstones then reach the compaction
  // slack: the longest suffix of the arrays (from a block's start) whose tombstones are at least
  // compaction_slack() of its slots is compacted (the live surfels keep their order), so moving costs at most
  // 1 / slack surfels per removed one, amortised, and tombstones stay below about that fraction of the slots.
  // A slack of 0 compacts from the first tombstone on every call (the eager compaction before issue 22).
  void Remove(std::vector<std::uint32_t>* indices);
  void CompactDead();  // compacts every tombstone away now
  double compaction_slack() const { return compaction_slack_; }
  void SetCompactionSlack(double slack);  // in [0, 1); default kDefaultCompactionSlack
  static constexpr double kDefaultCompactionSlack = 1.0 / 16;
  std::size_t compactions() const { return compactions_; }  // compactions so far (for the benchmarks)

  static constexpr std::size_t kBytesPerSurfel = 8 * sizeof(float) + sizeof(HdrColour) + 2 * sizeof(std::uint32_t);
  std::size_t bytes() const { return live() * kBytesPerSurfel; }  // live payload (excluding slack and tombstones)
  std::size_t capacity_bytes() const;  // what the eleven arrays have allocated (live, tombstones and slack)
  std::size_t bookkeeping_bytes() const;  // what the block and group tables and the dead bitmap have allocated
  // Grows the arrays' capacity to at least n, by 1/16 of the size at a time (not the vectors' doubling): the
  // slack stays <= 3 bytes per surfel.
  void ReserveForGrowth(std::size_t n);

  // Structure of arrays, all of size(); kernels index them directly. Code that writes x, y, z, radius, weight or
  // last_seen of surfels below covered() other than through Add, Set, Remove and Compact must call BoundsChanged
  // for them (appending directly is fine: the surfels from covered() on are always visited), and must not write
  // tombstones (alive() false).
  std::vector<float> x, y, z;     // position, world frame, metres
  std::vector<float> nx, ny, nz;  // unit normal, world frame
  std::vector<float> radius;      // metres
  std::vector<float> weight;      // confidence
  std::vector<HdrColour> colour;
  std::vector<std::uint32_t> created, last_seen;

  // The block table: blocks()[b] summarises surfels [b kBlockSurfels, (b + 1) kBlockSurfels) of those below
  // covered(); groups()[g] summarises blocks [g kGroupBlocks, (g + 1) kGroupBlocks).
  const std::vector<SurfelBounds>& blocks() const { return blocks_; }
  const std::vector<SurfelBounds>& groups() const { return groups_; }
  std::size_t covered() const { return covered_; }
  // Recomputes the summaries of the blocks holding surfels [first, last) (and covers every surfel below last).
  void BoundsChanged(std::size_t first, std::size_t last);
  // Recomputes the summaries of `blocks` (increasing block numbers, each below the covered surfels' blocks).
  void BlocksChanged(const std::vector<std::uint32_t>& blocks);
  // The weight below which a surfel counts as unstable in unstable_seen (FusionOptions::stable_weight; 2 until
  // set). Setting another recomputes every summary.
  float stable_weight() const { return stable_weight_; }
  void SetStableWeight(float stable_weight);
  // Without the block table (chunked() false) every pass visits every surfel, as before issue 22: for the
  // benchmarks' baseline beside the culled passes, and the tests' full scans. On by default.
  bool chunked() const { return chunked_; }
  void SetChunked(bool chunked);

 private:
  void RecomputeBlocks(std::size_t first_block, std::size_t end_block);
  void RecomputeBlock(std::size_t b);
  void RecomputeGroup(std::size_t g);
  void CompactFrom(std::size_t first);  // drops the tombstones from slot `first` on

  std::vector<SurfelBounds> blocks_, groups_;
  std::vector<std::uint64_t> dead_bits_;  // bit i & 63 of word i >> 6: slot i is a tombstone (absent words: none)
  std::vector<std::uint32_t> removed_blocks_;  // Remove's scratch
  std::size_t dead_ = 0, compactions_ = 0;
  double compaction_slack_ = kDefaultCompactionSlack;
  std::size_t covered_ = 0;
  float stable_weight_ = 2.0f;
  bool chunked_ = true;
};
static_assert(SurfelMap::kBytesPerSurfel <= 48, "the issue's bound: <= 48 bytes per surfel");
static_assert(SurfelMap::kBlockSurfels == 64, "one 64-bit word of the dead bitmap per block");

// Whether a box (lo, hi) is empty.
inline bool EmptyBounds(const SurfelBounds& b) { return b.lo[0] > b.hi[0]; }

}  // namespace hdrslam
