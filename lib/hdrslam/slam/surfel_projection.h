// Internal to slam/: the two per-frame projections of the surfel map that prediction and fusion share — culling
// surfels into a compact list in parallel chunks (order preserved, so results never depend on the thread count),
// binning that list by image row band (so that each band's z-buffer visits only its own entries), and the
// super-sampled index map of fusion (Keller et al. 2013, section 4.1) over that list.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hdrslam/geometry/intrinsics.h"
#include "hdrslam/slam/surfel_map.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam::internal {

// Surfels that passed a per-surfel test, in surfel order: chunk c holds entries [begin[c], begin[c] + count[c]).
// `rows` packs each entry's image row span (first | last << 16) apart from the entries, so that the band loops
// that scan every entry for the rows they own stream 4 bytes per entry.
template <typename Entry>
struct ChunkedEntries {
  std::vector<Entry> entries;
  std::vector<std::uint32_t> rows;
  std::vector<std::size_t> begin, count;

  std::size_t total() const {
    std::size_t n = 0;
    for (std::size_t c : count) n += c;
    return n;
  }
};

// ceil and floor to int without a libm call (the baseline x86-64 target has no rounding instruction); for
// |x| < 2^31.
template <typename T>
inline int CeilToInt(T x) {
  const int i = static_cast<int>(x);  // truncates towards zero
  return i + (static_cast<T>(i) < x);
}
template <typename T>
inline int FloorToInt(T x) {
  const int i = static_cast<int>(x);
  return i - (static_cast<T>(i) > x);
}

inline std::uint32_t PackRows(int first, int last) {
  return static_cast<std::uint32_t>(first) | (static_cast<std::uint32_t>(last) << 16);
}
inline int FirstRow(std::uint32_t rows) { return static_cast<int>(rows & 0xffffu); }
inline int LastRow(std::uint32_t rows) { return static_cast<int>(rows >> 16); }

// The surfels a pass visits: runs [begin[r], end[r]) of increasing surfel indices (the map's blocks that can
// reach the view, then the surfels the block table does not cover yet). Position k of the concatenated runs is
// the k-th visited surfel; before[r] is the position of run r's first surfel.
struct VisibleRanges {
  std::vector<std::uint32_t> begin, end;
  std::vector<std::size_t> before{0};  // runs + 1
  std::size_t total() const { return before.back(); }
  void Clear() {
    begin.clear();
    end.clear();
    before.assign(1, 0);
  }
  void Append(std::size_t first, std::size_t last) {  // first >= the last run's end
    if (first >= last) return;
    if (!end.empty() && end.back() == first) {
      end.back() = static_cast<std::uint32_t>(last);
    } else {
      begin.push_back(static_cast<std::uint32_t>(first));
      end.push_back(static_cast<std::uint32_t>(last));
      before.push_back(before.back());
    }
    before.back() += last - first;
  }
  // f(i) for the surfels i at positions [first, last), in order.
  template <typename F>
  void ForEach(std::size_t first, std::size_t last, F&& f) const {
    if (first >= last) return;
    std::size_t r = static_cast<std::size_t>(std::upper_bound(before.begin(), before.end(), first) - before.begin()) - 1;
    std::size_t i = begin[r] + (first - before[r]);
    for (std::size_t k = first; k < last; ++k) {
      if (i == end[r]) i = begin[++r];
      f(i++);
    }
  }
};

// The runs of `map` whose blocks pass `may_reach(bounds)` (groups first, then their blocks), then the surfels
// from map.covered() on; may_reach must keep every box that holds a surfel the pass would keep.
template <typename MayReach>
void CollectVisibleRanges(const SurfelMap& map, MayReach&& may_reach, VisibleRanges* out) {
  out->Clear();
  const std::vector<SurfelBounds>& groups = map.groups();
  const std::vector<SurfelBounds>& blocks = map.blocks();
  const std::size_t covered = map.covered();
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (EmptyBounds(groups[g]) || !may_reach(groups[g])) continue;
    for (std::size_t b = g << SurfelMap::kGroupShift, b_end = std::min(blocks.size(), (g + 1) << SurfelMap::kGroupShift);
         b < b_end; ++b)
      if (!EmptyBounds(blocks[b]) && may_reach(blocks[b]))
        out->Append(b << SurfelMap::kBlockShift, std::min(covered, (b + 1) << SurfelMap::kBlockShift));
  }
  out->Append(covered, map.size());
}

// The number of CollectChunks' chunks on `num_threads` threads.
inline std::size_t CollectChunkCount(int num_threads) {
  const int threads = ConcurrentThreadCount(num_threads);
  return threads == 1 ? 1 : 4 * static_cast<std::size_t>(threads);
}

