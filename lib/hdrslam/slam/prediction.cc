// View prediction (section 4.5) on the CPU, in the steps of ViewPredictor::Predict: cull (the stable/recent rule,
// depth range, facing the camera, the view frustum) and project the surfels that pass as conics in parallel
// chunks; splat them as z-buffered discs in image bands (one thread per band, so no pixel is written by two
// threads); fill every pixel's depth, vertex, normal, radiance and intensity from the winning surfel, and its
// saturation (eq. 5); then the coarse levels. Also the super-sampled index map of fusion, RenderIndexMap.
#include "hdrslam/slam/prediction.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "hdrslam/slam/kernels/splat_conics_kernel.h"
#include "hdrslam/slam/kernels/splat_row_kernel.h"
#include "hdrslam/slam/surfel_projection.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

constexpr float kNearM = 0.01f;    // surfels closer to the camera centre than this are not drawn
constexpr float kMinCos = 0.05f;   // rays meeting a disc at more than ~87 degrees from its normal miss it

// A culled surfel, camera frame, as the conic its disc projects to. In normalised image coordinates (xn, yn),
// offsets (s, t) from the projected centre (xc, yc): the ray d = (xn, yn, 1) meets the disc's plane n . X = n . p
// inside the disc iff |(n . p) d - (n . d) p|^2 <= r^2 (n . d)^2, a quadratic form
//   q(s, t) = A s^2 + B s t + C t^2 + D s + E t + F <= 0
// (the vector vanishes at the centre, so there is no cancellation in single precision), and the inverse depth
// along the ray is linear: 1 / z = (n . d) / (n . p) = inv_z + ds s + dt t. No division or square root per pixel.
struct Splat {
  float xc, yc;              // projected centre, normalised image coordinates
  float a, b, c, d, e, f;    // q(s, t)
  float inv_z, ds, dt;       // inverse depth at (s, t)
  float min_inv_z;           // rays closer than ~87 degrees to the disc's plane (n . d > -kMinCos) miss it
  float nx, ny, nz;          // unit normal, facing the camera
  std::int32_t surfel;
  std::int16_t col0, col1;   // pixel columns of its bounding box, inclusive
};

// One Predict call's camera: camera_from_world, the intrinsics and the side planes of the view frustum.
struct ViewCamera {
  Eigen::Matrix3f r;
  Eigen::Vector3f t;
  float fx, fy, cx, cy;
  int width, height;
  internal::ViewFrustum frustum;
  float cull_pixel;  // a pixel's angle, radians

  ViewCamera(const Eigen::Isometry3d& world_from_camera, const Intrinsics& k)
      : fx(k.fx), fy(k.fy), cx(k.cx), cy(k.cy), width(k.width), height(k.height), frustum(k) {
    const Eigen::Isometry3f camera_from_world = world_from_camera.inverse().cast<float>();
    r = camera_from_world.linear();
    t = camera_from_world.translation();
    cull_pixel = 1.0f / std::min(fx, fy);
  }
};

}  // namespace

// The buffers of the steps, reused from frame to frame (no allocation once warm).
struct ViewPredictor::Workspace {
  internal::VisibleRanges ranges;   // the map's blocks that can reach the view (or fusion's candidates)
  internal::ChunkedEntries<Splat> list;
  internal::BandBins bins;          // the list's entries by row band
  std::vector<internal::ConicBlock> blocks;  // per cull chunk
  std::vector<float> ray_x, ray_y;  // (u - cx) / fx per column, (v - cy) / fy per row
  cv::Mat centre_distance2;         // CV_32F per pixel: s^2 + t^2 of the winning disc
  std::vector<std::uint32_t> candidate_chunks;  // per cull chunk, from its first surfel's index on
  std::vector<std::size_t> candidate_count;     // per cull chunk
  internal::IndexCandidates candidates;         // fusion's, where kept
};

