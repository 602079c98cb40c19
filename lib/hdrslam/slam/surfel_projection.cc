// The super-sampled index map shared by fusion (association) and RenderIndexMap, and the colour decode table.
#include "hdrslam/slam/surfel_projection.h"

#include <cmath>

#include "hdrslam/util/error.h"

namespace hdrslam::internal {

void RenderIndexEntries(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                        const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                        IndexMapScratch* scratch, cv::Mat* cells, bool cells_empty) {
  HDRSLAM_CHECK(supersample >= 1 && supersample <= 16, "index map: supersample must be in [1, 16], got {}",
                supersample);
  HDRSLAM_CHECK(intrinsics.width > 0 && intrinsics.height > 0, "index map: intrinsics have no size");
  const Intrinsics fine = intrinsics.Scaled(supersample);
  HDRSLAM_CHECK(fine.height < 65536, "index map: {} rows exceed the 16-bit row span", fine.height);
  HDRSLAM_CHECK(map.size() < (std::size_t{1} << 31), "index map: {} surfels exceed 32-bit ids", map.size());
  const Eigen::Isometry3f camera_from_world = world_from_camera.inverse().cast<float>();
  const Eigen::Matrix3f r = camera_from_world.linear();
  const Eigen::Vector3f t = camera_from_world.translation();
  const int width = fine.width, height = fine.height;

  CollectEntries(map.size(), num_threads, &scratch->list, [&](std::size_t i, IndexEntry* e, std::uint32_t* rows) {
    const float z = r(2, 0) * map.x[i] + r(2, 1) * map.y[i] + r(2, 2) * map.z[i] + t.z();
    if (!(z > 0.0f && z <= max_depth_m)) return false;
    const float x = r(0, 0) * map.x[i] + r(0, 1) * map.y[i] + r(0, 2) * map.z[i] + t.x();
    const float y = r(1, 0) * map.x[i] + r(1, 1) * map.y[i] + r(1, 2) * map.z[i] + t.y();
    const float inv_z = 1.0f / z;
    const float u = fine.fx * x * inv_z + fine.cx, v = fine.fy * y * inv_z + fine.cy;
    // Nearest cell centre; the cell (c, r) covers [c - 0.5, c + 0.5).
    if (!(u > -0.5f && v > -0.5f && u < width - 0.5f && v < height - 0.5f)) return false;
    const int uc = std::min(FloorToInt(u + 0.5f), width - 1), vc = std::min(FloorToInt(v + 0.5f), height - 1);
    e->x = x;
    e->y = y;
    e->z = z;
    e->nx = r(0, 0) * map.nx[i] + r(0, 1) * map.ny[i] + r(0, 2) * map.nz[i];
    e->ny = r(1, 0) * map.nx[i] + r(1, 1) * map.ny[i] + r(1, 2) * map.nz[i];
    e->nz = r(2, 0) * map.nx[i] + r(2, 1) * map.ny[i] + r(2, 2) * map.nz[i];
    e->weight = map.weight[i];
    e->surfel = static_cast<std::int32_t>(i);
    e->col = uc;
    *rows = PackRows(vc, vc);
    return true;
  });

  // Stable counting sort of the entries by cell row: count per chunk and row, lay the rows out row-major,
  // chunk-minor (so surfel order within a row), scatter.
  const ChunkedEntries<IndexEntry>& list = scratch->list;
  const std::size_t chunks = list.begin.size();
  const std::size_t rows_total = static_cast<std::size_t>(height);
  scratch->cursor.assign(chunks * rows_total, 0);
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        std::uint32_t* count = &scratch->cursor[c * rows_total];
        for (std::size_t i = list.begin[c], end = list.begin[c] + list.count[c]; i < end; ++i)
          ++count[FirstRow(list.rows[i])];
      },
      num_threads);
  scratch->row_offset.resize(rows_total + 1);
  std::uint32_t running = 0;
  for (std::size_t v = 0; v < rows_total; ++v) {
    scratch->row_offset[v] = running;
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::uint32_t n = scratch->cursor[c * rows_total + v];
      scratch->cursor[c * rows_total + v] = running;
      running += n;
    }
  }
  scratch->row_offset[rows_total] = running;
  if (scratch->sorted.size() < running) scratch->sorted.resize(running);
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        std::uint32_t* cursor = &scratch->cursor[c * rows_total];
        for (std::size_t i = list.begin[c], end = list.begin[c] + list.count[c]; i < end; ++i)
          scratch->sorted[cursor[FirstRow(list.rows[i])]++] = list.entries[i];
      },
      num_threads);

  // Bands of whole pixel rows, so that each band also owns the occupancy masks of its rows.
  const int bands = BandCount(intrinsics.height, num_threads);
  // Recomputed every call (bands + 1 ints): cached boundaries of another camera with the same fine height but
  // another super-sampling would not fall on pixel rows, and two bands would then share a row of masks.
  scratch->bands = bands;
  scratch->band_first_row.resize(bands + 1);
  for (int b = 0; b <= bands; ++b)
    scratch->band_first_row[b] = supersample * static_cast<int>(static_cast<long>(intrinsics.height) * b / bands);
  const int coarse_width = intrinsics.width;
  const bool masks = supersample <= 8;  // 64 bits per pixel
  scratch->occupied.resize(masks ? static_cast<std::size_t>(coarse_width) * intrinsics.height : 0);

  cells_empty = cells_empty && cells->rows == height && cells->cols == width && cells->type() == CV_32S;
  cells->create(height, width, CV_32S);
  const std::vector<IndexEntry>& sorted = scratch->sorted;
  const std::vector<std::uint32_t>& row_offset = scratch->row_offset;
  // Each band owns its rows: it clears them and z-buffers each row's entries in surfel order, so the strict
  // comparison leaves ties to the lower surfel index.
  std::uint64_t* const occupied = scratch->occupied.data();
  ForEachBandOf(bands, scratch->band_first_row, num_threads, [&](int, int first_row, int end_row) {
    if (masks)
      std::fill(occupied + static_cast<std::size_t>(first_row / supersample) * coarse_width,
                occupied + static_cast<std::size_t>(end_row / supersample) * coarse_width, std::uint64_t{0});
    for (int v = first_row; v < end_row; ++v) {
      std::int32_t* row = cells->ptr<std::int32_t>(v);
      if (!cells_empty) std::fill(row, row + width, -1);
      for (std::uint32_t id = row_offset[v], end = row_offset[v + 1]; id < end; ++id) {
        const IndexEntry& e = sorted[id];
        std::int32_t& cell = row[e.col];
        if (cell < 0 || e.z < sorted[cell].z) cell = static_cast<std::int32_t>(id);
      }
      if (!masks) continue;
      std::uint64_t* mask_row = occupied + static_cast<std::size_t>(v / supersample) * coarse_width;
      const int dv_bit = (v % supersample) * supersample;
      for (std::uint32_t id = row_offset[v], end = row_offset[v + 1]; id < end; ++id) {
        const int col = sorted[id].col;
        mask_row[col / supersample] |= std::uint64_t{1} << (dv_bit + col % supersample);
      }
    }
  });
}

void ClearIndexCells(const IndexMapScratch& scratch, int num_threads, cv::Mat* cells) {
  ForEachBandOf(scratch.bands, scratch.band_first_row, num_threads, [&](int, int first_row, int end_row) {
    for (int v = first_row; v < end_row; ++v) {
      std::int32_t* row = cells->ptr<std::int32_t>(v);
      for (std::uint32_t id = scratch.row_offset[v], end = scratch.row_offset[v + 1]; id < end; ++id)
        row[scratch.sorted[id].col] = -1;
    }
  });
}

void ForEachIndexBand(const IndexMapScratch& scratch, int num_threads,
                      const std::function<void(int first_row, int end_row)>& body) {
  ForEachBandOf(scratch.bands, scratch.band_first_row, num_threads,
                [&](int, int first_row, int end_row) { body(first_row, end_row); });
}

const float* LogCodeTable() {
  static const std::vector<float> table = [] {
    std::vector<float> values(LogCode16::kMaxCode + 1);
    for (int code = 0; code <= LogCode16::kMaxCode; ++code)
      values[code] = static_cast<float>(LogCode16::Decode(static_cast<std::uint16_t>(code)));
    return values;
  }();
  return table.data();
}

}  // namespace hdrslam::internal