// body(chunk, first, last, entries, rows) for the positions [first, last) of n (surfels, or the visited
// surfels of VisibleRanges) of each of the parallel chunks: it writes the entries it keeps from entries[0] and
// rows[0] on, in order, and returns their number.
template <typename Entry, typename ChunkBody>
void CollectChunks(std::size_t n, int num_threads, ChunkedEntries<Entry>* out, ChunkBody&& body) {
  const int threads = ConcurrentThreadCount(num_threads);  // the threads that run at once, not a --threads above
  const std::size_t chunks = CollectChunkCount(num_threads);
  if (out->entries.size() < n) {
    out->entries.resize(n);
    out->rows.resize(n);
  }
  out->begin.assign(chunks, 0);
  out->count.assign(chunks, 0);
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        const std::size_t first = n * c / chunks, last = n * (c + 1) / chunks;
        out->begin[c] = first;
        out->count[c] = body(c, first, last, out->entries.data() + first, out->rows.data() + first);
      },
      threads);
}

// Calls project(i, &entry, &rows) for every surfel i < n in parallel chunks; an entry is kept when it returns true.
// No allocation once `out` has grown to the map's size.
template <typename Entry, typename Project>
void CollectEntries(std::size_t n, int num_threads, ChunkedEntries<Entry>* out, Project&& project) {
  CollectChunks(n, num_threads, out, [&](std::size_t, std::size_t first, std::size_t last, Entry* entries,
                                         std::uint32_t* rows) {
    std::size_t k = 0;
    for (std::size_t i = first; i < last; ++i)
      if (project(i, &entries[k], &rows[k])) ++k;
    return k;
  });
}

// The same over the surfels of `ranges`, in their order.
template <typename Entry, typename Project>
void CollectEntries(const VisibleRanges& ranges, int num_threads, ChunkedEntries<Entry>* out, Project&& project) {
  CollectChunks(ranges.total(), num_threads, out, [&](std::size_t, std::size_t first, std::size_t last,
                                                      Entry* entries, std::uint32_t* rows) {
    std::size_t k = 0;
    ranges.ForEach(first, last, [&](std::size_t i) {
      if (project(i, &entries[k], &rows[k])) ++k;
    });
    return k;
  });
}

// Image rows split into bands, and the entry ids of a ChunkedEntries binned by the bands their row spans overlap
// (each band's ids in surfel order), so that a band's z-buffer visits only its own entries instead of scanning
// the whole list. Band b covers rows [first_row[b], first_row[b + 1]).
struct BandBins {
  int bands = 0;
  std::vector<int> first_row;          // bands + 1
  std::vector<std::uint16_t> band_of_row;
  std::vector<std::uint32_t> ids;      // band b: ids[offset[b] .. offset[b + 1])
  std::vector<std::size_t> offset;     // bands + 1
  std::vector<std::size_t> cursor;     // chunks x bands, scratch
};

// Number of bands for `height` rows on `num_threads` threads: 4 per thread, interleaved over the threads (see
// ForEachBand), so that an empty top or bottom of the image does not leave a thread idle.
inline int BandCount(int height, int num_threads) {
  const int threads = ConcurrentThreadCount(num_threads);
  return std::max(1, std::min(height, threads == 1 ? 1 : 4 * threads));
}

template <typename Entry>
void BinByBand(const ChunkedEntries<Entry>& list, int height, int num_threads, BandBins* bins) {
  const int bands = BandCount(height, num_threads);
  if (bins->bands != bands || static_cast<int>(bins->band_of_row.size()) != height) {
    bins->bands = bands;
    bins->first_row.resize(bands + 1);
    for (int b = 0; b <= bands; ++b) bins->first_row[b] = static_cast<int>(static_cast<long>(height) * b / bands);
    bins->band_of_row.resize(height);
    for (int b = 0; b < bands; ++b)
      for (int v = bins->first_row[b]; v < bins->first_row[b + 1]; ++v) bins->band_of_row[v] = static_cast<std::uint16_t>(b);
  }
  const std::size_t chunks = list.begin.size();
  bins->cursor.assign(chunks * bands, 0);
  // Count per chunk and band, then lay the bands out band-major, chunk-minor (surfel order within a band).
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        std::size_t* count = &bins->cursor[c * bands];
        for (std::size_t i = list.begin[c], end = list.begin[c] + list.count[c]; i < end; ++i) {
          const int b0 = bins->band_of_row[FirstRow(list.rows[i])], b1 = bins->band_of_row[LastRow(list.rows[i])];
          for (int b = b0; b <= b1; ++b) ++count[b];
        }
      },
      num_threads);
  bins->offset.assign(bands + 1, 0);
  std::size_t running = 0;
  for (int b = 0; b < bands; ++b) {
    bins->offset[b] = running;
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::size_t n = bins->cursor[c * bands + b];
      bins->cursor[c * bands + b] = running;
      running += n;
    }
  }
  bins->offset[bands] = running;
  if (bins->ids.size() < running) bins->ids.resize(running);
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        std::size_t* cursor = &bins->cursor[c * bands];
        for (std::size_t i = list.begin[c], end = list.begin[c] + list.count[c]; i < end; ++i) {
          const int b0 = bins->band_of_row[FirstRow(list.rows[i])], b1 = bins->band_of_row[LastRow(list.rows[i])];
          for (int b = b0; b <= b1; ++b) bins->ids[cursor[b]++] = static_cast<std::uint32_t>(i);
        }
      },
      num_threads);
}

