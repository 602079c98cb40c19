#include "hdrslam/eval/mesh_evaluation.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

// The closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5: Voronoi regions).
Eigen::Vector3f ClosestPointOnTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                                       const Eigen::Vector3f& c) {
  const Eigen::Vector3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const float sum = va + vb + vc;
  if (!(sum > 0)) return a;  // degenerate
  return a + ab * (vb / sum) + ac * (vc / sum);
}

}  // namespace

CompletenessResult TriangleCompleteness(const SeenSurface& seen, const ColouredMesh& mesh, double radius_m,
                                        int num_threads) {
  HDRSLAM_CHECK(radius_m > 0 && std::isfinite(radius_m), "TriangleCompleteness: radius_m must be > 0");
  const float inv = static_cast<float>(1.0 / radius_m);
  auto cell = [&](const Eigen::Vector3f& p) { return Eigen::Vector3i((p * inv).array().floor().cast<int>()); };
  auto key = [](const Eigen::Vector3i& c) {
    constexpr std::uint64_t kMask = (1u << 21) - 1;
    return ((static_cast<std::uint64_t>(c.x()) & kMask) << 42) | ((static_cast<std::uint64_t>(c.y()) & kMask) << 21) |
           (static_cast<std::uint64_t>(c.z()) & kMask);
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> entries;
  std::vector<std::uint32_t> large;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& [i, j, k] = mesh.triangles[t];
    const Eigen::Vector3f& a = mesh.positions[i];
    const Eigen::Vector3f& b = mesh.positions[j];
    const Eigen::Vector3f& c = mesh.positions[k];
    const Eigen::Vector3i lo = cell(a.cwiseMin(b).cwiseMin(c)), hi = cell(a.cwiseMax(b).cwiseMax(c));
    if (((hi - lo).array() > 16).any()) {  // large triangles (not the exporter's): tested against every point
      large.push_back(static_cast<std::uint32_t>(t));
      continue;
    }
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) entries.push_back({key({x, y, z}), static_cast<std::uint32_t>(t)});
  }
  std::sort(entries.begin(), entries.end());
  const float r2 = static_cast<float>(radius_m * radius_m);
  std::vector<std::uint8_t> covered(seen.centroid.size(), 0);
  auto near = [&](const Eigen::Vector3f& p, std::uint32_t t) {
    const auto& [i, j, l] = mesh.triangles[t];
    return (ClosestPointOnTriangle(p, mesh.positions[i], mesh.positions[j], mesh.positions[l]) - p).squaredNorm() <= r2;
  };
  ParallelFor(0, seen.centroid.size(), [&](std::size_t v) {
    const Eigen::Vector3f& p = seen.centroid[v];
    for (std::uint32_t t : large)
      if (near(p, t)) {
        covered[v] = 1;
        return;
      }
    const Eigen::Vector3i lo = cell(p.array() - static_cast<float>(radius_m));
    const Eigen::Vector3i hi = cell(p.array() + static_cast<float>(radius_m));
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const std::uint64_t k = key({x, y, z});
          auto it = std::lower_bound(entries.begin(), entries.end(), std::make_pair(k, std::uint32_t{0}));
          for (; it != entries.end() && it->first == k; ++it) {
            if (near(p, it->second)) {
              covered[v] = 1;
              return;
            }
          }
        }
  }, num_threads);
  CompletenessResult result;
  result.model_valid = mesh.triangles.size();
  result.seen_voxels = seen.centroid.size();
  for (std::size_t v = 0; v < seen.centroid.size(); ++v) {
    result.seen_area_m2 += seen.area_m2[v];
    if (!covered[v]) continue;
    ++result.covered_voxels;
    result.covered_area_m2 += seen.area_m2[v];
  }
  result.completeness = result.seen_area_m2 > 0 ? result.covered_area_m2 / result.seen_area_m2 : 0.0;
  return result;
}

bool MeshEvaluationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(MeshEvaluationOptions, samples, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshEvaluationOptions, max_surface_distance_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshEvaluationOptions, completeness_radius_m, 0);
  return radiance.Check();
}

std::string MeshEvaluation::BriefReport() const {
  return fmt::format("{} vertices, {} triangles, {:.3f} m^2; distance to the truth median {:.2f} mm, p90 {:.2f} mm "
                     "({} of {} samples beyond the limit); completeness {} (to the triangles {}); radiance error median {:.2f}%, p90 "
                     "{:.2f}% ({} samples)",
                     vertices, triangles, area_m2, 1e3 * distance_median_m, 1e3 * distance_p90_m, surface_outliers,
                     samples, has_seen_surface ? fmt::format("{:.2f}%", 100.0 * completeness.completeness) : "n/a",
                     has_seen_surface ? fmt::format("{:.2f}%", 100.0 * triangle_completeness.completeness) : "n/a",
                     100.0 * radiance.median, 100.0 * radiance.p90, radiance.evaluated);
}

nlohmann::json MeshEvaluation::ToJson() const {
  nlohmann::json json = {{"vertices", vertices}, {"triangles", triangles}, {"valid_vertices", valid_vertices},
                         {"area_m2", area_m2}, {"samples", samples},
                         {"surface_distance_m", {{"median", distance_median_m}, {"p90", distance_p90_m},
                                                 {"mean", distance_mean_m}, {"outliers", surface_outliers}}},
                         {"radiance", radiance.ToJson()}};
  if (has_seen_surface) json["completeness"] = completeness.ToJson();
  if (has_seen_surface) json["triangle_completeness"] = triangle_completeness.ToJson();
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
    result.triangle_completeness = TriangleCompleteness(*seen, mesh, options.completeness_radius_m, options.num_threads);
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
