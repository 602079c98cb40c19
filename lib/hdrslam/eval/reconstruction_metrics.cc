// Completeness and radiance error against the simulator: voxel bins of the rendered true surface, a hash grid
// over the model's valid samples, and per-channel median scale fits.
#include "hdrslam/eval/reconstruction_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <unordered_map>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

// 21 bits per axis around the origin: +-2^20 cells (10 km at 1 cm); coordinates beyond are clamped.
std::uint64_t CellKey(const Eigen::Vector3f& p, double inverse_cell) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20, kMax = (std::int64_t{1} << 21) - 1;
  std::uint64_t key = 0;
  for (int k = 0; k < 3; ++k) {
    const std::int64_t c = static_cast<std::int64_t>(std::floor(p[k] * inverse_cell)) + kOffset;
    key |= static_cast<std::uint64_t>(std::clamp<std::int64_t>(c, 0, kMax)) << (21 * k);
  }
  return key;
}
// The key of the cell `factor` times larger that contains the cell `key` (floor division of the indices).
std::uint64_t ParentKey(std::uint64_t key, int factor) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20, kMask = (std::int64_t{1} << 21) - 1;
  std::uint64_t parent = 0;
  for (int k = 0; k < 3; ++k) {
    const std::int64_t c = static_cast<std::int64_t>((key >> (21 * k)) & kMask) - kOffset;
    const std::int64_t p = (c >= 0 ? c : c - (factor - 1)) / factor + kOffset;
    parent |= static_cast<std::uint64_t>(p) << (21 * k);
  }
  return parent;
}
std::uint64_t OffsetKey(std::uint64_t key, int dx, int dy, int dz) {
  // Neighbour cells; callers stay away from the clamped border, so the fields do not over- or underflow.
  const std::int64_t d = dx + (std::int64_t{dy} << 21) + (std::int64_t{dz} << 42);
  return static_cast<std::uint64_t>(static_cast<std::int64_t>(key) + d);
}

}  // namespace

ModelSamples ModelSamplesFromPly(const SurfelPlyData& ply) {
  ModelSamples model;
  const std::size_t n = ply.size();
  model.positions.resize(n);
  model.valid_colour.resize(n);
  model.radiance.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    model.positions[i] = {ply.x[i], ply.y[i], ply.z[i]};
    model.valid_colour[i] = ply.color_state[i] == static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
    model.radiance[i] = {ply.radiance_r[i], ply.radiance_g[i], ply.radiance_b[i]};
  }
  return model;
}

// ------------------------------------------------------------------------------------------ completeness
bool SeenSurfaceOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(SeenSurfaceOptions, voxel_m, 0);
  HDRSLAM_CHECK_OPTION_GE(SeenSurfaceOptions, pixel_stride, 1);
  HDRSLAM_CHECK_OPTION_GE(SeenSurfaceOptions, visibility_factor, 1);
  HDRSLAM_CHECK_OPTION_GE(SeenSurfaceOptions, min_frames, 1);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(SeenSurfaceOptions, min_cos, 0, 1);
  HDRSLAM_CHECK_OPTION_GE(SeenSurfaceOptions, min_depth_m, 0);
  HDRSLAM_CHECK_OPTION_GT(SeenSurfaceOptions, max_depth_m, min_depth_m);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(SeenSurfaceOptions, max_incidence_deg, 0, 90);
  return true;
}

double SeenSurface::total_area_m2() const {
  double total = 0.0;
  for (float a : area_m2) total += a;
  return total;
}