namespace {

// The conics of the block's first `count` surfels, and of those whose disc overlaps the image, the Splat and
// its rows (first | last << 16). Returns how many it wrote.
std::size_t ProjectConics(internal::ConicBlock* block, int count, const internal::ImageBounds& bounds, Splat* splats,
                          std::uint32_t* rows) {
  internal::ConicBlock& q = *block;
  internal::Conics(&q, count, bounds);
  std::size_t kept = 0;
  for (int j = 0; j < count; ++j) {
    if (!(q.u_lo[j] <= q.u_hi[j] && q.v_lo[j] <= q.v_hi[j])) continue;
    const int u0 = internal::CeilToInt(q.u_lo[j]), u1 = internal::FloorToInt(q.u_hi[j]);
    const int v0 = internal::CeilToInt(q.v_lo[j]), v1 = internal::FloorToInt(q.v_hi[j]);
    if (u0 > u1 || v0 > v1) continue;
    const float inv_plane = q.inv_plane[j], nx = q.nx[j], ny = q.ny[j];
    splats[kept] = Splat{q.xc[j], q.yc[j], q.a[j], q.b[j], q.c[j], q.d[j], q.e[j], q.f[j], q.inv_z[j],
                         nx * inv_plane, ny * inv_plane, -kMinCos * inv_plane, nx, ny, q.nz[j], q.surfel[j],
                         static_cast<std::int16_t>(u0), static_cast<std::int16_t>(u1)};
    rows[kept] = internal::PackRows(v0, v1);
    ++kept;
  }
  return kept;
}

// Cull and project: the stable/recent rule, depth range, facing the camera, bounding box in the image; the tests
// per surfel, then the conics of a block of the surfels that passed (ConicBlock, kernels/splat_conics_kernel.h),
// then their boxes. Where fusion's candidates are kept, every surfel inside the widened frustum of
// IndexCandidates is noted too, from the same camera-frame point (the one pass over the map of this frame).
void Cull(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
          const ViewCamera& camera, int current_frame, const PredictionOptions& options, bool keep_candidates,
          ViewPredictor::Workspace* workspace) {
  ViewPredictor::Workspace& w = *workspace;
  // A sphere is culled when it lies beyond a side plane by more than its radius (x 1.01) plus a pixel at its
  // depth, which covers any rounding in the ellipse extents by orders of magnitude.
  const float cull_margin = 1.01f;
  const float max_depth = options.max_depth_m, stable_weight = options.stable_weight;
  // The blocks of the map that can hold a surfel this pass draws (candidates are kept of maps without blocks
  // only, where every surfel is visited).
  const internal::FrustumBoxCull box_cull(world_from_camera, intrinsics);
  internal::CollectVisibleRanges(
      map, [&](const SurfelBounds& b) { return box_cull.MayPredict(b, kNearM, max_depth, cull_margin, camera.cull_pixel); },
      &w.ranges);
  const internal::VisibleRanges& ranges = w.ranges;
  const std::size_t chunks = internal::CollectChunkCount(options.num_threads);
  w.blocks.resize(chunks);
  if (keep_candidates) {
    if (w.candidate_chunks.size() < ranges.total()) w.candidate_chunks.resize(ranges.total());
    w.candidate_count.assign(chunks, 0);
  }
  const internal::ImageBounds bounds{camera.fx, camera.fy, camera.cx, camera.cy, camera.width - 1.0f,
                                     camera.height - 1.0f};
  const long long oldest_recent = static_cast<long long>(current_frame) - options.recent_frames;
  const Eigen::Matrix3f& r = camera.r;
  const Eigen::Vector3f& t = camera.t;
  internal::CollectChunks(ranges.total(), options.num_threads, &w.list,
                          [&](std::size_t chunk, std::size_t first, std::size_t last, Splat* splats, std::uint32_t* rows) {
    internal::ConicBlock& q = w.blocks[chunk];
    std::uint32_t* candidates = w.candidate_chunks.data() + first;
    std::size_t kept = 0, candidate_count = 0;
    int count = 0;
    ranges.ForEach(first, last, [&](std::size_t i) {
      if (keep_candidates) {
        const float z = r(2, 0) * map.x[i] + r(2, 1) * map.y[i] + r(2, 2) * map.z[i] + t.z();
        const float x = r(0, 0) * map.x[i] + r(0, 1) * map.y[i] + r(0, 2) * map.z[i] + t.x();
        const float y = r(1, 0) * map.x[i] + r(1, 1) * map.y[i] + r(1, 2) * map.z[i] + t.y();
        if (camera.frustum.InsideCandidateMargin(x, y, z)) candidates[candidate_count++] = static_cast<std::uint32_t>(i);
      }
      if (!(map.weight[i] >= stable_weight || static_cast<long long>(map.last_seen[i]) >= oldest_recent)) return;
      const float radius = map.radius[i];
      if (!(radius > 0.0f)) return;
      const float z = r(2, 0) * map.x[i] + r(2, 1) * map.y[i] + r(2, 2) * map.z[i] + t.z();
      if (!(z > kNearM && z <= max_depth)) return;
      const float x = r(0, 0) * map.x[i] + r(0, 1) * map.y[i] + r(0, 2) * map.z[i] + t.x();
      const float y = r(1, 0) * map.x[i] + r(1, 1) * map.y[i] + r(1, 2) * map.z[i] + t.y();
      // Most surfels in front of the camera lie outside its field of view: reject those whose bounding sphere
      // (with a margin) is outside one of the four side planes before computing their conic. No pixel changes:
      // a pixel takes a disc only where its ray meets it in front of the camera (inverse depth above min_inv_z >
      // 0, the disc facing the camera), a point inside the frustum. (Before issue 22 only spheres in front of the
      // camera's plane were tested; a sphere across it, outside the frustum, then cost a conic and could count
      // in surfels_in_view with a box that no pixel takes: those no longer count.)
      {
        const float reach = cull_margin * radius + z * camera.cull_pixel;
        const internal::ViewFrustum& planes = camera.frustum;
        if (planes.left[0] * x + planes.left[1] * z < -reach || planes.right[0] * x + planes.right[1] * z < -reach ||
            planes.top[0] * y + planes.top[1] * z < -reach || planes.bottom[0] * y + planes.bottom[1] * z < -reach)
          return;
      }
      const float nx = r(0, 0) * map.nx[i] + r(0, 1) * map.ny[i] + r(0, 2) * map.nz[i];
      const float ny = r(1, 0) * map.nx[i] + r(1, 1) * map.ny[i] + r(1, 2) * map.nz[i];
      const float nz = r(2, 0) * map.nx[i] + r(2, 1) * map.ny[i] + r(2, 2) * map.nz[i];
      const float plane = nx * x + ny * y + nz * z;
      if (!(plane < 0.0f)) return;  // the normal faces away: the back of a surface
      q.x[count] = x;
      q.y[count] = y;
      q.z[count] = z;
      q.nx[count] = nx;
      q.ny[count] = ny;
      q.nz[count] = nz;
      q.radius[count] = radius;
      q.plane[count] = plane;
      q.surfel[count] = static_cast<std::int32_t>(i);
      if (++count == internal::kConicBlock) {
        kept += ProjectConics(&q, count, bounds, splats + kept, rows + kept);
        count = 0;
      }
    });
    kept += ProjectConics(&q, count, bounds, splats + kept, rows + kept);
    if (keep_candidates) w.candidate_count[chunk] = candidate_count;
    return kept;
  });
}

// The cull chunks' candidates, one after the other (each chunk's in surfel order, the chunks in order), as the
// IndexCandidates of this camera and map.
void GatherCandidates(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                      ViewPredictor::Workspace* workspace) {
  ViewPredictor::Workspace& w = *workspace;
  internal::IndexCandidates& out = w.candidates;
  std::size_t total = 0;
  for (std::size_t c : w.candidate_count) total += c;
  out.surfel.resize(total);
  std::size_t k = 0;
  for (std::size_t c = 0; c < w.candidate_count.size(); ++c) {
    const std::uint32_t* first = w.candidate_chunks.data() + w.list.begin[c];
    std::copy(first, first + w.candidate_count[c], out.surfel.data() + k);
    k += w.candidate_count[c];
  }
  out.valid = true;
  out.world_from_camera = world_from_camera;
  out.intrinsics = intrinsics;
  out.map_size = map.size();
}

// Splat, one band of rows: z-buffers the inverse depth of the band's discs (0 = empty). A pixel takes a disc
// when its ray meets it (q <= 0) nearer than the current one by more than the same-surface tolerance, or within
// the tolerance with its projected centre nearer to the pixel (the Voronoi tiling of one surface by its
// surfels). The band sees its entries in surfel order, so the result is deterministic. `winner` holds entry ids.
void SplatBand(const ViewPredictor::Workspace& w, int band, int first_row, int end_row, float nearer_factor,
               float same_factor, cv::Mat* depth, cv::Mat* winner, cv::Mat* centre_distance2) {
  const int width = depth->cols;
  for (int v = first_row; v < end_row; ++v) {
    std::fill(depth->ptr<float>(v), depth->ptr<float>(v) + width, 0.0f);
    std::fill(winner->ptr<std::int32_t>(v), winner->ptr<std::int32_t>(v) + width, -1);
  }
  const internal::BandBins& bins = w.bins;
  for (std::size_t k = bins.offset[band], k_end = bins.offset[band + 1]; k < k_end; ++k) {
    const std::uint32_t id = bins.ids[k];
    const std::uint32_t rows = w.list.rows[id];
    const int v0 = std::max(internal::FirstRow(rows), first_row);
    const int v1 = std::min(internal::LastRow(rows), end_row - 1);
    const Splat& sp = w.list.entries[id];
    internal::SplatRowTerms terms{sp.xc, sp.a, 0.0f, 0.0f, 0.0f, sp.ds, sp.min_inv_z, 0.0f,
                                  nearer_factor, same_factor, static_cast<std::int32_t>(id)};  // (splat_row_kernel.h)
    for (int v = v0; v <= v1; ++v) {
      const float t = w.ray_y[v] - sp.yc;
      terms.linear = sp.b * t + sp.d;  // q = (a s + linear) s + constant
      terms.constant = (sp.c * t + sp.e) * t + sp.f;
      terms.row_inv_z = sp.inv_z + sp.dt * t;
      terms.t2 = t * t;
      internal::SplatRow(terms, w.ray_x.data(), sp.col0, sp.col1, width, depth->ptr<float>(v),
                         centre_distance2->ptr<float>(v), winner->ptr<std::int32_t>(v));
    }
  }
}

// Saturation, one pixel whose winner has `colour`: a valid colour gives its radiance (c2..c4), its log2
// luminance and S = 0; a colour never observed unsaturated gives no radiance and S of eq. (5), +the shortest
// exposure that saw it over-exposed or -the longest that saw it under-exposed (ms).
inline void FillColour(const HdrColour& colour, const float* decode, cv::Vec3f* radiance, float* intensity,
                       float* saturation) {
  if (colour.valid()) {
    const float red = decode[colour.c2], green = decode[colour.c3], blue = decode[colour.c4];
    *radiance = cv::Vec3f(red, green, blue);
    const float luminance = 0.2126f * red + 0.7152f * green + 0.0722f * blue;
    *intensity = luminance > 0.0f ? std::log2(luminance) : std::numeric_limits<float>::quiet_NaN();
    *saturation = 0.0f;
  } else {
    *radiance = cv::Vec3f(0, 0, 0);
    *intensity = std::numeric_limits<float>::quiet_NaN();
    *saturation = static_cast<float>(Saturation(colour));  // eq. (5)
  }
}

// Fill, rows [first_row, end_row) right after their band was splatted (while its depth and winners are in the
// cache): the winner's depth, camera-frame vertex and normal, and its colour and saturation (FillColour); the
// winners become surfel indices.
void FillRows(const SurfelMap& map, const ViewPredictor::Workspace& w, int first_row, int end_row,
              ModelPrediction* prediction) {
  const int width = prediction->depth.cols;
  const float* decode = LogCode16::DecodeTableFloat();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const internal::ChunkedEntries<Splat>& list = w.list;
  PredictedLevel& level0 = prediction->levels[0];
  for (int v = first_row; v < end_row; ++v) {
    const float yn = w.ray_y[v];
    float* depth_row = prediction->depth.ptr<float>(v);
    std::int32_t* winner_row = prediction->surfel.ptr<std::int32_t>(v);
    auto* vertex_row = level0.vertex.ptr<cv::Vec3f>(v);
    auto* normal_row = level0.normal.ptr<cv::Vec3f>(v);
    float* intensity_row = level0.intensity.ptr<float>(v);
    auto* radiance_row = prediction->radiance.ptr<cv::Vec3f>(v);
    float* saturation_row = prediction->saturation.ptr<float>(v);
    // The winners lie anywhere in the list and their colours anywhere in the map: two dependent cache misses
    // per pixel, which the loads of the pixels ahead overlap (prefetched in two stages, entry then colour).
    constexpr int kEntryAhead = 16, kColourAhead = 8;
    for (int u = 0; u < std::min(width, kEntryAhead); ++u)
      if (winner_row[u] >= 0) __builtin_prefetch(&list.entries[winner_row[u]].nx);
    for (int u = 0; u < width; ++u) {
      if (u + kEntryAhead < width && winner_row[u + kEntryAhead] >= 0)
        __builtin_prefetch(&list.entries[winner_row[u + kEntryAhead]].nx);
      if (u + kColourAhead < width && winner_row[u + kColourAhead] >= 0)
        __builtin_prefetch(&map.colour[list.entries[winner_row[u + kColourAhead]].surfel]);
      const std::int32_t id = winner_row[u];
      if (id < 0) {
        vertex_row[u] = normal_row[u] = radiance_row[u] = cv::Vec3f(0, 0, 0);
        intensity_row[u] = nan;
        saturation_row[u] = 0.0f;
        continue;
      }
      const Splat& s = list.entries[id];
      const float d = 1.0f / depth_row[u];  // inverse depth while splatting
      depth_row[u] = d;
      vertex_row[u] = cv::Vec3f(d * w.ray_x[u], d * yn, d);
      normal_row[u] = cv::Vec3f(s.nx, s.ny, s.nz);
      winner_row[u] = s.surfel;
      FillColour(map.colour[s.surfel], decode, &radiance_row[u], &intensity_row[u], &saturation_row[u]);
    }
  }
}

// Splat and fill, band by band on the thread that owns the band (SplatBand, then FillRows).
void SplatAndFill(const SurfelMap& map, const PredictionOptions& options, ViewPredictor::Workspace* workspace,
                  ModelPrediction* prediction) {
  ViewPredictor::Workspace& w = *workspace;
  const int width = static_cast<int>(w.ray_x.size()), height = static_cast<int>(w.ray_y.size());
  prediction->depth.create(height, width, CV_32F);
  prediction->surfel.create(height, width, CV_32S);  // entry ids while splatting, surfel indices afterwards
  w.centre_distance2.create(height, width, CV_32F);
  PredictedLevel& level0 = prediction->levels[0];
  level0.vertex.create(height, width, CV_32FC3);
  level0.normal.create(height, width, CV_32FC3);
  level0.intensity.create(height, width, CV_32F);
  prediction->radiance.create(height, width, CV_32FC3);
  prediction->saturation.create(height, width, CV_32F);
  const float nearer_factor = 1.0f / (1.0f - options.same_surface_depth_fraction);
  const float same_factor = 1.0f / (1.0f + options.same_surface_depth_fraction);
  internal::BinByBand(w.list, height, options.num_threads, &w.bins);
  internal::ForEachBand(w.bins, options.num_threads, [&](int band, int first_row, int end_row) {
    SplatBand(w, band, first_row, end_row, nearer_factor, same_factor, &prediction->depth, &prediction->surfel,
              &w.centre_distance2);
    FillRows(map, w, first_row, end_row, prediction);
  });
}
}  // namespace

