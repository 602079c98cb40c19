// Frame-to-model tracking (section 4.3, after ElasticFusion): projective point-to-plane ICP against the model
// prediction plus a photometric term on log radiance (HDR space, so frames at different exposures align),
// coarse to fine over the pyramid, Gauss-Newton on the 6x6 normal equations. Saturated pixels never enter the
// photometric term. Failures (too few inliers, large residual, implausible motion) are reported, not thrown.
#pragma once

#include <array>
#include <string>

#include <Eigen/Geometry>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/prediction.h"

namespace hdrslam {

struct TrackingOptions {
  std::array<int, kPyramidLevels> iterations = {10, 5, 4};  // per level, fine (0) to coarse; ElasticFusion's
  bool use_photometric = true;      // false: geometry only (ICP)
  double icp_weight = 10.0;         // ElasticFusion's weighting: A = A_rgb + w^2 A_icp, b = b_rgb + w b_icp
  double max_point_distance_m = 0.1;   // ICP correspondence gate
  double max_normal_angle_deg = 20.0;  // ICP correspondence gate
  double max_photometric_residual = 1.0;  // log2 luminance; larger residuals are outliers
  // Failure detection.
  double min_inlier_ratio = 0.25;       // ICP inliers over pixels with depth (level 0)
  double max_icp_rmse_m = 0.02;
  double max_translation_m = 0.20;      // per frame, against the initial guess
  double max_rotation_deg = 20.0;
  bool Check() const;
};

struct TrackingResult {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  bool ok = false;
  std::string failure;        // empty when ok: which check failed
  int icp_inliers = 0;        // level 0
  double inlier_ratio = 0.0;  // icp_inliers / pixels with depth
  double icp_rmse_m = 0.0;    // point-to-plane, level 0 inliers
  int photometric_inliers = 0;
  double photometric_rmse = 0.0;  // log2 luminance
  int iterations = 0;         // total over levels
  std::string BriefReport() const;
};

// Aligns `frame` to `prediction` (made at prediction.world_from_camera), starting from `initial_guess`
// (world_from_camera of the frame). The result's pose is the refined world_from_camera.
TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options);

}  // namespace hdrslam
