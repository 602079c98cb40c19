// Internal to slam/: the two per-frame projections of the surfel map that prediction and fusion share — culling
// surfels into a compact list in parallel chunks (order preserved, so results never depend on the thread count),
// and the super-sampled index map of fusion (Keller et al. 2013, section 4.1) over that list.
#pragma once

#include <cstddef>
#include <cstdint>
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
  // f(entry id) for every entry, in surfel order.
  template <typename F>
  void ForEach(F&& f) const {
    for (std::size_t c = 0; c < begin.size(); ++c)
      for (std::size_t i = begin[c], end = begin[c] + count[c]; i < end; ++i) f(i);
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

// Calls project(i, &entry, &rows) for every surfel i < n in parallel chunks; an entry is kept when it returns true.
// No allocation once `out` has grown to the map's size.
template <typename Entry, typename Project>
void CollectEntries(std::size_t n, int num_threads, ChunkedEntries<Entry>* out, Project&& project) {
  const int threads = ResolveThreadCount(num_threads);
  const std::size_t chunks = threads == 1 ? 1 : 4 * static_cast<std::size_t>(threads);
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
        std::size_t k = first;
        for (std::size_t i = first; i < last; ++i)
          if (project(i, &out->entries[k], &out->rows[k])) ++k;
        out->begin[c] = first;
        out->count[c] = k - first;
      },
      threads);
}

// Image rows split into bands, interleaved over the threads of ParallelFor (whose chunks are contiguous), so that
// an empty top or bottom of the image does not leave a thread idle. body(first_row, last_row_exclusive).
template <typename Body>
void ForEachRowBand(int height, int num_threads, Body&& body) {
  const int threads = ResolveThreadCount(num_threads);
  const int per_thread = threads == 1 ? 1 : 4;
  const int bands = std::min(height, threads * per_thread);
  if (bands <= 0) return;
  const int k = std::max(1, bands / threads);
  ParallelFor(
      0, static_cast<std::size_t>(bands),
      [&](std::size_t i) {
        // Thread t of ParallelFor gets i in [t k, (t + 1) k): bands t, t + threads, ...
        const int band = bands % threads == 0 ? static_cast<int>(i % k) * threads + static_cast<int>(i / k)
                                              : static_cast<int>(i);
        body(static_cast<int>(static_cast<long>(height) * band / bands),
             static_cast<int>(static_cast<long>(height) * (band + 1) / bands));
      },
      threads);
}

// A surfel of the index map, camera frame.
struct IndexEntry {
  float x, y, z;     // position, metres
  float nx, ny, nz;  // unit normal
  float weight;
  std::int32_t surfel;  // index into the map
  std::int32_t col;     // cell column in the super-sampled image (its row is in `rows`)
};

struct IndexMapScratch {
  ChunkedEntries<IndexEntry> list;
};

// Projects every surfel with 0 < z <= max_depth_m as one point into the `supersample` x finer image; the nearest
// surfel wins a cell (ties: the lower surfel index). `cells` (CV_32S, reused) receives entry ids into
// scratch->list.entries, -1 where empty.
void RenderIndexEntries(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                        const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                        IndexMapScratch* scratch, cv::Mat* cells);

// Decoded LogCode16 values for all 65536 codes (LogCode16::Decode, as float), for per-pixel colour decoding.
const float* LogCodeTable();

}  // namespace hdrslam::internal