bool PredictionOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GE(PredictionOptions, stable_weight, 0);
  HDRSLAM_CHECK_OPTION_GE(PredictionOptions, recent_frames, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(PredictionOptions, max_depth_m, kNearM);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(PredictionOptions, same_surface_depth_fraction, 0, 0.5f);
  HDRSLAM_CHECK_OPTION_GE(PredictionOptions, num_threads, 0, "0 = all cores");
  return true;
}

ViewPredictor::ViewPredictor(const PredictionOptions& options, bool keep_index_candidates)
    : options_(options), keep_index_candidates_(keep_index_candidates), workspace_(std::make_unique<Workspace>()) {
  options_.Check();
}

ViewPredictor::~ViewPredictor() = default;
ViewPredictor::ViewPredictor(ViewPredictor&&) noexcept = default;
ViewPredictor& ViewPredictor::operator=(ViewPredictor&&) noexcept = default;

const internal::IndexCandidates* ViewPredictor::index_candidates() const {
  return workspace_->candidates.valid ? &workspace_->candidates : nullptr;
}

void ViewPredictor::Predict(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                            const Intrinsics& intrinsics, int current_frame, ModelPrediction* prediction) {
  HDRSLAM_CHECK(prediction != nullptr, "PredictView: no prediction to fill");
  const int width = intrinsics.width, height = intrinsics.height;
  HDRSLAM_CHECK(width > 0 && height > 0 && width < 32768 && height < 32768 && intrinsics.fx > 0 && intrinsics.fy > 0,
                "PredictView: invalid intrinsics {}x{} f=({}, {})", width, height, intrinsics.fx, intrinsics.fy);
  Workspace& w = *workspace_;
  w.ray_x.resize(width);
  w.ray_y.resize(height);
  for (int u = 0; u < width; ++u) w.ray_x[u] = (u - intrinsics.cx) / intrinsics.fx;
  for (int v = 0; v < height; ++v) w.ray_y[v] = (v - intrinsics.cy) / intrinsics.fy;
  const ViewCamera camera(world_from_camera, intrinsics);

  // A chunked map needs no candidates: fusion's index map visits the blocks in its own, exact frustum, fewer
  // than the candidates' widened one holds (the same index map either way).
  const bool keep_candidates = keep_index_candidates_ && !map.chunked();
  w.candidates.valid = false;
  Cull(map, world_from_camera, intrinsics, camera, current_frame, options_, keep_candidates, &w);
  prediction->surfels_in_view = static_cast<int>(w.list.total());
  if (keep_candidates) GatherCandidates(map, world_from_camera, intrinsics, &w);
  SplatAndFill(map, options_, &w, prediction);

  prediction->world_from_camera = world_from_camera;
  prediction->levels[0].intrinsics = intrinsics;
  for (int l = 1; l < kPyramidLevels; ++l)
    prediction->levels[l].intrinsics = prediction->levels[l - 1].intrinsics.Downsampled();
  BuildPredictionPyramid(prediction);
}


void PredictView(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                 int current_frame, const PredictionOptions& options, ModelPrediction* prediction) {
  ViewPredictor(options).Predict(map, world_from_camera, intrinsics, current_frame, prediction);
}

void RenderIndexMap(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                    int supersample, float max_depth_m, cv::Mat* index_map) {
  HDRSLAM_CHECK(index_map != nullptr, "RenderIndexMap: no index map to fill");
  HDRSLAM_CHECK(max_depth_m > 0.0f, "RenderIndexMap: max_depth_m = {} must be > 0", max_depth_m);
  internal::IndexMapScratch scratch;
  internal::RenderIndexEntries(map, world_from_camera, intrinsics, supersample, max_depth_m, 0, &scratch, index_map);
  // Entry ids -> surfel indices.
  const auto& entries = scratch.sorted;
  ParallelFor(0, static_cast<std::size_t>(index_map->rows), [&](std::size_t v) {
    std::int32_t* row = index_map->ptr<std::int32_t>(static_cast<int>(v));
    for (int u = 0; u < index_map->cols; ++u)
      if (row[u] >= 0) row[u] = entries[row[u]].surfel;
  });
}

}  // namespace hdrslam
