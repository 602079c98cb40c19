// Fusion of a tracked frame into the surfel map (section 4.4, after Keller et al. 2013), in the steps of
// Fuser::Fuse, none of which lets two threads write the same pixel or surfel (the claims of association meet in
// atomic minima), so the map is identical whatever the thread count:
//   1. index map: the super-sampled index map (surfel_projection.h), of the prediction's candidates or the map;
//   2. associate, per row: every pixel with a vertex and normal searches its own 4x4 block of cells for the
//      surfels that pass the depth and normal gates and keeps the highest weight, then the nearest to its ray;
//      a pixel whose block has none claims the best unmatched surfel of the neighbouring blocks (the claim nearest
//      to the surfel's ray wins). At most one pixel merges into a surfel per frame;
//   3. free-space violations, per surfel of the index map (read-only, before any update);
//   4. merge: Keller's update of the matched surfels and the four-case colour rule (eq. 4), the merges ordered
//      by bucket of 1024 surfels and split into chunks of equal numbers of merges;
//   5. add: new surfels for the pixels nothing explains, appended in pixel order;
//   6. remove: unstable surfels that were not updated for unstable_max_age_frames, and the violations, as the
//      map's tombstones (SurfelMap::Remove: compacted away once they reach its slack, not on every frame).
#include "hdrslam/slam/fusion.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/slam/surfel_projection.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr std::int32_t kNoData = -3;     // no vertex or no normal
constexpr std::int32_t kExplained = -2;  // no match in its block, but a surfel of a neighbouring block passes
                                         // (between passes (a) and (b): no match in its block, not yet decided)
constexpr std::int32_t kNew = -1;        // nothing explains it: a new surfel
constexpr float kMinSlant = 0.1f;        // Keller's radius divides by the slant; clamped here (and capped by max_radius_m)
constexpr int kBucketShift = 10;         // merge buckets of 1024 surfels: 4 KiB of each array

// The normal gate's cosine by depth, in steps of kGateStepM (the gate at each step's near end, so a pixel never
// gets a wider gate than its depth's); beyond the table, the gate far away (the cap, or the fixed gate).
constexpr float kGateStepM = 0.01f;
constexpr int kGateSteps = 1024;
struct NormalGateTable {
  std::array<float, kGateSteps> cos_of_step;
  float table_end_m = (kGateSteps - 1) * kGateStepM;
  float cos_beyond = 0.0f;
  explicit NormalGateTable(const FusionOptions& options) {
    for (int i = 0; i < kGateSteps; ++i)
      cos_of_step[i] = std::cos(NormalGateDeg(options, i * kGateStepM) * static_cast<float>(M_PI) / 180.0f);
    cos_beyond = std::cos(NormalGateDeg(options, std::numeric_limits<float>::max()) * static_cast<float>(M_PI) / 180.0f);
  }
  float CosAt(float depth) const {
    return depth < table_end_m ? cos_of_step[static_cast<int>(depth * (1.0f / kGateStepM))] : cos_beyond;
  }
};

bool ValidMat(const cv::Mat& m, int type, const Intrinsics& k) {
  return m.type() == type && m.cols == k.width && m.rows == k.height;
}

// Keller's radius of a measurement, sqrt(2) z / (f n_z): the disc that covers the pixel's footprint at that depth
// and slant. Keller's n_z is the slant on the optical axis; off the axis the footprint stretches with the cosine
// between the normal and the pixel's ray, which is used here (a level camera sees the floor with n_z = 0 in every
// pixel, but at the cosine of the ray's angle below the horizon).
float MeasurementRadius(const cv::Vec3f& vertex, const cv::Vec3f& normal, float focal, float max_radius) {
  const float cosine = std::abs(vertex.dot(normal)) / std::sqrt(vertex.dot(vertex));
  return std::min(std::sqrt(2.0f) * vertex[2] / (focal * std::max(cosine, kMinSlant)), max_radius);
}

void CheckFrame(const Frame& frame, const FusionOptions& options, int frame_index) {
  HDRSLAM_CHECK(frame_index >= 0, "FuseFrame: frame_index = {} must be >= 0", frame_index);
  const Intrinsics& k = frame.intrinsics();
  const int width = k.width, height = k.height;
  HDRSLAM_CHECK(width > 0 && height > 0 && k.fx > 0 && k.fy > 0, "FuseFrame: frame {} has invalid intrinsics",
                frame.index);
  HDRSLAM_CHECK(ValidMat(frame.levels[0].vertex, CV_32FC3, k) && ValidMat(frame.levels[0].normal, CV_32FC3, k),
                "FuseFrame: frame {} needs level-0 vertex and normal maps (CV_32FC3, {}x{})", frame.index, width,
                height);
  HDRSLAM_CHECK(width < 65536 && height < 65536,
                "FuseFrame: a {}x{} frame exceeds the 16-bit pixel coordinates of the merge lists", width, height);
  if (options.colour == ColourMode::kHdr)
    HDRSLAM_CHECK(ValidMat(frame.radiance, CV_32FC3, k) && ValidMat(frame.state, CV_8U, k) &&
                      ValidMat(frame.colour_weight, CV_32F, k),
                  "FuseFrame: colour hdr needs the frame's radiance (CV_32FC3), state (CV_8U) and colour_weight "
                  "(CV_32F) at {}x{} (frame {})",
                  width, height, frame.index);
  else
    HDRSLAM_CHECK(ValidMat(frame.rgb, CV_8UC3, k), "FuseFrame: colour ldr needs the frame's rgb (CV_8UC3, {}x{}), frame {}",
                  width, height, frame.index);
}

}  // namespace

