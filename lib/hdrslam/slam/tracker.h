// The tracking stage of Fig. 3 (section 4.3) as an object: its options checked once, and TrackFrame's buffers
// held from frame to frame, so a frame allocates nothing once warm.
#pragma once

#include <memory>

#include <Eigen/Geometry>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/tracking.h"

namespace hdrslam {

class Tracker {
 public:
  explicit Tracker(const TrackingOptions& options);  // throws hdrslam::Error naming a bad field

  // TrackFrame against `prediction` from `initial_guess`. A frame without a recorded exposure has no radiance
  // scale yet (its exposure is estimated after tracking), so it is tracked by geometry alone.
  TrackingResult Track(const Frame& frame, const ModelPrediction& prediction, const Eigen::Isometry3d& initial_guess);
  const TrackingOptions& options() const { return options_; }

 private:
  TrackingOptions options_;
  TrackingOptions geometric_options_;  // options_ without the photometric term
  std::shared_ptr<TrackingWorkspace> workspace_;
};

}  // namespace hdrslam
