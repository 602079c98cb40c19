// The super-sampled index map shared by fusion (association) and RenderIndexMap, and the colour decode table.
#include "hdrslam/slam/surfel_projection.h"

#include <cmath>

#include "hdrslam/util/error.h"

namespace hdrslam::internal {

namespace {

// The part of both renderers before the z-buffer: every surfel (or candidate) with 0 < z <= max_depth_m projected
// to its cell, the entries sorted stably by cell row, and the bands of whole pixel rows. Returns the fine
// intrinsics.
Intrinsics ProjectAndSort(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                          const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                          IndexMapScratch* scratch, const IndexCandidates* candidates) {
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

  auto project = [&](std::size_t i, IndexEntry* e, std::uint32_t* rows) {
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
  };
  // Only the candidates where they cover the view (in surfel order, so the entries come out as from the whole map).
  if (candidates != nullptr) {
    const std::uint32_t* surfel = candidates->surfel.data();
    CollectEntries(candidates->surfel.size(), num_threads, &scratch->list,
                   [&](std::size_t j, IndexEntry* e, std::uint32_t* rows) { return project(surfel[j], e, rows); });
  } else {
    // The map's blocks that can reach the view, in surfel order.
    const FrustumBoxCull cull(world_from_camera, intrinsics);
    CollectVisibleRanges(map, [&](const SurfelBounds& b) { return cull.MayIndex(b, max_depth_m); }, &scratch->ranges);
    CollectEntries(scratch->ranges, num_threads, &scratch->list, project);
  }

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

  // Bands of whole pixel rows (recomputed every call: cached boundaries of another camera with the same fine
  // height but another super-sampling would not fall on pixel rows).
  const int bands = BandCount(intrinsics.height, num_threads);
  scratch->bands = bands;
  scratch->band_first_row.resize(bands + 1);
  for (int b = 0; b <= bands; ++b)
    scratch->band_first_row[b] = supersample * static_cast<int>(static_cast<long>(intrinsics.height) * b / bands);
  return fine;
}

// Z-buffers cell row v's entries into `row` (-1 where empty) in surfel order, so that the strict comparison
// leaves ties to the lower surfel index.
void ZBufferRow(const IndexMapScratch& scratch, int v, std::int32_t* row) {
  const std::vector<IndexEntry>& sorted = scratch.sorted;
  for (std::uint32_t id = scratch.row_offset[v], end = scratch.row_offset[v + 1]; id < end; ++id) {
    const IndexEntry& e = sorted[id];
    std::int32_t& cell = row[e.col];
    if (cell < 0 || e.z < sorted[cell].z) cell = static_cast<std::int32_t>(id);
  }
}

}  // namespace

void RenderIndexEntries(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                        const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                        IndexMapScratch* scratch, cv::Mat* cells, const IndexCandidates* candidates) {
  const Intrinsics fine =
      ProjectAndSort(map, world_from_camera, intrinsics, supersample, max_depth_m, num_threads, scratch, candidates);
  cells->create(fine.height, fine.width, CV_32S);
  ForEachIndexBand(*scratch, num_threads, [&](int first_row, int end_row) {
    for (int v = first_row; v < end_row; ++v) {
      std::int32_t* row = cells->ptr<std::int32_t>(v);
      std::fill(row, row + fine.width, -1);
      ZBufferRow(*scratch, v, row);
    }
  });
}

void RenderIndexBlocks(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                       const Intrinsics& intrinsics, int supersample, float max_depth_m, int num_threads,
                       IndexMapScratch* scratch, IndexBlocks* blocks, const IndexCandidates* candidates) {
  HDRSLAM_CHECK(supersample <= 8, "index blocks: supersample {} > 8 does not fit a 64-bit cell mask", supersample);
  const Intrinsics fine =
      ProjectAndSort(map, world_from_camera, intrinsics, supersample, max_depth_m, num_threads, scratch, candidates);
  const int width = intrinsics.width, ss = supersample;
  blocks->width = width;
  blocks->height = intrinsics.height;
  if (blocks->entries.size() < scratch->row_offset.back()) blocks->entries.resize(scratch->row_offset.back());
  blocks->begin.resize(static_cast<std::size_t>(width + 1) * intrinsics.height);
  const std::vector<IndexEntry>& sorted = scratch->sorted;
  // The supersample cell rows of one pixel row, z-buffered into a band's buffer that stays in cache (-1 where
  // empty, reset after each pixel row by the entries that wrote it), and the occupied cells of each pixel's block.
  const std::size_t buffer_size = static_cast<std::size_t>(ss) * fine.width;
  scratch->band_buffer.resize(scratch->bands);
  scratch->band_occupied.resize(scratch->bands);
  for (auto& buffer : scratch->band_buffer)
    if (buffer.size() != buffer_size) buffer.assign(buffer_size, -1);
  ForEachBandOf(scratch->bands, scratch->band_first_row, num_threads, [&](int band, int first_row, int end_row) {
    std::vector<std::int32_t>& buffer = scratch->band_buffer[band];
    std::vector<std::uint64_t>& occupied = scratch->band_occupied[band];
    occupied.assign(width, 0);
    for (int v = first_row / ss; v < end_row / ss; ++v) {
      for (int dv = 0; dv < ss; ++dv) {
        std::int32_t* row = buffer.data() + static_cast<std::size_t>(dv) * fine.width;
        const int cell_row = v * ss + dv;
        ZBufferRow(*scratch, cell_row, row);
        for (std::uint32_t id = scratch->row_offset[cell_row], end = scratch->row_offset[cell_row + 1]; id < end; ++id) {
          const int col = sorted[id].col;
          occupied[col / ss] |= std::uint64_t{1} << (dv * ss + col % ss);
        }
      }
      // Each block's winners in raster order of its cells (bit dv * ss + du), from the row's first slot.
      std::uint32_t k = scratch->row_offset[v * ss];
      std::uint32_t* begin = blocks->begin.data() + static_cast<std::size_t>(v) * (width + 1);
      for (int u = 0; u < width; ++u) {
        begin[u] = k;
        for (std::uint64_t bits = occupied[u]; bits != 0; bits &= bits - 1) {
          const int bit = __builtin_ctzll(bits), dv = bit / ss, du = bit - dv * ss;
          const IndexEntry& e = sorted[buffer[static_cast<std::size_t>(dv) * fine.width + u * ss + du]];
          blocks->entries[k++] = BlockEntry{e.x, e.y, e.z, e.nx, e.ny, e.nz, e.weight, e.surfel};
        }
        occupied[u] = 0;
      }
      begin[width] = k;
      for (int dv = 0; dv < ss; ++dv) {
        std::int32_t* row = buffer.data() + static_cast<std::size_t>(dv) * fine.width;
        const int cell_row = v * ss + dv;
        for (std::uint32_t id = scratch->row_offset[cell_row], end = scratch->row_offset[cell_row + 1]; id < end; ++id)
          row[sorted[id].col] = -1;
      }
    }
  });
}

bool CandidatesCover(const IndexCandidates& candidates, const SurfelMap& map,
                     const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics) {
  const Intrinsics& k = candidates.intrinsics;
  if (!candidates.valid || candidates.map_size != map.size() || k.width != intrinsics.width ||
      k.height != intrinsics.height || k.fx != intrinsics.fx || k.fy != intrinsics.fy || k.cx != intrinsics.cx ||
      k.cy != intrinsics.cy)
    return false;
  // The new camera from the culling camera: rotated by theta, its centre moved by |translation|.
  const Eigen::Isometry3d motion = world_from_camera.inverse() * candidates.world_from_camera;
  const double theta = Eigen::AngleAxisd(motion.linear()).angle();
  return 2.0 * std::sin(0.5 * theta) <= kCandidateRotationMargin &&
         motion.translation().norm() <= kCandidateTranslationMargin_m;
}

ViewFrustum::ViewFrustum(const Intrinsics& k) {
  auto unit = [](float a, float b, float out[2]) {
    const float norm = std::sqrt(a * a + b * b);
    out[0] = a / norm;
    out[1] = b / norm;
  };
  unit(k.fx, k.cx + 0.5f, left);                 // fx x + (cx + 0.5) z >= 0  <=>  u >= -0.5
  unit(-k.fx, k.width - 0.5f - k.cx, right);     // u <= width - 0.5
  unit(k.fy, k.cy + 0.5f, top);
  unit(-k.fy, k.height - 0.5f - k.cy, bottom);
}

FrustumBoxCull::FrustumBoxCull(const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics)
    : frustum_(intrinsics) {
  const Eigen::Isometry3f camera_from_world = world_from_camera.inverse().cast<float>();
  r_ = camera_from_world.linear();
  abs_r_ = r_.cwiseAbs();
  t_ = camera_from_world.translation();
}

FrustumBoxCull::CameraBox FrustumBoxCull::ToCamera(const SurfelBounds& box) const {
  const Eigen::Vector3f lo(box.lo[0], box.lo[1], box.lo[2]), hi(box.hi[0], box.hi[1], box.hi[2]);
  const Eigen::Vector3f centre = r_ * (0.5f * (lo + hi)) + t_;
  const Eigen::Vector3f half = abs_r_ * (0.5f * (hi - lo));
  CameraBox b;
  float l1 = 0.0f, size = 0.0f;
  for (int a = 0; a < 3; ++a) {
    b.c[a] = centre[a];
    b.h[a] = half[a];
    l1 += std::abs(centre[a]) + half[a];
    size += std::abs(lo[a]) + std::abs(hi[a]);
  }
  b.slack = 0.01f + 1e-5f * (size + l1 + t_.cwiseAbs().sum());
  return b;
}

void FrustumBoxCull::MaxSide(const CameraBox& b, float out[4]) const {
  const ViewFrustum& f = frustum_;
  out[0] = f.left[0] * b.c[0] + f.left[1] * b.c[2] + std::abs(f.left[0]) * b.h[0] + std::abs(f.left[1]) * b.h[2];
  out[1] = f.right[0] * b.c[0] + f.right[1] * b.c[2] + std::abs(f.right[0]) * b.h[0] + std::abs(f.right[1]) * b.h[2];
  out[2] = f.top[0] * b.c[1] + f.top[1] * b.c[2] + std::abs(f.top[0]) * b.h[1] + std::abs(f.top[1]) * b.h[2];
  out[3] = f.bottom[0] * b.c[1] + f.bottom[1] * b.c[2] + std::abs(f.bottom[0]) * b.h[1] + std::abs(f.bottom[1]) * b.h[2];
}

// Each test is written as "reject when", so that a NaN anywhere keeps the box.
bool FrustumBoxCull::MayIndex(const SurfelBounds& box, float max_depth) const {
  const CameraBox b = ToCamera(box);
  if (b.c[2] + b.h[2] < -b.slack || b.c[2] - b.h[2] > max_depth + b.slack) return false;
  float side[4];
  MaxSide(b, side);
  for (float s : side)
    if (s < -b.slack) return false;
  return true;
}

bool FrustumBoxCull::MayPredict(const SurfelBounds& box, float near, float max_depth, float radius_factor,
                                float pixel) const {
  const CameraBox b = ToCamera(box);
  const float z_lo = b.c[2] - b.h[2], z_hi = b.c[2] + b.h[2];
  if (z_hi < near - b.slack || z_lo > max_depth + b.slack) return false;
  const float reach = radius_factor * box.max_radius + std::max(z_hi, 0.0f) * pixel + b.slack;
  float side[4];
  MaxSide(b, side);
  for (float s : side)
    if (s < -reach) return false;
  return true;
}

void ForEachIndexBand(const IndexMapScratch& scratch, int num_threads,
                      const std::function<void(int first_row, int end_row)>& body) {
  ForEachBandOf(scratch.bands, scratch.band_first_row, num_threads,
                [&](int, int first_row, int end_row) { body(first_row, end_row); });
}

}  // namespace hdrslam::internal
