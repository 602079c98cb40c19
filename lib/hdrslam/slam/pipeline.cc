#include "hdrslam/slam/pipeline.h"

#include <fmt/format.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {

double ElapsedMs(Timer* timer) {
  const double ms = timer->ElapsedSeconds() * 1e3;
  timer->Restart();
  return ms;
}

// The LDR baseline fuses raw levels: preprocessing must not rectify them.
SlamOptions WithColourMode(SlamOptions options) {
  if (options.fusion.colour == ColourMode::kLdr) options.preprocess.rectify = false;
  return options;
}

}  // namespace

void DenseSlam::CheckInputs(const CameraInfo& camera, const VignettingMap& vignetting, const SlamOptions& options) {
  const SlamOptions effective = WithColourMode(options);
  Preprocessor::CheckInputs(camera, vignetting, effective.preprocess);
  MapExposureController::CheckInputs(effective.initial_exposure_ms, effective.exposure_control);
  effective.Check();
}

bool SlamOptions::Check() const {
  preprocess.Check();
  tracking.Check();
  fusion.Check();
  prediction.Check();
  exposure_control.Check();
  exposure_estimation.Check();
  HDRSLAM_CHECK_OPTION_GT(SlamOptions, initial_exposure_ms, 0);
  return true;
}

std::string FrameReport::BriefReport() const {
  std::string exposure = exposure_estimated ? exposure_estimate.BriefReport() : fmt::format("{:.4g} ms", exposure_ms);
  return fmt::format("frame {}: {}; {}; {}; {} surfels; next {}", index, exposure, tracking.BriefReport(),
                     fused ? fusion.BriefReport() : std::string("not fused"), surfels, control.BriefReport());
}

DenseSlam::DenseSlam(const CameraInfo& camera, const InverseResponse& crf, const VignettingMap& vignetting,
                     const SlamOptions& options)
    : options_(WithColourMode(options)),
      preprocessor_(camera, crf, vignetting, options_.preprocess),
      controller_(options_.initial_exposure_ms, options_.exposure_control),
      tracker_(options_.tracking),
      exposure_estimator_(options_.exposure_estimation),
      fuser_(options_.fusion),
      predictor_(options_.prediction, /*keep_index_candidates=*/true) {
  options_.Check();
}

void DenseSlam::SetFirstPose(const Eigen::Isometry3d& world_from_camera) {
  HDRSLAM_CHECK(frames_fused_ == 0, "the first pose can only be set before the first frame is fused");
  world_from_camera_ = world_from_camera;
}

FrameReport DenseSlam::ProcessFrame(const RgbdInput& input) { return Process(input, nullptr); }

FrameReport DenseSlam::ProcessFrameAt(const RgbdInput& input, const Eigen::Isometry3d& world_from_camera) {
  return Process(input, &world_from_camera);
}

FrameReport DenseSlam::Process(const RgbdInput& input, const Eigen::Isometry3d* given_pose) {
  Timer stage, total;
  FrameReport report;
  report.index = input.index;
  report.timestamp = input.timestamp;

  // Preprocessing (section 4.1): undistortion, eq. (2), colour states, the pyramid.
  Frame frame = preprocessor_.Process(input);
  report.timings.preprocess = ElapsedMs(&stage);

  // Tracking (section 4.3) against the prediction at the last accepted pose; then, for a frame recorded without
  // its exposure, the exposure (HDRFusion), timed with tracking.
  report.tracking = Track(frame, given_pose);
  EstimateExposure(report.tracking, &frame, &report);
  report.timings.track = ElapsedMs(&stage);

  // Fusion (section 4.4, eq. 4): a frame whose pose was rejected is never fused.
  if (report.tracking.ok) Fuse(frame, &report);
  report.surfels = map_.live();
  report.timings.fuse = ElapsedMs(&stage);

  // View prediction (section 4.5) at the latest accepted pose: the next frame's tracking target and S of eq. (5).
  // Recency counts from the last fused frame, so a stretch of rejected frames does not empty the prediction that
  // relocalisation needs.
  predictor_.Predict(map_, world_from_camera_, preprocessor_.intrinsics(), last_fused_frame_, &prediction_);
  report.timings.predict = ElapsedMs(&stage);

  // Exposure control (section 5, eq. 6), decided at the exposure this frame was actually taken with.
  report.control = controller_.Update(prediction_.saturation, frame.exposure_ms);
  report.timings.control = ElapsedMs(&stage);
  report.timings.total = total.ElapsedSeconds() * 1e3;
  ++frames_processed_;
  frame_ = std::move(frame);
  return report;
}

// The first frame with geometry defines the world (and, without recorded exposures, the unit of exposure); a
// given pose is taken as it is.
TrackingResult DenseSlam::Track(const Frame& frame, const Eigen::Isometry3d* given_pose) {
  if (frames_fused_ > 0 && !given_pose) return tracker_.Track(frame, prediction_, world_from_camera_);
  TrackingResult first;
  first.ok = true;
  first.world_from_camera = given_pose ? *given_pose : world_from_camera_;
  return first;
}

// Without recorded exposures, the exposure is estimated against the model once the frame is placed; the LDR
// baseline does not rectify, so it has no use for one.
void DenseSlam::EstimateExposure(const TrackingResult& tracking, Frame* frame, FrameReport* report) {
  if (!frame->exposure_known && options_.preprocess.rectify && tracking.ok) {
    report->exposure_estimated = true;
    report->exposure_estimate =
        exposure_estimator_.EstimateAndApply(tracking.world_from_camera, prediction_, frames_fused_ == 0, frame);
  }
  report->exposure_ms = frame->exposure_ms;
  report->gain = frame->gain;
}

// The index map comes from the candidates the predictor kept at the previous frame (the map has not changed
// since), so the map is projected once per frame.
void DenseSlam::Fuse(const Frame& frame, FrameReport* report) {
  report->fusion = fuser_.Fuse(frame, report->tracking.world_from_camera, frame.index, &map_,
                               predictor_.index_candidates());
  report->fused = true;
  world_from_camera_ = report->tracking.world_from_camera;
  last_fused_frame_ = frame.index;
  if (!map_.empty()) ++frames_fused_;
}

}  // namespace hdrslam