// The buffers of the steps, reused from frame to frame (no allocation once warm).
struct Fuser::Workspace {
  internal::IndexMapScratch index;
  internal::IndexBlocks blocks;      // the index map, per pixel block
  std::vector<std::int32_t> match;   // per pixel: the matched surfel's index, or kNoData / kExplained / kNew
  std::vector<std::int32_t> claim;   // per explained pixel: the best entry of the 3x3 blocks around it that (a) left
                                     // untaken, or -1
  std::vector<std::uint8_t> taken;          // per block entry: matched by its own block's pixel in pass (a)
  std::vector<std::uint64_t> entry_claim;   // per block entry: the best claim (ray distance bits << 32 | pixel), atomic
  std::vector<float> alpha_x, alpha_y;  // Keller's radial weight, separable: alpha(u, v) = alpha_x[u] alpha_y[v]
  std::vector<int> new_per_row;
  std::vector<std::uint32_t> bucket_cursor;  // row chunks x surfel buckets, scratch
  std::vector<std::uint32_t> merge_pixel;    // the merged pixels (v << 16 | u), by surfel bucket
  std::vector<std::uint32_t> merge_surfel;   // their surfels
  std::vector<std::vector<std::uint32_t>> violations;  // per index band: the free-space violations
  std::vector<std::uint32_t> changed_blocks;            // the map's blocks that the merges changed
  std::vector<std::vector<std::uint32_t>> stale;        // per removal task: the stale unstable surfels
  std::vector<std::uint32_t> removed;                   // both lists, for SurfelMap::Remove
  std::vector<int> row_band_first;  // bands of rows for the row loops (ForEachRow)
  std::unique_ptr<NormalGateTable> gate;  // of the options, made once
};

namespace {

// One Fuse call: the frame, the options, the map and the workspace, and what every step derives from them.
struct FusePass {
  const Frame& frame;
  const FusionOptions& options;
  SurfelMap* map;
  Fuser::Workspace& w;
  const NormalGateTable& gate;
  const cv::Mat& vertex_map = frame.levels[0].vertex;
  const cv::Mat& normal_map = frame.levels[0].normal;
  int width = frame.intrinsics().width, height = frame.intrinsics().height;
  int threads = options.num_threads;
  std::uint32_t now = 0;
  bool hdr = options.colour == ColourMode::kHdr;
  float depth_gate = options.max_depth_difference_m;  // at 1 m; x depth^2
  int row_bands = 0;
  std::size_t old_size = 0;  // the map's size before the frame

