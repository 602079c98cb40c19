// Frame-to-model tracking (section 4.3, after ElasticFusion): projective point-to-plane ICP against the model
// prediction plus a photometric term on log radiance (HDR space, so frames at different exposures align),
// coarse to fine over the pyramid, Gauss-Newton on the 6x6 normal equations. Saturated pixels never enter the
// photometric term. Failures (too few inliers, large residual, implausible motion) are reported, not thrown.
#pragma once

#include <array>
#include <memory>
#include <string>

#include <Eigen/Geometry>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/prediction.h"

namespace hdrslam {

struct TrackingOptions {
  // Gauss-Newton iterations at most per level, fine (0) to coarse. ElasticFusion's {10, 5, 4} spends most of the
  // time at the finest level; started from the converged coarse levels, the fine level needs a couple of steps,
  // so {2, 4, 6} spends the iterations where they are needed (figures: docs/reconstruct.md, the stage table).
  std::array<int, kPyramidLevels> iterations = {2, 4, 6};
  bool use_photometric = true;      // false: geometry only (ICP)
  double icp_weight = 10.0;         // w per metre: A = A_rgb + w^2 A_icp, b = b_rgb + w^2 b_icp (see TrackFrame)
  double max_point_distance_m = 0.1;   // ICP correspondence gate
  double max_normal_angle_deg = 20.0;  // ICP correspondence gate
  double max_photometric_residual = 1.0;  // log2 luminance; larger residuals are outliers
  // Failure detection.
  double min_inlier_ratio = 0.25;       // ICP inliers over pixels with depth (level 0)
  double max_icp_rmse_m = 0.02;
  double max_translation_m = 0.20;      // per frame, against the initial guess
  double max_rotation_deg = 20.0;
  int num_threads = 0;                  // 0 = all cores; the result does not depend on it
  bool Check() const;                   // throws hdrslam::Error naming the field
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
// (world_from_camera of the frame). The result's pose is the refined world_from_camera (also when !ok, for
// diagnosis; a caller must not fuse it then). Expected failures are in the result; inputs whose maps have the
// wrong type or size (e.g. a prediction without its coarse levels) throw hdrslam::Error.
//
// Units and weighting: the ICP residual is the point-to-plane distance in metres, unweighted inside the gates;
// the photometric residual is in log2 luminance (stops), not normalised, Huber-weighted beyond 1.345 sigma
// (sigma: the RMS photometric residual of the previous iteration, at least 0.01 stops). Both images are
// smoothed by a 3x3 binomial filter before they are compared (sub-pixel texture only adds bias). The ICP
// residuals are scaled by w = icp_weight (per metre), ElasticFusion's relative weight, so a point-to-plane
// residual of 1 cm weighs as much as 0.1 stops: A = A_rgb + w^2 A_icp, b = b_rgb + w^2 b_icp. (ElasticFusion's
// code adds w b_icp: its step then has the curvature of E_rgb + w^2 E_icp but the fixed point of
// E_rgb + w E_icp, so directions only ICP constrains move 1/w of a Gauss-Newton step per iteration; scaling
// the residual keeps Gauss-Newton exact.) The increment is left-multiplied in the prediction's camera frame,
// prediction_from_frame <- exp(xi) prediction_from_frame, and the step is an LDLT solve; directions the data
// does not constrain (eigenvalue of A < 1e-7 of the largest) keep the initial guess and fail the result.
TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options);

// TrackFrame's scratch buffers (tracking.cc), reused from call to call by their holder (Tracker, tracker.h).
struct TrackingWorkspace;
std::shared_ptr<TrackingWorkspace> MakeTrackingWorkspace();
// TrackFrame in `workspace` (no allocation once warm), with `options` already checked.
TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options,
                          TrackingWorkspace* workspace);

}  // namespace hdrslam