SeenSurface SampleSeenSurface(const Scene& scene, const CameraInfo& camera,
                              const std::vector<Eigen::Isometry3d>& world_from_camera,
                              const SeenSurfaceOptions& options) {
  options.Check();
  const int stride = options.pixel_stride;
  CameraInfo sampled = camera;  // every stride-th pixel: pixel centres move as in Intrinsics::Downsampled
  sampled.width = camera.width / stride;
  sampled.height = camera.height / stride;
  sampled.fx = camera.fx / stride;
  sampled.fy = camera.fy / stride;
  sampled.cx = (camera.cx + 0.5) / stride - 0.5;
  sampled.cy = (camera.cy + 0.5) / stride - 0.5;
  HDRSLAM_CHECK(sampled.width > 0 && sampled.height > 0, "SampleSeenSurface: pixel_stride {} exceeds the {}x{} image",
                stride, camera.width, camera.height);
  RenderOptions render_options;
  render_options.num_threads = options.num_threads;
  const ViewRenderer renderer(sampled, render_options);

  // Per pixel: the camera-frame point at depth 1 (b, so the point is z b), and the footprint factor
  // cos(alpha) / (fx fy) of eq. footprint = z^2 cos(alpha) / (fx fy |cos(theta)|), cos(alpha) = 1 / |b|.
  const int w = sampled.width, h = sampled.height;
  const PinholeCamera pinhole(sampled.fx, sampled.fy, sampled.cx, sampled.cy, sampled.distortion);
  std::vector<Eigen::Vector3f> unit_depth(static_cast<std::size_t>(w) * h);
  std::vector<float> footprint(unit_depth.size());
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector3d b = pinhole.Backproject(u, v, 1.0);
      unit_depth[v * w + u] = b.cast<float>();
      footprint[v * w + u] = static_cast<float>(1.0 / b.norm() / (sampled.fx * sampled.fy));
    }

  const double inverse_voxel = 1.0 / options.voxel_m;
  const bool limit_incidence = options.max_incidence_deg < 90.0;  // 90: no limit (cos 90 deg is not exactly 0)
  const float min_cos_incidence = static_cast<float>(std::cos(options.max_incidence_deg * std::numbers::pi / 180.0));
  struct Sample {
    std::uint64_t key;
    float area;
    Eigen::Vector3f point;
  };
  std::vector<Sample> samples;
  samples.reserve(unit_depth.size());
  // Voxels, structure of arrays behind a key -> index map; visibility cells count frames (last_frame makes each
  // frame count once per cell).
  std::unordered_map<std::uint64_t, std::uint32_t> voxel_index, cell_index;
  std::vector<double> area_sum;  // sum over frames of the frame's footprint sum
  std::vector<Eigen::Vector3d> point_sum;
  std::vector<std::uint32_t> point_count, voxel_cell;
  std::vector<std::uint32_t> cell_frames, cell_last_frame;
  const int factor = options.visibility_factor;
  RenderedView view;
  for (std::size_t f = 0; f < world_from_camera.size(); ++f) {
    renderer.Render(scene, world_from_camera[f], &view);
    const Eigen::Matrix3f rotation = world_from_camera[f].linear().cast<float>();
    const Eigen::Vector3f translation = world_from_camera[f].translation().cast<float>();
    samples.clear();
    for (int v = 0; v < h; ++v) {
      const float* depth = view.depth_m.ptr<float>(v);
      const cv::Vec3f* normal = view.normal.ptr<cv::Vec3f>(v);
      for (int u = 0; u < w; ++u) {
        const float z = depth[u];
        if (!(z > 0.0f) || z < options.min_depth_m || z > options.max_depth_m) continue;
        const Eigen::Vector3f& b = unit_depth[v * w + u];
        const float cos_theta = std::abs(normal[u][0] * b.x() + normal[u][1] * b.y() + normal[u][2] * b.z()) / b.norm();
        if (limit_incidence && cos_theta < min_cos_incidence) continue;  // the depth camera returns no depth here
        const float area = z * z * footprint[v * w + u] / std::max(cos_theta, static_cast<float>(options.min_cos));
        const Eigen::Vector3f point = rotation * (z * b) + translation;
        samples.push_back({CellKey(point, inverse_voxel), area, point});
      }
    }
    // One update per voxel and frame: the frame's samples sorted by voxel.
    std::sort(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) { return a.key < b.key; });
    for (std::size_t i = 0; i < samples.size();) {
      std::size_t j = i;
      double area = 0.0;
      Eigen::Vector3d point = Eigen::Vector3d::Zero();
      for (; j < samples.size() && samples[j].key == samples[i].key; ++j) {
        area += samples[j].area;
        point += samples[j].point.cast<double>();
      }
      const auto [it, inserted] = voxel_index.try_emplace(samples[i].key, static_cast<std::uint32_t>(area_sum.size()));
      if (inserted) {
        const auto [cell, new_cell] =
            cell_index.try_emplace(ParentKey(samples[i].key, factor), static_cast<std::uint32_t>(cell_frames.size()));
        if (new_cell) {
          cell_frames.push_back(0);
          cell_last_frame.push_back(std::numeric_limits<std::uint32_t>::max());
        }
        area_sum.push_back(0.0);
        point_sum.push_back(Eigen::Vector3d::Zero());
        point_count.push_back(0);
        voxel_cell.push_back(cell->second);
      }
      const std::uint32_t k = it->second, c = voxel_cell[k];
      if (cell_last_frame[c] != f) {
        cell_last_frame[c] = static_cast<std::uint32_t>(f);
        ++cell_frames[c];
      }
      area_sum[k] += area;
      point_sum[k] += point;
      point_count[k] += static_cast<std::uint32_t>(j - i);
      i = j;
    }
  }

  SeenSurface seen;
  seen.voxel_m = options.voxel_m;
  seen.num_frames = static_cast<int>(world_from_camera.size());
  seen.voxels_seen = area_sum.size();
  for (std::size_t k = 0; k < area_sum.size(); ++k) {
    const std::uint32_t frames = cell_frames[voxel_cell[k]];
    if (frames < static_cast<std::uint32_t>(options.min_frames)) continue;
    seen.centroid.push_back((point_sum[k] / point_count[k]).cast<float>());
    // The mean over the frames that saw the voxel's cell: frames that missed a thin slice add 0, so its area
    // stays unbiased.
    seen.area_m2.push_back(static_cast<float>(area_sum[k] / frames));
    seen.frames.push_back(frames);
  }
  return seen;
}