  // body(v) for every row, in parallel: bands of rows interleaved over the threads (ForEachBandOf), as the work
  // per row follows the scene (a far wall holds several surfels per pixel, the floor nearby one), and the two
  // halves of the image that a plain ParallelFor gives the two threads can differ by a third.
  template <typename Body>
  void ForEachRow(Body&& body) const {
    internal::ForEachBandOf(row_bands, w.row_band_first, threads, [&](int, int first_row, int end_row) {
      for (int v = first_row; v < end_row; ++v) body(v);
    });
  }
  const internal::BlockEntry* entries() const { return w.blocks.entries.data(); }
  // Whether entry `id` passes the gates for a measurement (vertex p, normal n, depth gate g, normal gate's cosine).
  bool Passes(std::int32_t id, const cv::Vec3f& p, const cv::Vec3f& n, float g, float cos_gate) const {
    const internal::BlockEntry& e = entries()[id];
    return std::abs(e.z - p[2]) < g && e.nx * n[0] + e.ny * n[1] + e.nz * n[2] > cos_gate;
  }
  float Alpha(int u, int v) const { return w.alpha_x[u] * w.alpha_y[v]; }
};

// Keller's radial weight alpha = exp(-gamma^2 / 2 sigma^2), gamma = distance from the image centre / half
// diagonal, separable in u and v; and the bands of rows of ForEachRow.
void PrepareFrame(FusePass* pass) {
  Fuser::Workspace& w = pass->w;
  const int width = pass->width, height = pass->height;
  const float centre_u = 0.5f * (width - 1), centre_v = 0.5f * (height - 1);
  const float half_diagonal2 = 0.25f * (static_cast<float>(width) * width + static_cast<float>(height) * height);
  const float inv_two_sigma2 = 1.0f / (2.0f * pass->options.confidence_sigma * pass->options.confidence_sigma);
  w.alpha_x.resize(width);
  w.alpha_y.resize(height);
  for (int u = 0; u < width; ++u)
    w.alpha_x[u] = std::exp(-(u - centre_u) * (u - centre_u) / half_diagonal2 * inv_two_sigma2);
  for (int v = 0; v < height; ++v)
    w.alpha_y[v] = std::exp(-(v - centre_v) * (v - centre_v) / half_diagonal2 * inv_two_sigma2);
  pass->row_bands = std::min(height, 16 * ConcurrentThreadCount(pass->threads));
  w.row_band_first.resize(pass->row_bands + 1);
  for (int b = 0; b <= pass->row_bands; ++b)
    w.row_band_first[b] = static_cast<int>(static_cast<long>(height) * b / pass->row_bands);
  w.match.resize(static_cast<std::size_t>(width) * height);
}

// Squared distance of the surfel from the pixel's viewing ray: |e x p|^2 / |p|^2.
float RayDistance2(const internal::BlockEntry& e, const cv::Vec3f& p, float inv_p2) {
  const float cx = e.y * p[2] - e.z * p[1], cy = e.z * p[0] - e.x * p[2], cz = e.x * p[1] - e.y * p[0];
  return (cx * cx + cy * cy + cz * cz) * inv_p2;
}

// Keeps the candidate of highest weight, then nearest to the ray.
void Consider(float weight, std::int32_t id, float ray2, std::int32_t* best, float* best_weight, float* best_ray2) {
  if (*best < 0 || weight > *best_weight || (weight == *best_weight && ray2 < *best_ray2)) {
    *best = id;
    *best_weight = weight;
    *best_ray2 = ray2;
  }
}

// Associate (a): every pixel takes the best surfel of its own 4x4 block, or is left kExplained for (b) (kNoData
// without a vertex or normal).
void AssociateOwnBlocks(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const internal::IndexBlocks& blocks = w.blocks;
  const internal::BlockEntry* const entries = pass.entries();
  pass.ForEachRow([&](int v) {
    const auto* vertex_row = pass.vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = pass.normal_map.ptr<cv::Vec3f>(v);
    std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * pass.width;
    for (int u = 0; u < pass.width; ++u) {
      const cv::Vec3f p = vertex_row[u], n = normal_row[u];
      if (!(p[2] > 0.0f) || !(n.dot(n) > 0.5f)) {
        match_row[u] = kNoData;
        continue;
      }
      const float gate = pass.depth_gate * p[2] * p[2], cos_gate = pass.gate.CosAt(p[2]);
      const float inv_p2 = 1.0f / p.dot(p);
      std::int32_t best = -1;
      float best_weight = 0.0f, best_ray2 = 0.0f;
      // The block's cells in raster order, as a scan of all its cells would visit them.
      for (std::int32_t id = static_cast<std::int32_t>(blocks.Begin(u, v)),
                        end = static_cast<std::int32_t>(blocks.Begin(u + 1, v));
           id < end; ++id)
        if (pass.Passes(id, p, n, gate, cos_gate))
          Consider(entries[id].weight, id, RayDistance2(entries[id], p, inv_p2), &best, &best_weight, &best_ray2);
      if (best >= 0) {
        match_row[u] = entries[best].surfel;
        w.taken[best] = 1;  // an entry belongs to one pixel's block
        continue;
      }
      match_row[u] = kExplained;  // or kNew: decided by (b), which scans the neighbours once for both
    }
  });
}

// Associate (b): a pixel whose own block has none is explained if a surfel of a neighbouring block passes the
// gates (the view moved by a fraction of a pixel; a new surfel there would grow a duplicate layer); it claims the
// best such surfel that (a) left unmatched, the claim nearest to the surfel's ray winning (an atomic minimum, so
// the result does not depend on the thread count). The entries of the 3x3 pixel blocks around (u, v) are
// visited block by block in raster order (each row of three blocks is one contiguous range).
void ClaimNeighbours(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const internal::IndexBlocks& blocks = w.blocks;
  const internal::BlockEntry* const entries = pass.entries();
  const int width = pass.width, height = pass.height;
  pass.ForEachRow([&](int v) {
    const auto* vertex_row = pass.vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = pass.normal_map.ptr<cv::Vec3f>(v);
    std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * width;
    std::int32_t* claim_row = w.claim.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      claim_row[u] = -1;
      if (match_row[u] != kExplained) continue;
      const cv::Vec3f p = vertex_row[u], n = normal_row[u];
      const float gate = pass.depth_gate * p[2] * p[2], cos_gate = pass.gate.CosAt(p[2]);
      const float inv_p2 = 1.0f / p.dot(p);
      std::int32_t best = -1;
      float best_weight = 0.0f, best_ray2 = 0.0f;
      // Explained if any neighbouring surfel passes; the claim goes to the best one that (a) left unmatched.
      bool explained = false;
      const int u0 = std::max(0, u - 1), u1 = std::min(width, u + 2);
      for (int bv = std::max(0, v - 1); bv <= std::min(height - 1, v + 1); ++bv)
        for (std::uint32_t e = blocks.Begin(u0, bv), end = blocks.Begin(u1, bv); e < end; ++e) {
          const std::int32_t id = static_cast<std::int32_t>(e);
          if (!pass.Passes(id, p, n, gate, cos_gate)) continue;
          explained = true;
          if (!w.taken[id])
            Consider(entries[id].weight, id, RayDistance2(entries[id], p, inv_p2), &best, &best_weight, &best_ray2);
        }
      if (!explained) match_row[u] = kNew;
      if (best < 0) continue;
      claim_row[u] = best;
      std::uint32_t ray_bits;
      std::memcpy(&ray_bits, &best_ray2, sizeof(ray_bits));  // >= 0: the bits order as the values
      const std::uint64_t score = (std::uint64_t{ray_bits} << 32) | (static_cast<std::uint64_t>(v) * width + u);
      std::atomic_ref<std::uint64_t> slot(w.entry_claim[best]);
      std::uint64_t current = slot.load(std::memory_order_relaxed);
      while (score < current && !slot.compare_exchange_weak(current, score, std::memory_order_relaxed)) {
      }
    }
  });
}