// body(band, first_row, end_row) for every band b covering rows [first_row[b], first_row[b + 1]), bands
// interleaved over the threads: thread t of n = min(threads, bands) gets bands t, t + n, t + 2n, ... (for any
// number of bands), so that an empty top or bottom of the image does not leave a thread idle.
template <typename Body>
void ForEachBandOf(int bands, const std::vector<int>& first_row, int num_threads, Body&& body) {
  if (bands <= 0) return;
  const int workers = std::min(ConcurrentThreadCount(num_threads), bands);
  ParallelFor(
      0, static_cast<std::size_t>(workers),
      [&](std::size_t t) {
        for (int band = static_cast<int>(t); band < bands; band += workers)
          body(band, first_row[band], first_row[band + 1]);
      },
      workers);
}

template <typename Body>
void ForEachBand(const BandBins& bins, int num_threads, Body&& body) {
  ForEachBandOf(bins.bands, bins.first_row, num_threads, std::forward<Body>(body));
}

// A surfel of the index map, camera frame.
struct IndexEntry {
  float x, y, z;     // position, metres
  float nx, ny, nz;  // unit normal
  float weight;
  std::int32_t surfel;  // index into the map
  std::int32_t col;     // cell column in the super-sampled image (its row is in `rows`)
};

// The index map's entries, collected in surfel order, then sorted (stably) by cell row: `sorted` holds the
// entries of cell row r at [row_offset[r], row_offset[r + 1]), in surfel order, so that the z-buffer, which
// visits the cells of one row at a time, reads entries that lie together in memory.
struct IndexMapScratch {
  VisibleRanges ranges;  // the map's blocks in view, where no candidates are given
  ChunkedEntries<IndexEntry> list;
  std::vector<IndexEntry> sorted;
  std::vector<std::uint32_t> row_offset;  // cell rows + 1
  std::vector<std::uint32_t> cursor;      // chunks x cell rows, scratch
  int bands = 0;                          // row bands of the z-buffer (BandCount), whole pixel rows each
  std::vector<int> band_first_row;        // bands + 1 cell rows
  // Per band of RenderIndexBlocks: its supersample cell rows' z-buffer (-1 where empty between rows) and the
  // occupied cells of each pixel's block.
  std::vector<std::vector<std::int32_t>> band_buffer;
  std::vector<std::vector<std::uint64_t>> band_occupied;
};

// The surfels of a map that can reach a camera's index map at any pose near `world_from_camera` (item 2 of issue
// 22: one pass over the map per frame). The prediction's cull pass, which transforms every surfel into the camera
// anyway, keeps each surfel whose point lies inside the view frustum widened by kCandidateRotationMargin x |p| +
// kCandidateTranslationMargin_m (and a rounding slack); fusion's index map at the next frame's pose then projects
// only these instead of the whole map. That is exact, not an approximation: with camera k+1 rotated by theta and
// moved by d from camera k, a side plane (unit normal n through the centre) gives n . p' >= n . p -
// 2 sin(theta / 2) |p| - d, so every point that projects into the image at k+1 passed the widened test at k.
// A larger motion, another camera or another map size fall back to the whole map (CandidatesCover).
constexpr float kCandidateRotationMargin = 0.0872f;      // 2 sin(2.5 deg): rotations up to 5 degrees per frame
constexpr float kCandidateTranslationMargin_m = 0.10f;   // camera centre moved by up to 10 cm per frame
struct IndexCandidates {
  bool valid = false;
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();  // the camera they were culled at
  Intrinsics intrinsics{};
  std::size_t map_size = 0;          // the map's size then (the caller promises the map has not changed since)
  std::vector<std::uint32_t> surfel;  // increasing surfel indices
};

