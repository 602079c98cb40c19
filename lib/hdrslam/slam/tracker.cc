#include "hdrslam/slam/tracker.h"

namespace hdrslam {

Tracker::Tracker(const TrackingOptions& options)
    : options_(options), geometric_options_(options), workspace_(MakeTrackingWorkspace()) {
  options_.Check();
  geometric_options_.use_photometric = false;
}

TrackingResult Tracker::Track(const Frame& frame, const ModelPrediction& prediction,
                              const Eigen::Isometry3d& initial_guess) {
  return TrackFrame(frame, prediction, initial_guess, frame.exposure_known ? options_ : geometric_options_,
                    workspace_.get());
}

}  // namespace hdrslam