// Associate (c): the winning claims of (b) merge. Without (b) and (c), a third of the surfels in view were not
// updated in a frame (their pixel's block held a better one, or their own pixel's block none), so confidence
// and the averages of position and colour grew a third slower.
void SettleClaims(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const internal::BlockEntry* const entries = pass.entries();
  pass.ForEachRow([&](int v) {
    std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * pass.width;
    const std::int32_t* claim_row = w.claim.data() + static_cast<std::size_t>(v) * pass.width;
    for (int u = 0; u < pass.width; ++u) {
      const std::int32_t id = claim_row[u];
      const std::uint64_t pixel = static_cast<std::uint64_t>(v) * pass.width + u;
      if (id >= 0 && (w.entry_claim[id] & 0xffffffffu) == pixel) match_row[u] = entries[id].surfel;
    }
  });
}

// Associate: (a), (b) and (c) over this frame's slots (`entries` keeps the largest size it reached).
void Associate(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const std::size_t entry_count = w.index.row_offset.empty() ? 0 : w.index.row_offset.back();
  w.taken.assign(entry_count, 0);
  w.entry_claim.assign(entry_count, ~std::uint64_t{0});
  w.claim.resize(w.match.size());
  AssociateOwnBlocks(pass);
  ClaimNeighbours(pass);
  SettleClaims(pass);
}

// Free-space violations (Keller's removal of outliers in front of the surface), kept conservative: a stable
// surfel is removed only if the measured surface lies behind it by more than the gate at its pixel and at all
// eight neighbours (so silhouettes, holes and grazing surfaces never remove anything). Lists them in
// w.violations (a surfel has one cell of the index map: listed once).
void MarkFreeSpaceViolations(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const int ss = pass.options.index_supersample, width = pass.width, height = pass.height;
  const float stable_weight = pass.options.stable_weight, depth_gate = pass.depth_gate;
  const auto& row_offset = w.index.row_offset;
  const auto& index_entries = w.index.sorted;
  w.violations.resize(std::max<std::size_t>(w.violations.size(), w.index.bands));
  for (auto& list : w.violations) list.clear();
  internal::ForEachBandOf(w.index.bands, w.index.band_first_row, pass.threads, [&](int band, int first_row, int end_row) {
    for (int cell_row = first_row; cell_row < end_row; ++cell_row) {
      const int v = cell_row / ss;
      if (v < 1 || v >= height - 1) continue;
      for (std::uint32_t id = row_offset[cell_row], end = row_offset[cell_row + 1]; id < end; ++id) {
        const internal::IndexEntry& e = index_entries[id];
        if (!(e.weight >= stable_weight)) continue;
        const int u = e.col / ss;
        if (u < 1 || u >= width - 1) continue;
        bool violated = true;
        for (int dv = -1; dv <= 1 && violated; ++dv) {
          const auto* vertex_row = pass.vertex_map.ptr<cv::Vec3f>(v + dv);
          for (int du = -1; du <= 1; ++du) {
            const float depth = vertex_row[u + du][2];
            if (!(depth > 0.0f && depth - e.z > depth_gate * depth * depth)) {
              violated = false;
              break;
            }
          }
        }
        if (violated) w.violations[band].push_back(static_cast<std::uint32_t>(e.surfel));
      }
    }
  });
}

// The colour observation of pixel (u, v) with radial weight alpha: the four-case rule's input (HDR: rectified
// radiance, colour state, radiometric confidence x alpha) or ElasticFusion's raw levels (LDR). False when it
// carries no information (a valid colour without radiometric confidence).
bool Observe(const FusePass& pass, int u, int v, float alpha, ColourObservation* observation) {
  const Frame& frame = pass.frame;
  const float exposure_ms = static_cast<float>(frame.exposure_ms);
  if (pass.hdr) {
    observation->state = static_cast<ColourState>(frame.state.ptr<std::uint8_t>(v)[u]);
    const cv::Vec3f l = frame.radiance.ptr<cv::Vec3f>(v)[u];
    observation->radiance = {l[0], l[1], l[2]};
    observation->weight = static_cast<double>(frame.colour_weight.ptr<float>(v)[u]) * alpha;
    observation->exposure_ms = exposure_ms;
    return observation->state != ColourState::kValid || observation->weight > 0.0;
  }
  const cv::Vec3b rgb = frame.rgb.ptr<cv::Vec3b>(v)[u];
  observation->state = ColourState::kValid;
  observation->radiance = {static_cast<float>(rgb[0]), static_cast<float>(rgb[1]), static_cast<float>(rgb[2])};
  observation->weight = alpha;
  observation->exposure_ms = exposure_ms;
  return true;
}

