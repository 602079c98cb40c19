// EvaluateModel: the reconstruction metrics of reconstruction_metrics.h composed, plus the surface distance and
// the radiance classes (terciles of the true luminance).
#include "hdrslam/eval/model_evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

constexpr const char* kClassNames[3] = {"dark", "mid", "bright"};

double Luminance(const Eigen::Vector3d& l) { return Luminance709(l.x(), l.y(), l.z()); }

int ClassOf(double luminance, const std::array<double, 2>& bounds) {
  return luminance < bounds[0] ? 0 : luminance < bounds[1] ? 1 : 2;
}

// The values at cumulative weight 1/3 and 2/3 of the total (weights all 1: the count terciles).
std::array<double, 2> Terciles(const std::vector<double>& values, const std::vector<double>& weights) {
  std::vector<std::size_t> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  const double total = std::accumulate(weights.begin(), weights.end(), 0.0);
  std::array<double, 2> bounds{0.0, 0.0};
  double cumulative = 0.0;
  int next = 0;
  for (std::size_t k = 0; k < order.size() && next < 2; ++k) {
    cumulative += weights[order[k]];
    while (next < 2 && cumulative >= total * (next + 1) / 3.0) bounds[next++] = values[order[k]];
  }
  return bounds;
}

}  // namespace

