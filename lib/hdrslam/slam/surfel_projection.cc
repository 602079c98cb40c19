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

  cells_empty = cells_empty && cells->rows == height && cells->cols == width && cells->type() == CV_32S;
  cells->create(height, width, CV_32S);
  const ChunkedEntries<IndexEntry>& list = scratch->list;
  BinByBand(list, height, num_threads, &scratch->bins);
  const BandBins& bins = scratch->bins;
  // Each band owns its rows: it clears them and z-buffers its entries in surfel order, so the strict comparison
  // leaves ties to the lower surfel index.
  ForEachBand(bins, num_threads, [&](int band, int first_row, int end_row) {
    if (!cells_empty)
      for (int v = first_row; v < end_row; ++v) {
        std::int32_t* row = cells->ptr<std::int32_t>(v);
        std::fill(row, row + width, -1);
      }
    for (std::size_t k = bins.offset[band], end = bins.offset[band + 1]; k < end; ++k) {
      const std::uint32_t id = bins.ids[k];
      const IndexEntry& e = list.entries[id];
      std::int32_t& cell = cells->ptr<std::int32_t>(FirstRow(list.rows[id]))[e.col];
      if (cell < 0 || e.z < list.entries[cell].z) cell = static_cast<std::int32_t>(id);
    }
  });
}

void ClearIndexCells(const IndexMapScratch& scratch, int num_threads, cv::Mat* cells) {
  const ChunkedEntries<IndexEntry>& list = scratch.list;
  const BandBins& bins = scratch.bins;
  ForEachBand(bins, num_threads, [&](int band, int, int) {
    for (std::size_t k = bins.offset[band], end = bins.offset[band + 1]; k < end; ++k) {
      const std::uint32_t id = bins.ids[k];
      cells->ptr<std::int32_t>(FirstRow(list.rows[id]))[list.entries[id].col] = -1;
    }
  });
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
