// Exposure of a frame recorded without exposure.txt (a camera's auto exposure), after HDRFusion (Li et al.
// 2016): once geometry-only tracking has placed the frame, the ratio of the model's predicted radiance to the
// frame's radiance rectified at unit exposure, over confidently observed pixels, is the frame's exposure.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Geometry>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/prediction.h"

namespace hdrslam {

struct ExposureEstimationOptions {
  int min_pixels = 200;                 // fewer usable pixel pairs: no estimate
  float max_depth_difference_m = 0.02f;  // the frame's point and the prediction's must be this close
  double min_exposure_ms = 1e-3, max_exposure_ms = 1e4;  // plausible range of the estimate
  bool Check() const;
};

struct ExposureEstimate {
  bool ok = false;
  double exposure_ms = 0.0;  // in the map's units: the first frame's exposure is 1 ms by definition
  int pixels = 0;            // pixel pairs used
  double spread = 0.0;       // median absolute deviation of log2 ratios (stops)
  std::string BriefReport() const;
};

// `frame` rectified at exposure 1 (Frame::exposure_known false), `world_from_camera` its tracked pose. The
// estimate is the confidence-weighted median of predicted / observed radiance (green channel and luminance
// agree for grey-ish scenes; luminance is used).
ExposureEstimate EstimateExposure(const Frame& frame, const Eigen::Isometry3d& world_from_camera,
                                  const ModelPrediction& prediction, const ExposureEstimationOptions& options);

// The pipeline's exposure step (Fig. 3, between tracking and fusion) for frames recorded without exposures:
// holds its checked options and the fallback exposure.
class ExposureEstimator {
 public:
  explicit ExposureEstimator(const ExposureEstimationOptions& options);  // throws hdrslam::Error naming a bad field
  ~ExposureEstimator();
  ExposureEstimator(ExposureEstimator&&) noexcept;
  ExposureEstimator& operator=(ExposureEstimator&&) noexcept;
  // Estimates the exposure of the unit-exposure `frame` tracked at `world_from_camera` (EstimateExposure) and
  // rescales the frame to it (ApplyExposure); a frame whose estimate fails takes the latest good estimate (1 ms
  // before any), so the map keeps growing. The first frame of the map defines the unit: 1 ms, frame unchanged.
  ExposureEstimate EstimateAndApply(const Eigen::Isometry3d& world_from_camera, const ModelPrediction& prediction,
                                    bool first_frame, Frame* frame);
  // The exposure of `frame`, already rectified at frame->exposure_ms, at `world_from_camera`: applied, and kept as
  // the latest estimate, when it lies within [min_exposure_ms, max_exposure_ms] (the estimate's ratio measured
  // against the model is t / frame->exposure_ms). For re-estimating a frame while its pose is refined.
  ExposureEstimate Reestimate(const Eigen::Isometry3d& world_from_camera, const ModelPrediction& prediction,
                              Frame* frame);
  double last_exposure_ms() const { return last_exposure_ms_; }  // the latest good estimate (1 ms before any)

 private:
  ExposureEstimationOptions options_;
  double last_exposure_ms_ = 1.0;

 public:
  struct Workspace;  // the estimate's buffers, reused from frame to frame

 private:
  std::unique_ptr<Workspace> workspace_;
};

// Rescales a unit-exposure frame to `exposure_ms`: radiance / t, confidence * t^2, log intensities - log2 t.
void ApplyExposure(double exposure_ms, Frame* frame);

}  // namespace hdrslam