// The merges listed in buckets of consecutive surfel indices rather than in pixel order: a surfel's fields live
// in ten arrays, and in pixel order every merge touched ten cache lines anywhere in the map; a bucket's surfels
// share them. Each surfel merges at most one pixel, so the order changes nothing. Also counts each row's new
// surfels (w.new_per_row). Returns the number of merges.
std::uint32_t ListMerges(const FusePass& pass) {
  Fuser::Workspace& w = pass.w;
  const int width = pass.width, height = pass.height;
  const std::size_t buckets = (pass.old_size >> kBucketShift) + 1;
  const std::size_t row_chunks =
      std::min<std::size_t>(height, 4 * static_cast<std::size_t>(ConcurrentThreadCount(pass.threads)));
  w.new_per_row.assign(height, 0);
  w.bucket_cursor.assign(row_chunks * buckets, 0);
  // body(c, v) for the rows v of row chunk c, chunks in parallel.
  auto for_each_chunk_row = [&](auto&& body) {
    ParallelFor(
        0, row_chunks,
        [&](std::size_t c) {
          for (int v = static_cast<int>(height * c / row_chunks), end = static_cast<int>(height * (c + 1) / row_chunks);
               v < end; ++v)
            body(c, v);
        },
        pass.threads);
  };
  for_each_chunk_row([&](std::size_t c, int v) {
    std::uint32_t* count = &w.bucket_cursor[c * buckets];
    const std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * width;
    int added = 0;
    for (int u = 0; u < width; ++u) {
      const std::int32_t id = match_row[u];
      if (id >= 0) ++count[static_cast<std::uint32_t>(id) >> kBucketShift];
      added += id == kNew;
    }
    w.new_per_row[v] = added;
  });
  std::uint32_t merges = 0;
  for (std::size_t bucket = 0; bucket < buckets; ++bucket) {
    for (std::size_t c = 0; c < row_chunks; ++c) {
      const std::uint32_t n = w.bucket_cursor[c * buckets + bucket];
      w.bucket_cursor[c * buckets + bucket] = merges;
      merges += n;
    }
  }
  w.merge_pixel.resize(merges);
  w.merge_surfel.resize(merges);
  for_each_chunk_row([&](std::size_t c, int v) {
    std::uint32_t* cursor = &w.bucket_cursor[c * buckets];
    const std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u)
      if (match_row[u] >= 0) {
        const std::uint32_t m = cursor[static_cast<std::uint32_t>(match_row[u]) >> kBucketShift]++;
        w.merge_pixel[m] = static_cast<std::uint32_t>(v) << 16 | static_cast<std::uint32_t>(u);
        w.merge_surfel[m] = static_cast<std::uint32_t>(match_row[u]);
      }
  });
  return merges;
}

// The frame's camera in the world, and what the merge and add steps need of the intrinsics and options.
struct WorldFromCamera {
  Eigen::Matrix3f r;
  Eigen::Vector3f t;
  float focal, max_radius;
  WorldFromCamera(const Eigen::Isometry3d& world_from_camera, const FusePass& pass)
      : r(world_from_camera.linear().cast<float>()),
        t(world_from_camera.translation().cast<float>()),
        focal(0.5f * (pass.frame.intrinsics().fx + pass.frame.intrinsics().fy)),
        max_radius(pass.options.max_radius_m) {}
};

// Keller's update of surfel s by pixel (u, v): weighted averages of position and normal (weights: the surfel's
// confidence and alpha), radius = min(current, measurement's), confidence += alpha, last update = now; and the
// colour by the four-case rule (eq. 4; HDR) or ElasticFusion's average of raw levels (LDR).
inline void MergeSurfel(const FusePass& pass, const WorldFromCamera& camera, int u, int v, std::size_t s) {
  SurfelMap* map = pass.map;
  const cv::Vec3f vertex = pass.vertex_map.ptr<cv::Vec3f>(v)[u], measured_normal = pass.normal_map.ptr<cv::Vec3f>(v)[u];
  const float alpha = pass.Alpha(u, v);
  // Divisions, not reciprocals, in this order: the pipeline is sensitive to rounding here, and reciprocals
  // change the map (docs/reconstruct.md).
  const Eigen::Vector3f p = camera.r * Eigen::Vector3f(vertex[0], vertex[1], vertex[2]) + camera.t;
  const Eigen::Vector3f n = camera.r * Eigen::Vector3f(measured_normal[0], measured_normal[1], measured_normal[2]);
  const float w = map->weight[s], total = w + alpha;
  const float a = w / total, b = alpha / total;
  map->x[s] = a * map->x[s] + b * p.x();
  map->y[s] = a * map->y[s] + b * p.y();
  map->z[s] = a * map->z[s] + b * p.z();
  const Eigen::Vector3f normal = (a * Eigen::Vector3f(map->nx[s], map->ny[s], map->nz[s]) + b * n.normalized()).normalized();
  map->nx[s] = normal.x();
  map->ny[s] = normal.y();
  map->nz[s] = normal.z();
  map->radius[s] = std::min(map->radius[s], MeasurementRadius(vertex, measured_normal, camera.focal, camera.max_radius));
  map->weight[s] = total;
  map->last_seen[s] = pass.now;
  ColourObservation observation;
  if (Observe(pass, u, v, alpha, &observation)) FuseColour(observation, &map->colour[s]);
}

