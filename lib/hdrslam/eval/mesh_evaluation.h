// An exported mesh against the simulator's truth (hdrslam-evaluate mesh, mesh_bench): the issue-24 figures on
// points drawn uniformly by area, beside which the surfel model's own (EvaluateModel) are printed.
#pragma once

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/io/mesh_ply.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {

struct MeshEvaluationOptions {
  std::size_t samples = 200000;         // points drawn uniformly by area (fixed seed), >= 1
  // Distance to the true surface: a sample with no surface within this distance is an outlier; it enters the
  // percentiles at this distance (so outliers count against the bar) and is counted. Metres.
  double max_surface_distance_m = 0.05;
  double completeness_radius_m = 0.01;  // a seen voxel is covered by the mesh within this distance
  RadianceErrorOptions radiance;        // the truth lookup of the coloured samples
  int num_threads = 0;                  // 0 = all hardware threads
  bool Check() const;                   // throws hdrslam::Error naming the field
};

struct MeshEvaluation {
  std::size_t vertices = 0, triangles = 0, valid_vertices = 0;
  double area_m2 = 0.0;
  std::size_t samples = 0, surface_outliers = 0;
  double distance_median_m = 0.0, distance_p90_m = 0.0, distance_mean_m = 0.0;
  bool has_seen_surface = false;
  // The seen area within completeness_radius_m of a mesh vertex or sample: the distance to the nearest of those is
  // at least the distance to the mesh, so this is a lower bound of the mesh's completeness.
  CompletenessResult completeness;
  // The same seen voxels with the point-to-triangle distance of each centroid to the mesh (exact; model_valid
  // counts the triangles).
  CompletenessResult triangle_completeness;
  // Samples on triangles whose three vertices are valid, radiance interpolated barycentrically; per-channel scales.
  RadianceErrorResult radiance;
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// The area of `seen` whose voxel centroid lies within radius_m of a triangle of `mesh` (a grid of radius_m cells
// over the triangles' boxes, exact point-to-triangle distances).
CompletenessResult TriangleCompleteness(const SeenSurface& seen, const ColouredMesh& mesh, double radius_m,
                                        int num_threads = 0);

// `seen`: the surface the ground-truth frames saw (SampleSeenSurface), or nullptr (no completeness).
MeshEvaluation EvaluateMesh(const Scene& scene, const ColouredMesh& mesh, const SeenSurface* seen,
                            const MeshEvaluationOptions& options = {});

}  // namespace hdrslam