bool ModelEvaluationOptions::Check() const {
  radiance.Check();
  HDRSLAM_CHECK_OPTION_FINITE_GT(ModelEvaluationOptions, completeness_radius_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(ModelEvaluationOptions, max_surface_distance_m, 0);
  HDRSLAM_CHECK_OPTION_GE(ModelEvaluationOptions, num_threads, 0);
  return true;
}

nlohmann::json RadianceClassResult::ToJson() const {
  return {{"name", name},
          {"min_luminance", min_luminance},
          {"max_luminance", std::isfinite(max_luminance) ? nlohmann::json(max_luminance) : nlohmann::json(nullptr)},
          {"seen_area_m2", seen_area_m2},
          {"completeness", completeness},
          {"radiance_error", radiance.ToJson()}};
}

std::string ModelEvaluation::BriefReport() const {
  std::string report = fmt::format(
      "{} surfels ({} valid, {:.1f}% never valid); radiance error median {:.2f}%, p90 {:.2f}% (global scale {:.2f}%, "
      "{:.2f}%); surface distance RMSE {:.2f} mm ({} outliers)",
      surfels, valid, 100.0 * never_valid_fraction, 100.0 * radiance.median, 100.0 * radiance.p90,
      100.0 * radiance_global.median, 100.0 * radiance_global.p90, 1e3 * surface_distance_m.rmse, surface_outliers);
  if (has_seen_surface)
    report += fmt::format("; completeness {:.2f}% valid colour, {:.2f}% geometry",
                          100.0 * colour_completeness.completeness, 100.0 * geometry_completeness.completeness);
  return report;
}

nlohmann::json ModelEvaluation::ToJson() const {
  nlohmann::json json = {{"surfels", surfels},
                         {"valid", valid},
                         {"underexposed", underexposed},
                         {"overexposed", overexposed},
                         {"never_valid_fraction", never_valid_fraction},
                         {"radiance_error", radiance.ToJson()},
                         {"radiance_error_global_scale", radiance_global.ToJson()},
                         {"surface_distance_m", surface_distance_m.ToJson()},
                         {"surface_outliers", surface_outliers},
                         {"class_basis", class_basis}};
  json["surface_distance_m"]["p90"] = surface_distance_p90_m;
  if (has_seen_surface) {
    json["colour_completeness"] = colour_completeness.ToJson();
    json["geometry_completeness"] = geometry_completeness.ToJson();
  }
  for (const RadianceClassResult& c : classes) json["classes"].push_back(c.ToJson());
  return json;
}

ModelEvaluation EvaluateModel(const Scene& scene, const SurfelPlyData& ply, const SeenSurface* seen,
                              const ModelEvaluationOptions& options) {
  options.Check();
  ModelEvaluation result;
  const ModelSamples model = ModelSamplesFromPly(ply);
  result.surfels = model.size();
  for (std::uint8_t state : ply.color_state) {
    result.valid += state == static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
    result.underexposed += state == static_cast<std::uint8_t>(SurfelPlyColourState::kUnderexposed);
    result.overexposed += state == static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed);
  }
  result.never_valid_fraction =
      result.surfels ? static_cast<double>(result.surfels - result.valid) / result.surfels : 0.0;

  // Radiance error: the truth looked up once, then both scale fits (RadianceError(scene, ...) does the same).
  const std::vector<Eigen::Vector3d> truth = TrueRadiance(scene, model, options.radiance);
  result.radiance = RadianceError(truth, model, ScaleFit::kPerChannel);
  result.radiance_global = RadianceError(truth, model, ScaleFit::kGlobal);

  // Geometry: every surfel's distance to the nearest true surface.
  result.surface_distances_m.assign(model.size(), std::numeric_limits<float>::quiet_NaN());
  constexpr std::size_t kBlock = 1024;
  ParallelFor(
      0, (model.size() + kBlock - 1) / kBlock,
      [&](std::size_t block) {
        RayHit hit;
        for (std::size_t i = block * kBlock; i < std::min(model.size(), (block + 1) * kBlock); ++i)
          if (scene.NearestSurface(model.positions[i].cast<double>(), options.max_surface_distance_m, &hit))
            result.surface_distances_m[i] = static_cast<float>(hit.distance);
      },
      options.num_threads);
  std::vector<double> distances;
  std::vector<float> distances_float;
  for (float d : result.surface_distances_m)
    if (std::isfinite(d)) distances.push_back(d), distances_float.push_back(d);
  result.surface_outliers = model.size() - distances.size();
  result.surface_distance_m = ErrorStatistics::Of(distances);
  result.surface_distance_p90_m = distances_float.empty() ? 0.0 : Percentile(std::move(distances_float), 90.0);

  // Classes of true luminance: bounds from the seen surface (area-weighted) or from the evaluated surfels.
  std::vector<double> voxel_luminance;
  if (seen) {
    result.has_seen_surface = true;
    result.colour_completeness = ValidColourCompleteness(*seen, model, options.completeness_radius_m, options.num_threads);
    ModelSamples geometry = model;
    std::fill(geometry.valid_colour.begin(), geometry.valid_colour.end(), 1);
    result.geometry_completeness =
        ValidColourCompleteness(*seen, geometry, options.completeness_radius_m, options.num_threads);
    std::vector<Eigen::Vector3d> centroids;
    for (const Eigen::Vector3f& c : seen->centroid) centroids.push_back(c.cast<double>());
    for (const Eigen::Vector3d& l : scene.RadianceAt(centroids, options.radiance.surface_tolerance_m))
      voxel_luminance.push_back(l.allFinite() ? Luminance(l) : std::numeric_limits<double>::quiet_NaN());
  }
  // The evaluated surfels, in the order of radiance.errors (RadianceError's selection).
  std::vector<double> surfel_luminance;
  for (std::size_t i = 0; i < model.size(); ++i)
    if (model.valid_colour[i] && truth[i].allFinite() && (truth[i].array() > 0.0).any())
      surfel_luminance.push_back(Luminance(truth[i]));
  std::array<double, 2> bounds;
  if (seen) {
    std::vector<double> values, weights;
    for (std::size_t v = 0; v < voxel_luminance.size(); ++v)
      if (std::isfinite(voxel_luminance[v])) values.push_back(voxel_luminance[v]), weights.push_back(seen->area_m2[v]);
    bounds = Terciles(values, weights);
    result.class_basis = "seen surface (area)";
  } else {
    bounds = Terciles(surfel_luminance, std::vector<double>(surfel_luminance.size(), 1.0));
    result.class_basis = "evaluated surfels";
  }
  std::array<std::vector<float>, 3> class_errors;
  for (std::size_t k = 0; k < surfel_luminance.size(); ++k)
    class_errors[ClassOf(surfel_luminance[k], bounds)].push_back(result.radiance.errors[k]);
  for (int c = 0; c < 3; ++c) {
    RadianceClassResult& out = result.classes[c];
    out.name = kClassNames[c];
    out.min_luminance = c == 0 ? 0.0 : bounds[c - 1];
    out.max_luminance = c == 2 ? std::numeric_limits<double>::infinity() : bounds[c];
    out.radiance.channel_scale = result.radiance.channel_scale;
    out.radiance.evaluated = class_errors[c].size();
    if (!class_errors[c].empty()) {
      out.radiance.median = Percentile(class_errors[c], 50.0);
      out.radiance.p90 = Percentile(class_errors[c], 90.0);
      out.radiance.mean = std::accumulate(class_errors[c].begin(), class_errors[c].end(), 0.0) / class_errors[c].size();
    }
    if (seen) {
      SeenSurface part;
      part.voxel_m = seen->voxel_m;
      part.num_frames = seen->num_frames;
      for (std::size_t v = 0; v < voxel_luminance.size(); ++v)
        if (std::isfinite(voxel_luminance[v]) && ClassOf(voxel_luminance[v], bounds) == c) {
          part.centroid.push_back(seen->centroid[v]);
          part.area_m2.push_back(seen->area_m2[v]);
          part.frames.push_back(seen->frames[v]);
        }
      const CompletenessResult completeness =
          ValidColourCompleteness(part, model, options.completeness_radius_m, options.num_threads);
      out.seen_area_m2 = completeness.seen_area_m2;
      out.completeness = completeness.completeness;
    }
  }
  return result;
}

}  // namespace hdrslam