// Merge: the listed merges in chunks of equal numbers of merges (not of buckets: the surfels in view can crowd
// into a part of the index range, and equal buckets then left one thread idle). A bucket split between two
// chunks is harmless only because every surfel merges at most once (associate): that invariant is what keeps
// two threads off one surfel.
void MergeSurfels(const FusePass& pass, const WorldFromCamera& camera, std::uint32_t merges) {
  const Fuser::Workspace& w = pass.w;
  const SurfelMap* map = pass.map;
  const Frame& frame = pass.frame;
  const std::size_t merge_chunks = std::min<std::size_t>(std::max<std::uint32_t>(merges, 1), 64);
  const float* const decode = LogCode16::DecodeTableFloat();
  ParallelFor(
      0, merge_chunks,
      [&](std::size_t c) {
        const std::uint32_t m_begin = static_cast<std::uint32_t>(std::uint64_t{merges} * c / merge_chunks);
        const std::uint32_t m_end = static_cast<std::uint32_t>(std::uint64_t{merges} * (c + 1) / merge_chunks);
        // The merges' pixels lie anywhere in the frame, and their surfels anywhere in their bucket: both are
        // fetched ahead (inline code: GCC drops a lambda that only prefetches). The colour rule then reads the
        // decode table (256 KiB) at the surfel's codes, a third miss that depends on the second: those entries
        // are fetched once the colour has arrived, kColourAhead merges ahead.
        constexpr std::uint32_t kPixelAhead = 12, kSurfelAhead = 8, kColourAhead = 4;
        for (std::uint32_t m = m_begin; m < m_end; ++m) {
          if (pass.hdr && m + kColourAhead < m_end) {
            const HdrColour ahead = map->colour[w.merge_surfel[m + kColourAhead]];
            __builtin_prefetch(decode + ahead.c1);
            __builtin_prefetch(decode + ahead.c2);
            __builtin_prefetch(decode + ahead.c3);
            __builtin_prefetch(decode + ahead.c4);
          }
          if (m + kPixelAhead < m_end) {
            const std::uint32_t ahead = w.merge_pixel[m + kPixelAhead];
            const int av = static_cast<int>(ahead >> 16), au = static_cast<int>(ahead & 0xffffu);
            __builtin_prefetch(&pass.vertex_map.ptr<cv::Vec3f>(av)[au]);
            __builtin_prefetch(&pass.normal_map.ptr<cv::Vec3f>(av)[au]);
            if (pass.hdr) {
              __builtin_prefetch(&frame.radiance.ptr<cv::Vec3f>(av)[au]);
              __builtin_prefetch(&frame.state.ptr<std::uint8_t>(av)[au]);
              __builtin_prefetch(&frame.colour_weight.ptr<float>(av)[au]);
            } else {
              __builtin_prefetch(&frame.rgb.ptr<cv::Vec3b>(av)[au]);
            }
          }
          if (m + kSurfelAhead < m_end) {
            const std::uint32_t a = w.merge_surfel[m + kSurfelAhead];
            for (const float* array : {map->x.data(), map->y.data(), map->z.data(), map->nx.data(), map->ny.data(),
                                       map->nz.data(), map->radius.data(), map->weight.data()})
              __builtin_prefetch(array + a, 1);
            __builtin_prefetch(map->colour.data() + a, 1);
            __builtin_prefetch(map->last_seen.data() + a, 1);
          }
          const std::uint32_t pixel = w.merge_pixel[m];
          MergeSurfel(pass, camera, static_cast<int>(pixel & 0xffffu), static_cast<int>(pixel >> 16), w.merge_surfel[m]);
        }
      },
      pass.threads);
}

