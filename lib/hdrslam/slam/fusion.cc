// Fusion of a tracked frame into the surfel map (section 4.4, after Keller et al. 2013), in passes that never let
// two threads write the same pixel or surfel (the claims of step 2 meet in atomic minima), so the map is
// identical whatever the thread count:
//   1. the super-sampled index map (surfel_projection.h);
//   2. association, per row: every pixel with a vertex and normal searches its own 4x4 block of cells for the
//      surfels that pass the depth and normal gates and keeps the highest weight, then the nearest to its ray;
//      a pixel whose block has none claims the best unmatched surfel of the neighbouring blocks (the claim nearest
//      to the surfel's ray wins). At most one pixel merges into a surfel per frame;
//   3. free-space violations, per surfel of the index map (read-only, before any update);
//   4. Keller's update of the matched surfels and the four-case colour rule, the merges ordered by bucket of 1024
//      surfels and split into chunks of equal numbers of merges;
//   5. new surfels for the pixels nothing explains, appended in pixel order;
//   6. removal of unstable surfels that were not updated for unstable_max_age_frames, and of the violations.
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

struct FusionScratch {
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
  std::vector<std::uint8_t> keep;
  std::vector<int> row_band_first;  // bands of rows for the row loops (for_each_row)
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

FusionStats FuseFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera, int frame_index,
                      const FusionOptions& options, SurfelMap* map) {
  options.Check();
  HDRSLAM_CHECK(map != nullptr, "FuseFrame: no map");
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
  const bool hdr = options.colour == ColourMode::kHdr;
  if (hdr)
    HDRSLAM_CHECK(ValidMat(frame.radiance, CV_32FC3, k) && ValidMat(frame.state, CV_8U, k) &&
                      ValidMat(frame.colour_weight, CV_32F, k),
                  "FuseFrame: colour hdr needs the frame's radiance (CV_32FC3), state (CV_8U) and colour_weight "
                  "(CV_32F) at {}x{} (frame {})",
                  width, height, frame.index);
  else
    HDRSLAM_CHECK(ValidMat(frame.rgb, CV_8UC3, k), "FuseFrame: colour ldr needs the frame's rgb (CV_8UC3, {}x{}), frame {}",
                  width, height, frame.index);

  // Per calling thread; named through a reference so that the worker lambdas use the caller's copy.
  thread_local FusionScratch scratch_of_thread;
  FusionScratch& scratch = scratch_of_thread;
  const int threads = options.num_threads;
  const int ss = options.index_supersample;
  const std::uint32_t now = static_cast<std::uint32_t>(frame_index);

  // 1. Index map of every surfel in front of the camera.
  internal::RenderIndexBlocks(*map, world_from_camera, k, ss, std::numeric_limits<float>::max(), threads,
                              &scratch.index, &scratch.blocks);
  const internal::IndexBlocks& blocks = scratch.blocks;
  const internal::BlockEntry* const entries = blocks.entries.data();

  // Keller's radial weight alpha = exp(-gamma^2 / 2 sigma^2), gamma = distance from the image centre / half
  // diagonal; separable in u and v.
  const float centre_u = 0.5f * (width - 1), centre_v = 0.5f * (height - 1);
  const float half_diagonal2 = 0.25f * (static_cast<float>(width) * width + static_cast<float>(height) * height);
  const float inv_two_sigma2 = 1.0f / (2.0f * options.confidence_sigma * options.confidence_sigma);
  scratch.alpha_x.resize(width);
  scratch.alpha_y.resize(height);
  for (int u = 0; u < width; ++u)
    scratch.alpha_x[u] = std::exp(-(u - centre_u) * (u - centre_u) / half_diagonal2 * inv_two_sigma2);
  for (int v = 0; v < height; ++v)
    scratch.alpha_y[v] = std::exp(-(v - centre_v) * (v - centre_v) / half_diagonal2 * inv_two_sigma2);

  // The normal gate's cosine by depth, in steps of kGateStepM (the gate at each step's near end, so a pixel never
  // gets a wider gate than its depth's).
  constexpr float kGateStepM = 0.01f;
  constexpr int kGateSteps = 1024;
  std::array<float, kGateSteps> cos_gate_of_step;
  for (int i = 0; i < kGateSteps; ++i)
    cos_gate_of_step[i] = std::cos(NormalGateDeg(options, i * kGateStepM) * static_cast<float>(M_PI) / 180.0f);
  const float table_end_m = (kGateSteps - 1) * kGateStepM;
  const float cos_gate_beyond = std::cos(NormalGateDeg(options, std::numeric_limits<float>::max()) *
                                         static_cast<float>(M_PI) / 180.0f);
  auto cos_gate_at = [&](float depth) {  // beyond the table: the gate far away (the cap, or the fixed gate)
    return depth < table_end_m ? cos_gate_of_step[static_cast<int>(depth * (1.0f / kGateStepM))] : cos_gate_beyond;
  };
  const float depth_gate = options.max_depth_difference_m;  // at 1 m; x depth^2
  scratch.match.resize(static_cast<std::size_t>(width) * height);
  // body(v) for every row, in parallel: bands of rows interleaved over the threads (ForEachBandOf), as the work
  // per row follows the scene (a far wall holds several surfels per pixel, the floor nearby one), and the two
  // halves of the image that a plain ParallelFor gives the two threads can differ by a third.
  const int row_bands = std::min(height, 16 * ConcurrentThreadCount(threads));
  scratch.row_band_first.resize(row_bands + 1);
  for (int b = 0; b <= row_bands; ++b)
    scratch.row_band_first[b] = static_cast<int>(static_cast<long>(height) * b / row_bands);
  auto for_each_row = [&](auto&& body) {
    internal::ForEachBandOf(row_bands, scratch.row_band_first, threads, [&](int, int first_row, int end_row) {
      for (int v = first_row; v < end_row; ++v) body(v);
    });
  };
  const cv::Mat& vertex_map = frame.levels[0].vertex;
  const cv::Mat& normal_map = frame.levels[0].normal;

  // Whether entry `id` passes the gates for a measurement (vertex p, normal n, depth gate g, normal gate's cosine).
  auto passes = [&](std::int32_t id, const cv::Vec3f& p, const cv::Vec3f& n, float gate, float cos_gate) {
    const internal::BlockEntry& e = entries[id];
    return std::abs(e.z - p[2]) < gate && e.nx * n[0] + e.ny * n[1] + e.nz * n[2] > cos_gate;
  };

  // 2. Association, in three passes over rows. (a) Every pixel takes the best surfel of its own 4x4 block.
  // (b) A pixel whose own block has none is explained if a surfel of a neighbouring block passes the gates (the
  // view moved by a fraction of a pixel; a new surfel there would grow a duplicate layer); it claims the best such
  // surfel that (a) left unmatched, the claim nearest to the surfel's ray winning (an atomic minimum, so the result
  // does not depend on the thread count). (c) The winning claims merge. Without (b) and (c), a third of the
  // surfels in view were not updated in a frame (their pixel's block held a better one, or their own pixel's
  // block none), so confidence and the averages of position and colour grew a third slower.
  // This frame's slots (`entries` keeps the largest size it reached).
  const std::size_t entry_count = scratch.index.row_offset.empty() ? 0 : scratch.index.row_offset.back();
  scratch.taken.assign(entry_count, 0);
  scratch.entry_claim.assign(entry_count, ~std::uint64_t{0});
  scratch.claim.resize(scratch.match.size());
  auto ray_distance2 = [](const internal::BlockEntry& e, const cv::Vec3f& p, float inv_p2) {
    // Squared distance of the surfel from the pixel's viewing ray: |e x p|^2 / |p|^2.
    const float cx = e.y * p[2] - e.z * p[1], cy = e.z * p[0] - e.x * p[2], cz = e.x * p[1] - e.y * p[0];
    return (cx * cx + cy * cy + cz * cz) * inv_p2;
  };
  // Keeps the candidate of highest weight, then nearest to the ray.
  auto consider = [&](std::int32_t id, float ray2, std::int32_t* best, float* best_weight, float* best_ray2) {
    const float weight = entries[id].weight;
    if (*best < 0 || weight > *best_weight || (weight == *best_weight && ray2 < *best_ray2)) {
      *best = id;
      *best_weight = weight;
      *best_ray2 = ray2;
    }
  };
  // Calls visit(entry id) for the entries of the 3x3 pixel blocks around (u, v), block by block in raster
  // order (each row of three blocks is one contiguous range); true if a visit returned true, which ends the scan.
  auto scan_neighbours = [&](int v, int u, auto&& visit) {
    const int u0 = std::max(0, u - 1), u1 = std::min(width, u + 2);
    for (int bv = std::max(0, v - 1); bv <= std::min(height - 1, v + 1); ++bv)
      for (std::uint32_t id = blocks.Begin(u0, bv), end = blocks.Begin(u1, bv); id < end; ++id)
        if (visit(static_cast<std::int32_t>(id))) return true;
    return false;
  };
  for_each_row([&](int v) {
    const auto* vertex_row = vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = normal_map.ptr<cv::Vec3f>(v);
    std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const cv::Vec3f p = vertex_row[u], n = normal_row[u];
      if (!(p[2] > 0.0f) || !(n.dot(n) > 0.5f)) {
        match_row[u] = kNoData;
        continue;
      }
      const float gate = depth_gate * p[2] * p[2], cos_gate = cos_gate_at(p[2]);
      const float inv_p2 = 1.0f / p.dot(p);
      std::int32_t best = -1;
      float best_weight = 0.0f, best_ray2 = 0.0f;
      // The block's cells in raster order, as a scan of all its cells would visit them.
      for (std::int32_t id = static_cast<std::int32_t>(blocks.Begin(u, v)),
                        end = static_cast<std::int32_t>(blocks.Begin(u + 1, v));
           id < end; ++id)
        if (passes(id, p, n, gate, cos_gate)) consider(id, ray_distance2(entries[id], p, inv_p2), &best, &best_weight, &best_ray2);
      if (best >= 0) {
        match_row[u] = entries[best].surfel;
        scratch.taken[best] = 1;  // an entry belongs to one pixel's block
        continue;
      }
      match_row[u] = kExplained;  // or kNew: decided by (b), which scans the neighbours once for both
    }
  });
  for_each_row([&](int v) {
    const auto* vertex_row = vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = normal_map.ptr<cv::Vec3f>(v);
    std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    std::int32_t* claim_row = scratch.claim.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      claim_row[u] = -1;
      if (match_row[u] != kExplained) continue;
      const cv::Vec3f p = vertex_row[u], n = normal_row[u];
      const float gate = depth_gate * p[2] * p[2], cos_gate = cos_gate_at(p[2]);
      const float inv_p2 = 1.0f / p.dot(p);
      std::int32_t best = -1;
      float best_weight = 0.0f, best_ray2 = 0.0f;
      // Explained if any neighbouring surfel passes; the claim goes to the best one that (a) left unmatched.
      bool explained = false;
      scan_neighbours(v, u, [&](std::int32_t id) {
        if (!passes(id, p, n, gate, cos_gate)) return false;
        explained = true;
        if (!scratch.taken[id]) consider(id, ray_distance2(entries[id], p, inv_p2), &best, &best_weight, &best_ray2);
        return false;  // every candidate
      });
      if (!explained) match_row[u] = kNew;
      if (best < 0) continue;
      claim_row[u] = best;
      std::uint32_t ray_bits;
      std::memcpy(&ray_bits, &best_ray2, sizeof(ray_bits));  // >= 0: the bits order as the values
      const std::uint64_t score = (std::uint64_t{ray_bits} << 32) | (static_cast<std::uint64_t>(v) * width + u);
      std::atomic_ref<std::uint64_t> slot(scratch.entry_claim[best]);
      std::uint64_t current = slot.load(std::memory_order_relaxed);
      while (score < current && !slot.compare_exchange_weak(current, score, std::memory_order_relaxed)) {
      }
    }
  });
  for_each_row([&](int v) {
    std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    const std::int32_t* claim_row = scratch.claim.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const std::int32_t id = claim_row[u];
      const std::uint64_t pixel = static_cast<std::uint64_t>(v) * width + u;
      if (id >= 0 && (scratch.entry_claim[id] & 0xffffffffu) == pixel) match_row[u] = entries[id].surfel;
    }
  });

  // 3. Free-space violations (Keller's removal of outliers in front of the surface), kept conservative: a stable
  // surfel is removed only if the measured surface lies behind it by more than the gate at its pixel and at all
  // eight neighbours (so silhouettes, holes and grazing surfaces never remove anything).
  const std::size_t old_size = map->size();
  scratch.keep.assign(old_size, 1);
  const float stable_weight = options.stable_weight;
  const auto& row_offset = scratch.index.row_offset;
  const auto& index_entries = scratch.index.sorted;
  internal::ForEachIndexBand(scratch.index, threads, [&](int first_row, int end_row) {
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
          const auto* vertex_row = vertex_map.ptr<cv::Vec3f>(v + dv);
          for (int du = -1; du <= 1; ++du) {
            const float depth = vertex_row[u + du][2];
            if (!(depth > 0.0f && depth - e.z > depth_gate * depth * depth)) {
              violated = false;
              break;
            }
          }
        }
        if (violated) scratch.keep[e.surfel] = 0;
      }
    }
  });

  // 4. Keller's update of the matched surfels: weighted averages of position and normal (weights: the surfel's
  // confidence and alpha), radius = min(current, measurement's), confidence += alpha, last update = now; and the
  // colour by the four-case rule (HDR) or ElasticFusion's average of raw levels (LDR).
  const Eigen::Matrix3f world_r = world_from_camera.linear().cast<float>();
  const Eigen::Vector3f world_t = world_from_camera.translation().cast<float>();
  const float focal = 0.5f * (k.fx + k.fy);
  const float max_radius = options.max_radius_m;
  const float exposure_ms = static_cast<float>(frame.exposure_ms);
  auto observe = [&](int u, int v, float alpha, ColourObservation* observation) {
    if (hdr) {
      observation->state = static_cast<ColourState>(frame.state.ptr<std::uint8_t>(v)[u]);
      const cv::Vec3f l = frame.radiance.ptr<cv::Vec3f>(v)[u];
      observation->radiance = {l[0], l[1], l[2]};
      observation->weight = static_cast<double>(frame.colour_weight.ptr<float>(v)[u]) * alpha;
      observation->exposure_ms = exposure_ms;
      // A valid colour without radiometric confidence carries no information.
      return observation->state != ColourState::kValid || observation->weight > 0.0;
    }
    const cv::Vec3b rgb = frame.rgb.ptr<cv::Vec3b>(v)[u];
    observation->state = ColourState::kValid;
    observation->radiance = {static_cast<float>(rgb[0]), static_cast<float>(rgb[1]), static_cast<float>(rgb[2])};
    observation->weight = alpha;
    observation->exposure_ms = exposure_ms;
    return true;
  };
  // The merges are applied in buckets of consecutive surfel indices rather than in pixel order: a surfel's
  // fields live in ten arrays, and in pixel order every merge touched ten cache lines anywhere in the map; a
  // bucket's surfels share them. Each surfel merges at most one pixel, so the order changes nothing.
  constexpr int kBucketShift = 10;  // 1024 surfels: 4 KiB of each array
  const std::size_t buckets = (old_size >> kBucketShift) + 1;
  const std::size_t row_chunks =
      std::min<std::size_t>(height, 4 * static_cast<std::size_t>(ConcurrentThreadCount(threads)));
  scratch.new_per_row.assign(height, 0);
  scratch.bucket_cursor.assign(row_chunks * buckets, 0);
  // body(c, v) for the rows v of row chunk c, chunks in parallel.
  auto for_each_chunk_row = [&](auto&& body) {
    ParallelFor(
        0, row_chunks,
        [&](std::size_t c) {
          for (int v = static_cast<int>(height * c / row_chunks), end = static_cast<int>(height * (c + 1) / row_chunks);
               v < end; ++v)
            body(c, v);
        },
        threads);
  };
  for_each_chunk_row([&](std::size_t c, int v) {
    std::uint32_t* count = &scratch.bucket_cursor[c * buckets];
    const std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    int added = 0;
    for (int u = 0; u < width; ++u) {
      const std::int32_t id = match_row[u];
      if (id >= 0) ++count[static_cast<std::uint32_t>(id) >> kBucketShift];
      added += id == kNew;
    }
    scratch.new_per_row[v] = added;
  });
  std::uint32_t merges = 0;
  for (std::size_t bucket = 0; bucket < buckets; ++bucket) {
    for (std::size_t c = 0; c < row_chunks; ++c) {
      const std::uint32_t n = scratch.bucket_cursor[c * buckets + bucket];
      scratch.bucket_cursor[c * buckets + bucket] = merges;
      merges += n;
    }
  }
  scratch.merge_pixel.resize(merges);
  scratch.merge_surfel.resize(merges);
  for_each_chunk_row([&](std::size_t c, int v) {
    std::uint32_t* cursor = &scratch.bucket_cursor[c * buckets];
    const std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u)
      if (match_row[u] >= 0) {
        const std::uint32_t m = cursor[static_cast<std::uint32_t>(match_row[u]) >> kBucketShift]++;
        scratch.merge_pixel[m] = static_cast<std::uint32_t>(v) << 16 | static_cast<std::uint32_t>(u);
        scratch.merge_surfel[m] = static_cast<std::uint32_t>(match_row[u]);
      }
  });
  // Chunks of equal numbers of merges (not of buckets: the surfels in view can crowd into a part of the index
  // range, and equal buckets then left one thread idle). A bucket split between two chunks is harmless only
  // because every surfel merges at most once (step 2): that invariant is what keeps two threads off one surfel.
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
          if (hdr && m + kColourAhead < m_end) {
            const HdrColour ahead = map->colour[scratch.merge_surfel[m + kColourAhead]];
            __builtin_prefetch(decode + ahead.c1);
            __builtin_prefetch(decode + ahead.c2);
            __builtin_prefetch(decode + ahead.c3);
            __builtin_prefetch(decode + ahead.c4);
          }
          if (m + kPixelAhead < m_end) {
            const std::uint32_t ahead = scratch.merge_pixel[m + kPixelAhead];
            const int av = static_cast<int>(ahead >> 16), au = static_cast<int>(ahead & 0xffffu);
            __builtin_prefetch(&vertex_map.ptr<cv::Vec3f>(av)[au]);
            __builtin_prefetch(&normal_map.ptr<cv::Vec3f>(av)[au]);
            if (hdr) {
              __builtin_prefetch(&frame.radiance.ptr<cv::Vec3f>(av)[au]);
              __builtin_prefetch(&frame.state.ptr<std::uint8_t>(av)[au]);
              __builtin_prefetch(&frame.colour_weight.ptr<float>(av)[au]);
            } else {
              __builtin_prefetch(&frame.rgb.ptr<cv::Vec3b>(av)[au]);
            }
          }
          if (m + kSurfelAhead < m_end) {
            const std::uint32_t a = scratch.merge_surfel[m + kSurfelAhead];
            for (const float* array : {map->x.data(), map->y.data(), map->z.data(), map->nx.data(), map->ny.data(),
                                       map->nz.data(), map->radius.data(), map->weight.data()})
              __builtin_prefetch(array + a, 1);
            __builtin_prefetch(map->colour.data() + a, 1);
            __builtin_prefetch(map->last_seen.data() + a, 1);
          }
          const int v = static_cast<int>(scratch.merge_pixel[m] >> 16), u = static_cast<int>(scratch.merge_pixel[m] & 0xffffu);
          const cv::Vec3f vertex = vertex_map.ptr<cv::Vec3f>(v)[u], measured_normal = normal_map.ptr<cv::Vec3f>(v)[u];
          const std::size_t s = scratch.merge_surfel[m];
          const float alpha = scratch.alpha_x[u] * scratch.alpha_y[v];
          // Divisions, not reciprocals, in this order: the pipeline is sensitive to rounding here, and reciprocals
          // change the map (docs/reconstruct.md).
          const Eigen::Vector3f p = world_r * Eigen::Vector3f(vertex[0], vertex[1], vertex[2]) + world_t;
          const Eigen::Vector3f n = world_r * Eigen::Vector3f(measured_normal[0], measured_normal[1], measured_normal[2]);
          const float w = map->weight[s], total = w + alpha;
          const float a = w / total, b = alpha / total;
          map->x[s] = a * map->x[s] + b * p.x();
          map->y[s] = a * map->y[s] + b * p.y();
          map->z[s] = a * map->z[s] + b * p.z();
          const Eigen::Vector3f normal =
              (a * Eigen::Vector3f(map->nx[s], map->ny[s], map->nz[s]) + b * n.normalized()).normalized();
          map->nx[s] = normal.x();
          map->ny[s] = normal.y();
          map->nz[s] = normal.z();
          map->radius[s] = std::min(map->radius[s], MeasurementRadius(vertex, measured_normal, focal, max_radius));
          map->weight[s] = total;
          map->last_seen[s] = now;
          ColourObservation observation;
          if (observe(u, v, alpha, &observation)) FuseColour(observation, &map->colour[s]);
        }
      },
      threads);

  FusionStats stats;
  stats.merged = static_cast<int>(merges);

  // 5. New surfels, in pixel order: each row writes its own slice of the grown arrays.
  std::vector<int>& offsets = scratch.new_per_row;  // counts -> first index per row
  int running = 0;
  for (int v = 0; v < height; ++v) {
    const int count = offsets[v];
    offsets[v] = running;
    running += count;
  }
  stats.added = running;
  const std::size_t grown = old_size + static_cast<std::size_t>(running);
  for (auto* a : {&map->x, &map->y, &map->z, &map->nx, &map->ny, &map->nz, &map->radius, &map->weight}) a->resize(grown);
  map->colour.resize(grown);
  map->created.resize(grown);
  map->last_seen.resize(grown);
  for_each_row([&](int v) {
    const auto* vertex_row = vertex_map.ptr<cv::Vec3f>(v);
    const auto* normal_row = normal_map.ptr<cv::Vec3f>(v);
    const std::int32_t* match_row = scratch.match.data() + static_cast<std::size_t>(v) * width;
    std::size_t s = old_size + static_cast<std::size_t>(offsets[v]);
    for (int u = 0; u < width; ++u) {
      if (match_row[u] != kNew) continue;
      const float alpha = scratch.alpha_x[u] * scratch.alpha_y[v];
      const Eigen::Vector3f p = world_r * Eigen::Vector3f(vertex_row[u][0], vertex_row[u][1], vertex_row[u][2]) + world_t;
      const Eigen::Vector3f n =
          (world_r * Eigen::Vector3f(normal_row[u][0], normal_row[u][1], normal_row[u][2])).normalized();
      map->x[s] = p.x();
      map->y[s] = p.y();
      map->z[s] = p.z();
      map->nx[s] = n.x();
      map->ny[s] = n.y();
      map->nz[s] = n.z();
      map->radius[s] = MeasurementRadius(vertex_row[u], normal_row[u], focal, max_radius);
      map->weight[s] = alpha;
      map->created[s] = map->last_seen[s] = now;
      // The first observation initialises the colour (FuseColour on a never-observed colour: a valid one
      // overwrites, an invalid one starts the exposure bounds at t).
      HdrColour colour;
      ColourObservation observation;
      if (observe(u, v, alpha, &observation)) FuseColour(observation, &colour);
      map->colour[s] = colour;
      ++s;
    }
  });

  // 6. Removal: unstable surfels not updated for more than unstable_max_age_frames, and the violations of 3.
  scratch.keep.resize(grown, 1);
  const long long oldest = static_cast<long long>(frame_index) - options.unstable_max_age_frames;
  const std::size_t chunks = 64;
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        for (std::size_t i = old_size * c / chunks, end = old_size * (c + 1) / chunks; i < end; ++i)
          if (map->weight[i] < stable_weight && static_cast<long long>(map->last_seen[i]) < oldest) scratch.keep[i] = 0;
      },
      threads);
  const std::size_t kept = static_cast<std::size_t>(std::count(scratch.keep.begin(), scratch.keep.end(), 1));
  stats.removed = static_cast<int>(grown - kept);
  if (stats.removed > 0) map->Compact(scratch.keep);
  return stats;
}

}  // namespace hdrslam