std::string CompletenessResult::BriefReport() const {
  return fmt::format("valid-colour completeness {:.2f}%: {:.4f} of {:.4f} m^2 seen ({} of {} voxels), {} valid samples",
                     100.0 * completeness, covered_area_m2, seen_area_m2, covered_voxels, seen_voxels, model_valid);
}

nlohmann::json CompletenessResult::ToJson() const {
  return {{"completeness", completeness},   {"seen_area_m2", seen_area_m2},   {"covered_area_m2", covered_area_m2},
          {"seen_voxels", seen_voxels},     {"covered_voxels", covered_voxels}, {"model_samples", model_valid}};
}

CompletenessResult ValidColourCompleteness(const SeenSurface& seen, const ModelSamples& model, double radius_m,
                                           int num_threads) {
  HDRSLAM_CHECK(std::isfinite(radius_m) && radius_m > 0.0, "ValidColourCompleteness: radius_m must be > 0, got {}",
                radius_m);
  HDRSLAM_CHECK(model.valid_colour.size() == model.positions.size(),
                "ValidColourCompleteness: {} positions but {} valid flags", model.positions.size(),
                model.valid_colour.size());
  // Hash grid of cell radius_m over the valid samples: a point within radius_m lies in one of the 27 cells.
  const double inverse_cell = 1.0 / radius_m;
  std::vector<std::pair<std::uint64_t, Eigen::Vector3f>> cells;
  for (std::size_t i = 0; i < model.size(); ++i)
    if (model.valid_colour[i] && model.positions[i].allFinite())
      cells.emplace_back(CellKey(model.positions[i], inverse_cell), model.positions[i]);
  std::sort(cells.begin(), cells.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::unordered_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> ranges;  // key -> [begin, end)
  ranges.reserve(cells.size());
  for (std::size_t i = 0; i < cells.size();) {
    std::size_t j = i;
    while (j < cells.size() && cells[j].first == cells[i].first) ++j;
    ranges.emplace(cells[i].first, std::make_pair(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j)));
    i = j;
  }

  const float radius2 = static_cast<float>(radius_m * radius_m);
  std::vector<std::uint8_t> covered(seen.centroid.size(), 0);
  constexpr std::size_t kBlock = 4096;
  ParallelFor(
      0, (seen.centroid.size() + kBlock - 1) / kBlock,
      [&](std::size_t block) {
        const std::size_t end = std::min(seen.centroid.size(), (block + 1) * kBlock);
        for (std::size_t v = block * kBlock; v < end; ++v) {
          const Eigen::Vector3f& p = seen.centroid[v];
          const std::uint64_t key = CellKey(p, inverse_cell);
          for (int dz = -1; dz <= 1 && !covered[v]; ++dz)
            for (int dy = -1; dy <= 1 && !covered[v]; ++dy)
              for (int dx = -1; dx <= 1 && !covered[v]; ++dx) {
                const auto it = ranges.find(OffsetKey(key, dx, dy, dz));
                if (it == ranges.end()) continue;
                for (std::uint32_t i = it->second.first; i < it->second.second; ++i)
                  if ((cells[i].second - p).squaredNorm() <= radius2) {
                    covered[v] = 1;
                    break;
                  }
              }
        }
      },
      num_threads);

  CompletenessResult result;
  result.model_valid = cells.size();
  result.seen_voxels = seen.centroid.size();
  for (std::size_t v = 0; v < seen.centroid.size(); ++v) {
    result.seen_area_m2 += seen.area_m2[v];
    if (covered[v]) {
      result.covered_area_m2 += seen.area_m2[v];
      ++result.covered_voxels;
    }
  }
  result.completeness = result.seen_area_m2 > 0.0 ? result.covered_area_m2 / result.seen_area_m2 : 0.0;
  return result;
}

