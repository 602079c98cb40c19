// Model quality against the simulator's truth: valid-colour completeness, defined on the true surface so that
// pruning the model cannot raise it, and the relative radiance error of valid surfels after per-channel scale
// fits (a CRF fixes each channel only up to scale).
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/slam/surfel_ply.h"

namespace hdrslam {

// The model as plain arrays (so the metrics need nothing of slam/ but this struct).
struct ModelSamples {
  std::vector<Eigen::Vector3f> positions;   // world frame, metres
  std::vector<std::uint8_t> valid_colour;   // 1: the colour is valid (c1 > 0)
  std::vector<Eigen::Vector3f> radiance;    // linear, map scale; empty when only completeness is asked
  std::size_t size() const { return positions.size(); }
};
ModelSamples ModelSamplesFromPly(const SurfelPlyData& ply);

// --------------------------------------------------------------------------------------- completeness
struct SeenSurfaceOptions {
  double voxel_m = 0.01;  // the true surface is binned into voxels of this edge
  // Render every pixel_stride-th pixel (a camera of 1/stride the resolution). A pixel's footprint should stay
  // below voxel_m, or a frame that sees a voxel may miss it: 640x480 at stride 2 is 7.6 mm at 2 m.
  int pixel_stride = 2;
  // Frames are counted on cells of visibility_factor voxels per edge, so that a frame whose samples miss a
  // thin slice of surface in one voxel still counts as having seen it.
  int visibility_factor = 2;
  int min_frames = 5;      // keep voxels whose cell was seen in at least this many distinct frames
  double min_cos = 0.1;    // footprints of grazing pixels are capped at 1/min_cos of their frontal area
  // The depth sensor's deterministic limits (the simulator's DepthNoiseOptions): a pixel whose depth the camera
  // cannot measure (out of range, or viewed at more than max_incidence_deg from its normal) did not see the
  // surface, since no depth-based method can reconstruct it from that view. Random dropouts are not modelled.
  double min_depth_m = 0.0;
  double max_depth_m = std::numeric_limits<double>::infinity();
  double max_incidence_deg = 90.0;
  int num_threads = 0;     // 0 = all hardware threads (rendering)
  bool Check() const;      // throws hdrslam::Error naming the field
};

// The true surface the ground-truth frames saw, as voxels whose visibility cell at least min_frames frames saw.
struct SeenSurface {
  double voxel_m = 0.0;
  int num_frames = 0;
  std::size_t voxels_seen = 0;            // voxels seen at all, before the min_frames filter
  std::vector<Eigen::Vector3f> centroid;  // per kept voxel: mean of its surface samples, world frame, metres
  std::vector<float> area_m2;             // per kept voxel: the true surface area it contains (estimate)
  std::vector<std::uint32_t> frames;      // per kept voxel: distinct frames that saw its visibility cell
  double total_area_m2() const;
};

// Renders each ground-truth pose (ViewRenderer at 1/pixel_stride resolution), bins the surface points into
// voxels and counts the distinct frames per visibility cell. A voxel's area is the mean, over the frames that
// saw its cell, of the summed footprints of its samples (pixel footprint = z^2 cos(alpha) / (fx fy |cos(theta)|), alpha the
// ray's angle to the optical axis, theta to the surface normal, lens distortion ignored for the footprint).
SeenSurface SampleSeenSurface(const Scene& scene, const CameraInfo& camera,
                              const std::vector<Eigen::Isometry3d>& world_from_camera,
                              const SeenSurfaceOptions& options = {});

struct CompletenessResult {
  double completeness = 0.0;  // covered area / seen area
  double seen_area_m2 = 0.0, covered_area_m2 = 0.0;
  std::size_t seen_voxels = 0, covered_voxels = 0;
  std::size_t model_valid = 0;  // valid-colour samples of the model
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// The fraction of the seen area (area-weighted voxels) whose centroid has a valid-colour model sample within
// radius_m (a hash grid of cell radius_m over the valid samples).
CompletenessResult ValidColourCompleteness(const SeenSurface& seen, const ModelSamples& model,
                                           double radius_m = 0.01, int num_threads = 0);

// -------------------------------------------------------------------------------------- radiance error
struct RadianceErrorOptions {
  // The truth of a surfel is Scene::RadianceAt: the radiance of the nearest surface point within this distance
  // (surfels sit up to ~1 cm off the surface). Surfels with no surface that near are counted, not evaluated.
  double surface_tolerance_m = 0.02;
  int num_threads = 0;  // 0 = all hardware threads
  bool Check() const;
};

struct RadianceErrorResult {
  std::size_t evaluated = 0;  // valid surfels with a truth
  std::size_t no_surface = 0; // valid surfels with no true surface within the tolerance
  std::size_t black = 0;      // valid surfels whose true radiance is 0 in every channel (no relative error)
  Eigen::Vector3d channel_scale{1.0, 1.0, 1.0};  // truth ~ scale .* estimate: median(truth / estimate) per channel
  double median = 0.0, p90 = 0.0, mean = 0.0;    // of the per-surfel error
  std::vector<float> errors;  // per evaluated surfel, in model order
  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // all but `errors`
};

// How the estimate is scaled onto the truth: one factor per channel (a CRF fixes each channel only up to
// scale), or one factor for all three (the median of the pooled per-channel ratios; then the error also sees
// a wrong white balance).
enum class ScaleFit { kPerChannel, kGlobal };

// Per valid surfel: max over channels c (with truth_c > 0) of |scale_c estimate_c - truth_c| / truth_c.
RadianceErrorResult RadianceError(const Scene& scene, const ModelSamples& model,
                                  const RadianceErrorOptions& options = {});
// The same against truths already looked up (truth[i] NaN: no surface; the scale fit and the error).
RadianceErrorResult RadianceError(const std::vector<Eigen::Vector3d>& truth, const ModelSamples& model,
                                  ScaleFit fit = ScaleFit::kPerChannel);
// Scene::RadianceAt of the valid samples, in model order (NaN where invalid or no surface within the tolerance).
std::vector<Eigen::Vector3d> TrueRadiance(const Scene& scene, const ModelSamples& model,
                                          const RadianceErrorOptions& options = {});

}  // namespace hdrslam