// Add: new surfels for the pixels nothing explains, in pixel order (each row writes its own slice of the grown
// arrays); position, normal and Keller's radius of the measurement, confidence alpha, and the colour from the
// first observation (FuseColour on a never-observed colour: a valid one overwrites, an invalid one starts the
// exposure bounds at t). Returns the number added.
int AddSurfels(const FusePass& pass, const WorldFromCamera& camera) {
  Fuser::Workspace& w = pass.w;
  SurfelMap* map = pass.map;
  std::vector<int>& offsets = w.new_per_row;  // counts -> first index per row
  int running = 0;
  for (int v = 0; v < pass.height; ++v) {
    const int count = offsets[v];
    offsets[v] = running;
    running += count;
  }
  const std::size_t grown = pass.old_size + static_cast<std::size_t>(running);
  map->ReserveForGrowth(grown);
  for (auto* a : {&map->x, &map->y, &map->z, &map->nx, &map->ny, &map->nz, &map->radius, &map->weight}) a->resize(grown);
  map->colour.resize(grown);
  map->created.resize(grown);
  map->last_seen.resize(grown);
  pass.ForEachRow([&](int v) {
    const auto* vertex_row = pass.vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = pass.normal_map.ptr<cv::Vec3f>(v);
    const std::int32_t* match_row = w.match.data() + static_cast<std::size_t>(v) * pass.width;
    std::size_t s = pass.old_size + static_cast<std::size_t>(offsets[v]);
    for (int u = 0; u < pass.width; ++u) {
      if (match_row[u] != kNew) continue;
      const float alpha = pass.Alpha(u, v);
      const Eigen::Vector3f p = camera.r * Eigen::Vector3f(vertex_row[u][0], vertex_row[u][1], vertex_row[u][2]) + camera.t;
      const Eigen::Vector3f n =
          (camera.r * Eigen::Vector3f(normal_row[u][0], normal_row[u][1], normal_row[u][2])).normalized();
      map->x[s] = p.x();
      map->y[s] = p.y();
      map->z[s] = p.z();
      map->nx[s] = n.x();
      map->ny[s] = n.y();
      map->nz[s] = n.z();
      map->radius[s] = MeasurementRadius(vertex_row[u], normal_row[u], camera.focal, camera.max_radius);
      map->weight[s] = alpha;
      map->created[s] = map->last_seen[s] = pass.now;
      HdrColour colour;
      ColourObservation observation;
      if (Observe(pass, u, v, alpha, &observation)) FuseColour(observation, &colour);
      map->colour[s] = colour;
      ++s;
    }
  });
  return running;
}

// The map's block table after merge and add: the blocks of the merged surfels (the merges come by bucket of
// 1024 surfels, 16 blocks, so a 16-bit mask per bucket lists them in order) and the new surfels.
void UpdateBounds(const FusePass& pass, std::uint32_t merges) {
  Fuser::Workspace& w = pass.w;
  w.changed_blocks.clear();
  constexpr int kBlocksPerBucket = 1 << (kBucketShift - static_cast<int>(SurfelMap::kBlockShift));
  static_assert(kBlocksPerBucket <= 32, "a bucket's blocks in a 32-bit mask");
  std::uint32_t bucket = 0, mask = 0;
  auto flush = [&] {
    for (std::uint32_t bits = mask; bits != 0; bits &= bits - 1)
      w.changed_blocks.push_back(bucket * kBlocksPerBucket + static_cast<std::uint32_t>(__builtin_ctz(bits)));
    mask = 0;
  };
  for (std::uint32_t m = 0; m < merges; ++m) {
    const std::uint32_t s = w.merge_surfel[m];
    if (s >> kBucketShift != bucket) {
      flush();
      bucket = s >> kBucketShift;
    }
    mask |= std::uint32_t{1} << ((s >> SurfelMap::kBlockShift) & (kBlocksPerBucket - 1));
  }
  flush();
  pass.map->BlocksChanged(w.changed_blocks);
  pass.map->BoundsChanged(pass.old_size, pass.map->size());
}

// Remove: unstable surfels not updated for more than unstable_max_age_frames (only the map's groups and blocks
// that hold one: SurfelBounds::unstable_seen), and the free-space violations (w.violations), through
// SurfelMap::Remove (tombstones, compacted once they reach the map's slack). The two never meet: a violation had
// the stable weight before the merges, which only raise it. Returns the number removed.
int RemoveSurfels(const FusePass& pass, int frame_index) {
  Fuser::Workspace& w = pass.w;
  SurfelMap* map = pass.map;
  const long long oldest = static_cast<long long>(frame_index) - pass.options.unstable_max_age_frames;
  const float stable_weight = pass.options.stable_weight;
  const std::size_t old_size = pass.old_size, tasks = 64;
  const std::vector<SurfelBounds>& groups = map->groups();
  const std::vector<SurfelBounds>& blocks = map->blocks();
  const std::size_t old_groups = (old_size + (std::size_t{1} << (SurfelMap::kBlockShift + SurfelMap::kGroupShift)) - 1) >>
                                 (SurfelMap::kBlockShift + SurfelMap::kGroupShift);
  w.stale.resize(tasks);
  // (A tombstone's weight is NaN: never below the stable weight.)
  auto scan = [&](std::size_t task, std::size_t first, std::size_t end) {
    for (std::size_t i = first; i < end; ++i)
      if (map->weight[i] < stable_weight && static_cast<long long>(map->last_seen[i]) < oldest)
        w.stale[task].push_back(static_cast<std::uint32_t>(i));
  };
  ParallelFor(
      0, tasks,
      [&](std::size_t task) {
        w.stale[task].clear();
        for (std::size_t g = old_groups * task / tasks, g_end = old_groups * (task + 1) / tasks; g < g_end; ++g) {
          if (!(static_cast<long long>(groups[g].unstable_seen) < oldest)) continue;
          for (std::size_t b = g << SurfelMap::kGroupShift, b_end = std::min(blocks.size(), (g + 1) << SurfelMap::kGroupShift);
               b < b_end; ++b) {
            if (!(static_cast<long long>(blocks[b].unstable_seen) < oldest)) continue;
            scan(task, b << SurfelMap::kBlockShift, std::min(old_size, (b + 1) << SurfelMap::kBlockShift));
          }
        }
        // The surfels the block table does not cover (none, unless the map is not chunked).
        const std::size_t covered = std::min(map->covered(), old_size), rest = old_size - covered;
        scan(task, covered + rest * task / tasks, covered + rest * (task + 1) / tasks);
      },
      pass.threads);
  w.removed.clear();
  for (const auto& list : w.stale) w.removed.insert(w.removed.end(), list.begin(), list.end());
  for (const auto& list : w.violations) w.removed.insert(w.removed.end(), list.begin(), list.end());
  const int removed = static_cast<int>(w.removed.size());
  map->Remove(&w.removed);
  return removed;
}

}  // namespace

