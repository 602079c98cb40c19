#include "hdrslam/eval/mesh_evaluation.h"

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {

bool MeshEvaluationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(MeshEvaluationOptions, samples, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshEvaluationOptions, max_surface_distance_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshEvaluationOptions, completeness_radius_m, 0);
  return radiance.Check();
}

std::string MeshEvaluation::BriefReport() const {
  return fmt::format("{} vertices, {} triangles, {:.3f} m^2; distance to the truth median {:.2f} mm, p90 {:.2f} mm "
                     "({} of {} samples beyond the limit); completeness {}; radiance error median {:.2f}%, p90 "
                     "{:.2f}% ({} samples)",
                     vertices, triangles, area_m2, 1e3 * distance_median_m, 1e3 * distance_p90_m, surface_outliers,
                     samples, has_seen_surface ? fmt::format("{:.2f}%", 100.0 * completeness.completeness) : "n/a",
                     100.0 * radiance.median, 100.0 * radiance.p90, radiance.evaluated);
}

nlohmann::json MeshEvaluation::ToJson() const {
  nlohmann::json json = {{"vertices", vertices}, {"triangles", triangles}, {"valid_vertices", valid_vertices},
                         {"area_m2", area_m2}, {"samples", samples},
                         {"surface_distance_m", {{"median", distance_median_m}, {"p90", distance_p90_m},
                                                 {"mean", distance_mean_m}, {"outliers", surface_outliers}}},
                         {"radiance", radiance.ToJson()}};
  if (has_seen_surface) json["completeness"] = completeness.ToJson();
  return json;
}

MeshEvaluation EvaluateMesh(const Scene& scene, const ColouredMesh& mesh, const SeenSurface* seen,
                            const MeshEvaluationOptions& options) {
  options.Check();
  MeshEvaluation result;
  result.vertices = mesh.vertex_count();
  result.triangles = mesh.triangles.size();
  result.area_m2 = mesh.Area();
  for (std::uint8_t state : mesh.color_state) result.valid_vertices += state == 0;
  const std::vector<MeshSample> samples = SampleMeshByArea(mesh, options.samples, 11);
  result.samples = samples.size();

  std::vector<double> distances(samples.size(), options.max_surface_distance_m);
  std::vector<std::uint8_t> outlier(samples.size(), 1);
  ParallelFor(0, samples.size(), [&](std::size_t k) {
    RayHit hit;
    if (scene.NearestSurface(samples[k].position.cast<double>(), options.max_surface_distance_m, &hit)) {
      distances[k] = hit.distance;
      outlier[k] = 0;
    }
  }, options.num_threads);
  for (std::uint8_t o : outlier) result.surface_outliers += o;
  if (!distances.empty()) {
    double sum = 0.0;
    for (double d : distances) sum += d;
    result.distance_mean_m = sum / distances.size();
    result.distance_median_m = Percentile(distances, 50.0);
    result.distance_p90_m = Percentile(distances, 90.0);
  }

  if (seen) {
    result.has_seen_surface = true;
    ModelSamples cover;
    cover.positions = mesh.positions;
    for (const MeshSample& s : samples) cover.positions.push_back(s.position);
    cover.valid_colour.assign(cover.positions.size(), 1);
    result.completeness = ValidColourCompleteness(*seen, cover, options.completeness_radius_m, options.num_threads);
  }

  ModelSamples coloured;
  for (const MeshSample& s : samples) {
    const auto& [a, b, c] = mesh.triangles[s.triangle];
    if (mesh.color_state[a] != 0 || mesh.color_state[b] != 0 || mesh.color_state[c] != 0) continue;
    coloured.positions.push_back(s.position);
    coloured.valid_colour.push_back(1);
    coloured.radiance.push_back(s.barycentric[0] * mesh.radiance[a] + s.barycentric[1] * mesh.radiance[b] +
                                s.barycentric[2] * mesh.radiance[c]);
  }
  RadianceErrorOptions radiance_options = options.radiance;
  radiance_options.num_threads = options.num_threads;
  result.radiance = RadianceError(scene, coloured, radiance_options);
  result.radiance.errors = {};
  return result;
}

}  // namespace hdrslam