// ---------------------------------------------------------------------------------------- radiance error
bool RadianceErrorOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(RadianceErrorOptions, surface_tolerance_m, 0);
  return true;
}

std::string RadianceErrorResult::BriefReport() const {
  return fmt::format("relative radiance error of {} valid surfels: median {:.2f}%, p90 {:.2f}%, mean {:.2f}% (channel "
                     "scales {:.4g} {:.4g} {:.4g}; {} without a surface, {} black)",
                     evaluated, 100.0 * median, 100.0 * p90, 100.0 * mean, channel_scale.x(), channel_scale.y(),
                     channel_scale.z(), no_surface, black);
}

nlohmann::json RadianceErrorResult::ToJson() const {
  return {{"evaluated", evaluated},
          {"no_surface", no_surface},
          {"black", black},
          {"channel_scale", {channel_scale.x(), channel_scale.y(), channel_scale.z()}},
          {"median", median},
          {"p90", p90},
          {"mean", mean}};
}

std::vector<Eigen::Vector3d> TrueRadiance(const Scene& scene, const ModelSamples& model,
                                          const RadianceErrorOptions& options) {
  options.Check();
  std::vector<Eigen::Vector3d> points;
  std::vector<std::size_t> which;
  for (std::size_t i = 0; i < model.size(); ++i)
    if (i < model.valid_colour.size() && model.valid_colour[i]) {
      points.push_back(model.positions[i].cast<double>());
      which.push_back(i);
    }
  // Scene::RadianceAt parallelises with the scene's own thread count.
  const std::vector<Eigen::Vector3d> found = scene.RadianceAt(points, options.surface_tolerance_m);
  std::vector<Eigen::Vector3d> truth(model.size(), Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
  for (std::size_t k = 0; k < which.size(); ++k) truth[which[k]] = found[k];
  return truth;
}

RadianceErrorResult RadianceError(const Scene& scene, const ModelSamples& model, const RadianceErrorOptions& options) {
  return RadianceError(TrueRadiance(scene, model, options), model);
}

RadianceErrorResult RadianceError(const std::vector<Eigen::Vector3d>& truth, const ModelSamples& model,
                                  ScaleFit fit) {
  const std::size_t n = model.size();
  HDRSLAM_CHECK(model.valid_colour.size() == n && model.radiance.size() == n && truth.size() == n,
                "RadianceError: {} positions, {} valid flags, {} radiances and {} truths", n, model.valid_colour.size(),
                model.radiance.size(), truth.size());
  RadianceErrorResult result;
  std::vector<std::size_t> evaluated;
  std::vector<double> ratios[3];
  for (std::size_t i = 0; i < n; ++i) {
    if (!model.valid_colour[i]) continue;
    if (!truth[i].allFinite()) {
      ++result.no_surface;
      continue;
    }
    if (!(truth[i].array() > 0.0).any()) {
      ++result.black;
      continue;
    }
    evaluated.push_back(i);
    for (int c = 0; c < 3; ++c)
      if (truth[i][c] > 0.0 && model.radiance[i][c] > 0.0) ratios[c].push_back(truth[i][c] / model.radiance[i][c]);
  }
  // A CRF fixes each channel only up to scale: truth_c ~ scale_c estimate_c, scale_c = median(truth / estimate).
  if (fit == ScaleFit::kPerChannel) {
    for (int c = 0; c < 3; ++c) {
      const double m = Median(std::move(ratios[c]));
      result.channel_scale[c] = std::isfinite(m) ? m : 1.0;
    }
  } else {
    std::vector<double> pooled;
    for (const auto& r : ratios) pooled.insert(pooled.end(), r.begin(), r.end());
    const double m = Median(std::move(pooled));
    result.channel_scale.setConstant(std::isfinite(m) ? m : 1.0);
  }
  result.evaluated = evaluated.size();
  result.errors.resize(evaluated.size());
  double sum = 0.0;
  for (std::size_t k = 0; k < evaluated.size(); ++k) {
    const std::size_t i = evaluated[k];
    double worst = 0.0;
    for (int c = 0; c < 3; ++c)
      if (truth[i][c] > 0.0)
        worst = std::max(worst, std::abs(result.channel_scale[c] * model.radiance[i][c] - truth[i][c]) / truth[i][c]);
    result.errors[k] = static_cast<float>(worst);
    sum += worst;
  }
  if (!evaluated.empty()) {
    result.mean = sum / evaluated.size();
    result.median = Percentile(result.errors, 50.0);
    result.p90 = Percentile(result.errors, 90.0);
  }
  return result;
}

}  // namespace hdrslam