// Whether `candidates` hold every surfel of `map` that can reach the index map at `world_from_camera` with
// `intrinsics`: valid, culled from a map of the same size with the same intrinsics, and the relative motion
// within the margins.
bool CandidatesCover(const IndexCandidates& candidates, const SurfelMap& map,
                     const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics);

// The side planes of a camera's view frustum through the outer edges of the border pixels (u = -0.5 and width -
// 0.5, v alike; the index map's cells cover the same, Intrinsics::Scaled keeps those edges), as unit normals
// (n_x or n_y, n_z) pointing inwards: a camera-frame point (x, y, z) lies inside a plane when n . p >= 0. The
// prediction culls against them; InsideCandidateMargin is the widened frustum of IndexCandidates.
struct ViewFrustum {
  float left[2], right[2], top[2], bottom[2];
  explicit ViewFrustum(const Intrinsics& k);
  bool InsideCandidateMargin(float x, float y, float z) const {
    // |p| <= |x| + |y| + |z|: a cheaper bound that only widens the test.
    const float l1 = std::abs(x) + std::abs(y) + std::abs(z);
    const float reach = (kCandidateRotationMargin + 1e-4f) * l1 + kCandidateTranslationMargin_m + 1e-4f;
    return z >= -reach && left[0] * x + left[1] * z >= -reach && right[0] * x + right[1] * z >= -reach &&
           top[0] * y + top[1] * z >= -reach && bottom[0] * y + bottom[1] * z >= -reach;
  }
};

// Bounds on what the per-surfel tests of the cull passes can keep of a box of surfels (SurfelBounds), for
// CollectVisibleRanges: a box is rejected only when every point in it (with any radius up to its largest) fails
// the test, by a slack of 1 cm + 1e-5 of its coordinates' size that covers the rounding of both computations.
class FrustumBoxCull {
 public:
  FrustumBoxCull(const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics);
  // The index map: 0 < z <= max_depth and inside the image's side planes.
  bool MayIndex(const SurfelBounds& box, float max_depth) const;
  // The prediction's cull: near < z <= max_depth, and the sphere of the surfel's radius (x radius_factor) plus
  // pixel x z within the side planes.
  bool MayPredict(const SurfelBounds& box, float near, float max_depth, float radius_factor, float pixel) const;

 private:
  struct CameraBox {
    float c[3], h[3];  // centre and half extents, camera axes
    float slack;
  };
  CameraBox ToCamera(const SurfelBounds& box) const;
  // The largest n . p over the box of each side plane (left, right, top, bottom).
  void MaxSide(const CameraBox& b, float out[4]) const;

  Eigen::Matrix3f r_, abs_r_;
  Eigen::Vector3f t_;
  ViewFrustum frustum_;
};

// Projects every surfel with 0 < z <= max_depth_m as one point into the `supersample` x finer image; the nearest
// surfel wins a cell (ties: the lower surfel index). `cells` (CV_32S) receives ids into scratch->sorted, -1
// where empty.
// `candidates`, where given, must cover the view (CandidatesCover): only those surfels are projected, with the
// same result.
void RenderIndexEntries(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                        const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                        IndexMapScratch* scratch, cv::Mat* cells, const IndexCandidates* candidates = nullptr);

// A cell's winning surfel as fusion's association reads it (32 bytes).
struct BlockEntry {
  float x, y, z;     // position, camera frame, metres
  float nx, ny, nz;  // unit normal
  float weight;
  std::int32_t surfel;  // index into the map
};

// The same index map as fusion reads it: per pixel of the coarse image, the winners of its supersample^2 cells
// in raster order of the cells, copied out so that association streams through them instead of following an id
// per cell into a 16x larger image and then into the entries (two cache misses per candidate). The blocks of
// pixels (u, v) .. (u + k - 1, v) are the contiguous range [Begin(u, v), Begin(u + k, v)).
struct IndexBlocks {
  int width = 0, height = 0;
  std::vector<BlockEntry> entries;   // coarse row v's blocks from its first cell row's offset in `sorted` on
  std::vector<std::uint32_t> begin;  // (width + 1) per coarse row
  std::uint32_t Begin(int u, int v) const { return begin[static_cast<std::size_t>(v) * (width + 1) + u]; }
};

// RenderIndexEntries' index map (supersample <= 8) as IndexBlocks; scratch->sorted and row_offset as there.
void RenderIndexBlocks(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                       const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                       IndexMapScratch* scratch, IndexBlocks* blocks, const IndexCandidates* candidates = nullptr);

// body(first_row, end_row) for contiguous bands of scratch's cell rows that together cover them all, in
// parallel (each row in exactly one band).
void ForEachIndexBand(const IndexMapScratch& scratch, int num_threads,
                      const std::function<void(int first_row, int end_row)>& body);

}  // namespace hdrslam::internal
