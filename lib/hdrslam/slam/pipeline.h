// The HDR dense SLAM system of the paper (Fig. 3): every frame is preprocessed (eq. 2, colour state, pyramid),
// tracked against the model's prediction, fused (Keller's rules and the four-case colour rule, eq. 4), the model
// is predicted at the new pose (depth, radiance, saturation, eq. 5), and the map-aware controller chooses the
// next exposure from the prediction (eq. 6).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/exposure_control.h"
#include "hdrslam/slam/exposure_estimation.h"
#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/fusion.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/surfel_map.h"
#include "hdrslam/slam/tracker.h"
#include "hdrslam/slam/tracking.h"

namespace hdrslam {

struct SlamOptions {
  PreprocessOptions preprocess;
  TrackingOptions tracking;
  FusionOptions fusion;
  PredictionOptions prediction;
  MapExposureOptions exposure_control;        // the map-aware controller (section 5)
  ExposureEstimationOptions exposure_estimation;  // frames without a known exposure
  double initial_exposure_ms = 10.0;          // the controller's first request
  // Frames without a recorded exposure: false = tracked by geometry, then the exposure estimated at that pose;
  // true = taken at the latest estimate and tracked with the photometric term, the exposure re-estimated and the
  // frame re-tracked up to 4 rounds (DenseSlam::TrackWithoutExposure). Opt-in: it keeps the simulated circuit
  // along a wall from sliding (300 frames: 78.0 -> 6.3 cm), but on the 50 real Kinect frames it doubles the ATE
  // (6.05 -> 12.30 mm) and costs 1.5x tracking time (docs/reconstruct.md).
  bool photometric_without_exposure = false;
  bool Check() const;  // checks every nested options struct
};

struct StageTimings {  // milliseconds
  double preprocess = 0, track = 0, fuse = 0, predict = 0, control = 0, total = 0;
  StageTimings& operator+=(const StageTimings& other) {  // sums over frames
    preprocess += other.preprocess, track += other.track, fuse += other.fuse;
    predict += other.predict, control += other.control, total += other.total;
    return *this;
  }
};

// What happened to one frame (one entry of report.json).
struct FrameReport {
  int index = 0;
  double timestamp = 0.0;
  double exposure_ms = 0.0;        // used for rectification: recorded, or estimated when not recorded
  bool exposure_estimated = false;
  ExposureEstimate exposure_estimate;  // when estimated
  double gain = 1.0;
  TrackingResult tracking;         // ok = false: the frame was not fused
  bool fused = false;
  FusionStats fusion;
  std::size_t surfels = 0;         // map size after the frame
  MapExposureResult control;       // the controller's decision for the next frame
  StageTimings timings;
  std::string BriefReport() const;
};

// The pipeline holds its stages (preprocessor, tracker, exposure estimator, fuser, predictor, controller), each
// with its options checked once and its own buffers, and the state between frames: the map, the prediction and
// the latest accepted pose.
class DenseSlam {
 public:
  // Throws hdrslam::Error for invalid options or a CRF/vignetting map that does not fit the camera.
  DenseSlam(const CameraInfo& camera, const InverseResponse& crf, const VignettingMap& vignetting,
            const SlamOptions& options = {});
  // What the constructor checks, in its order and with its messages, without building the pipeline (no maps, no
  // remap tables): for a tool that must refuse a camera before it creates any output. The CRF fits any camera.
  static void CheckInputs(const CameraInfo& camera, const VignettingMap& vignetting, const SlamOptions& options = {});

  // The world frame is the first camera's unless set before the first frame (e.g. its ground-truth pose).
  void SetFirstPose(const Eigen::Isometry3d& world_from_camera);

  // Fig. 3: preprocess -> track -> fuse -> predict -> control. Throws hdrslam::Error for a frame that does not fit
  // the camera (size, type); a frame that cannot be tracked is reported (tracking.ok = false) and not fused.
  FrameReport ProcessFrame(const RgbdInput& input);
  // The same stages with the pose given (external tracking, or the re-fusion pass of loop closure): no tracking,
  // the frame is fused at `world_from_camera` (camera-to-world) as if tracking had returned it.
  FrameReport ProcessFrameAt(const RgbdInput& input, const Eigen::Isometry3d& world_from_camera);
  // Relocalisation: the frame tracked as ProcessFrame does, but against the model predicted at `guess` (a pose a
  // place-recognition candidate verified) instead of the last accepted pose. When it is not fused, the state is
  // as before the call (the prediction at the last accepted pose).
  FrameReport ProcessFrameFrom(const RgbdInput& input, const Eigen::Isometry3d& guess);

  const SurfelMap& map() const { return map_; }
  const ModelPrediction& prediction() const { return prediction_; }  // at the latest tracked pose
  const Eigen::Isometry3d& world_from_camera() const { return world_from_camera_; }  // latest accepted pose
  // The map-aware controller's request for the next frame (eq. 6 applied to the prediction).
  double next_exposure_ms() const { return controller_.request_ms(); }
  const Intrinsics& intrinsics() const { return preprocessor_.intrinsics(); }
  const SlamOptions& options() const { return options_; }
  int frames_processed() const { return frames_processed_; }
  // The latest frame as preprocessed (and, without a recorded exposure, with its estimated exposure applied).
  const Frame& last_frame() const { return frame_; }
  const Preprocessor& preprocessor() const { return preprocessor_; }

 private:
  FrameReport Process(const RgbdInput& input, const Eigen::Isometry3d* given_pose);
  TrackingResult Track(const Frame& frame, const Eigen::Isometry3d* given_pose);
  void EstimateExposure(const TrackingResult& tracking, Frame* frame, FrameReport* report);
  void TrackWithoutExposure(Frame* frame, FrameReport* report);
  void Fuse(const Frame& frame, FrameReport* report);

  SlamOptions options_;
  Preprocessor preprocessor_;
  SurfelMap map_;
  ModelPrediction prediction_;
  MapExposureController controller_;
  Tracker tracker_;
  ExposureEstimator exposure_estimator_;
  Fuser fuser_;
  ViewPredictor predictor_;  // keeps the index candidates of fuser_'s next frame
  Eigen::Isometry3d world_from_camera_ = Eigen::Isometry3d::Identity();
  Frame frame_;  // the latest frame (its buffers are reused by nothing else: kept for loop closure)
  int frames_processed_ = 0;
  int frames_fused_ = 0;
  int last_fused_frame_ = 0;  // frame index of the latest fused frame
};

}  // namespace hdrslam
