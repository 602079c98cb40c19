// A surfel model against the simulator's truth in one call (hdrslam-evaluate colour): the radiance error of
// the benchmark (per-channel scales) and with one global scale, valid-colour and geometric completeness on the
// seen surface, the fraction of never-valid surfels (always under- or overexposed), the distance of surfels to
// the true surface, and all of it per class of true radiance (dark / mid / bright), the paper's claims as numbers.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/slam/surfel_ply.h"

namespace hdrslam {

struct ModelEvaluationOptions {
  RadianceErrorOptions radiance;        // the truth lookup of valid surfels (2 cm)
  double completeness_radius_m = 0.01;  // a seen voxel is covered by a surfel within this distance
  // Geometry accuracy: a surfel's distance to the nearest true surface; surfels with none within this distance
  // are counted as outliers and left out of the statistics. Metres.
  double max_surface_distance_m = 0.05;
  int num_threads = 0;  // 0 = all hardware threads
  bool Check() const;   // throws hdrslam::Error naming the field
};

// Classes of true radiance by Rec. 709 luminance (scene units). The two bounds are the terciles of the
// truth: area-weighted over the seen surface when one is given (so they do not depend on the model), else over
// the evaluated surfels. A class holds luminances in [min_luminance, max_luminance).
struct RadianceClassResult {
  std::string name;  // "dark", "mid", "bright"
  double min_luminance = 0.0, max_luminance = 0.0;
  double seen_area_m2 = 0.0;       // of the seen surface in this class (0 without one)
  double completeness = 0.0;       // valid-colour completeness of that area (0 without a seen surface)
  RadianceErrorResult radiance;    // the evaluated surfels of the class, with the model-wide channel scales
  nlohmann::json ToJson() const;
};

struct ModelEvaluation {
  std::size_t surfels = 0, valid = 0, underexposed = 0, overexposed = 0;  // by the PLY's color_state
  // (underexposed + overexposed) / surfels: color_state != 0, which the PLY sets only for surfels ALWAYS under-
  // or overexposed; a surfel saturated in some frames but valid in others is valid, so "ever saturated" is unknown.
  double never_valid_fraction = 0.0;
  RadianceErrorResult radiance;        // per-channel scale fit: what reconstruct_bench prints
  RadianceErrorResult radiance_global; // one scale for all channels
  bool has_seen_surface = false;       // the completeness figures below need ground-truth poses
  CompletenessResult colour_completeness;    // valid-colour surfels within the radius of the seen surface
  CompletenessResult geometry_completeness;  // any surfel within the radius
  ErrorStatistics surface_distance_m;        // surfels within max_surface_distance_m of the truth
  std::size_t surface_outliers = 0;          // surfels farther than that
  double surface_distance_p90_m = 0.0;
  std::string class_basis;                   // "seen surface (area)" or "evaluated surfels"
  std::array<RadianceClassResult, 3> classes;  // dark, mid, bright
  std::vector<float> surface_distances_m;      // per surfel in model order, NaN for outliers (histograms)
  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // all but the per-surfel arrays
};

// `seen`: the surface the ground-truth frames saw (SampleSeenSurface), or nullptr (no completeness).
ModelEvaluation EvaluateModel(const Scene& scene, const SurfelPlyData& model, const SeenSurface* seen,
                              const ModelEvaluationOptions& options = {});

}  // namespace hdrslam