constexpr EnumName<ColourMode> kColourModeNames[] = {{ColourMode::kHdr, "hdr"}, {ColourMode::kLdr, "ldr"}};

const char* ToString(ColourMode mode) { return ToName(mode, kColourModeNames); }

ColourMode ColourModeFromString(const std::string& name) { return FromName(name, kColourModeNames, "colour mode"); }

bool FusionOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(FusionOptions, index_supersample, 1, 8);
  HDRSLAM_CHECK_OPTION_FINITE_GT(FusionOptions, max_depth_difference_m, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(FusionOptions, max_normal_angle_deg, 0, 180);
  HDRSLAM_CHECK_OPTION_FINITE_GE(FusionOptions, normal_gate_depth_m, 0, "0: a fixed gate");
  HDRSLAM_CHECK_OPTION_IN(FusionOptions, max_normal_angle_cap_deg, max_normal_angle_deg, 180);
  HDRSLAM_CHECK_OPTION_FINITE_GT(FusionOptions, confidence_sigma, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(FusionOptions, stable_weight, 0);
  HDRSLAM_CHECK_OPTION_GE(FusionOptions, unstable_max_age_frames, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(FusionOptions, max_radius_m, 0);
  HDRSLAM_CHECK_OPTION_GE(FusionOptions, num_threads, 0, "0 = all cores");
  return true;
}

float NormalGateDeg(const FusionOptions& options, float depth_m) {
  if (!(options.normal_gate_depth_m > 0.0f) || !(depth_m > options.normal_gate_depth_m))
    return options.max_normal_angle_deg;
  return std::min(options.max_normal_angle_deg * depth_m / options.normal_gate_depth_m, options.max_normal_angle_cap_deg);
}

std::string FusionStats::BriefReport() const {
  return fmt::format("{} merged, {} added, {} removed", merged, added, removed);
}

Fuser::Fuser(const FusionOptions& options) : options_(options), workspace_(std::make_unique<Workspace>()) {
  options_.Check();
  workspace_->gate = std::make_unique<NormalGateTable>(options_);
}

Fuser::~Fuser() = default;
Fuser::Fuser(Fuser&&) noexcept = default;
Fuser& Fuser::operator=(Fuser&&) noexcept = default;

FusionStats Fuser::Fuse(const Frame& frame, const Eigen::Isometry3d& world_from_camera, int frame_index,
                        SurfelMap* map, const internal::IndexCandidates* candidates) {
  HDRSLAM_CHECK(map != nullptr, "FuseFrame: no map");
  CheckFrame(frame, options_, frame_index);
  // The block table covering every surfel, its unstable_seen by this fusion's stable weight.
  map->SetStableWeight(options_.stable_weight);
  map->BoundsChanged(map->covered(), map->size());
  Workspace& w = *workspace_;
  FusePass pass{frame, options_, map, w, *w.gate};
  pass.now = static_cast<std::uint32_t>(frame_index);
  pass.old_size = map->size();

  // 1. Index map of every surfel in front of the camera: of the prediction's candidates where they cover this
  // view (the same entries, from one pass over the map per frame), else of the whole map.
  const Intrinsics& k = frame.intrinsics();
  const bool covered = candidates != nullptr && internal::CandidatesCover(*candidates, *map, world_from_camera, k);
  internal::RenderIndexBlocks(*map, world_from_camera, k, options_.index_supersample, std::numeric_limits<float>::max(),
                              pass.threads, &w.index, &w.blocks, covered ? candidates : nullptr);
  PrepareFrame(&pass);
  Associate(pass);                // 2.
  MarkFreeSpaceViolations(pass);  // 3.
  const WorldFromCamera camera(world_from_camera, pass);
  FusionStats stats;
  const std::uint32_t merges = ListMerges(pass);
  MergeSurfels(pass, camera, merges);  // 4.
  stats.merged = static_cast<int>(merges);
  stats.added = AddSurfels(pass, camera);            // 5.
  UpdateBounds(pass, merges);
  stats.removed = RemoveSurfels(pass, frame_index);  // 6.
  return stats;
}

FusionStats FuseFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera, int frame_index,
                      const FusionOptions& options, SurfelMap* map) {
  return Fuser(options).Fuse(frame, world_from_camera, frame_index, map);
}

}  // namespace hdrslam
