#include "hdrslam/slam/pipeline.h"

#include <cmath>

#include <fmt/format.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {

// Frames without a recorded exposure: rounds of tracking at the latest exposure estimate and re-estimating it
// at the tracked pose (TrackWithoutExposure), at most.
constexpr int kExposureRounds = 4;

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

FrameReport DenseSlam::ProcessFrameFrom(const RgbdInput& input, const Eigen::Isometry3d& guess) {
  const Eigen::Isometry3d last_good = world_from_camera_;
  world_from_camera_ = guess;
  predictor_.Predict(map_, world_from_camera_, preprocessor_.intrinsics(), last_fused_frame_, &prediction_);
  FrameReport report = Process(input, nullptr);
  if (!report.fused) {
    world_from_camera_ = last_good;
    predictor_.Predict(map_, world_from_camera_, preprocessor_.intrinsics(), last_fused_frame_, &prediction_);
  }
  return report;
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
  if (options_.photometric_without_exposure && !frame.exposure_known && options_.preprocess.rectify &&
      frames_fused_ > 0 && !given_pose) {
    TrackWithoutExposure(&frame, &report);
  } else {
    report.tracking = Track(frame, given_pose);
    EstimateExposure(report.tracking, &frame, &report);
  }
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

// A frame without a recorded exposure (auto exposure without its log). Geometry alone slides along a view that
// is mostly one plane (a wall), and an exposure estimated at a slid pose absorbs the shading the slide brings,
// so both drift together (docs/reconstruct.md). So the frame is first taken at the latest estimate (an auto
// exposure changes little from frame to frame) and tracked with the photometric term, its exposure is estimated
// at that pose, and it is tracked again from there at that exposure, the exposure estimated once more. Where
// photometric tracking fails (a large exposure step), geometry alone places it, as before.
void DenseSlam::TrackWithoutExposure(Frame* frame, FrameReport* report) {
  report->exposure_estimated = true;
  ApplyExposure(exposure_estimator_.last_exposure_ms(), frame);
  frame->exposure_known = true;  // while it is tracked: the tracker then uses its photometric term
  TrackingResult tracking = tracker_.Track(*frame, prediction_, world_from_camera_);
  ExposureEstimate estimate;
  if (tracking.ok) {
    estimate = exposure_estimator_.Reestimate(tracking.world_from_camera, prediction_, frame);
    for (int round = 0; round < kExposureRounds && estimate.ok; ++round) {
      const double before_ms = frame->exposure_ms;
      const TrackingResult refined = tracker_.Track(*frame, prediction_, tracking.world_from_camera);
      if (!refined.ok) break;
      tracking = refined;
      const ExposureEstimate again =
          exposure_estimator_.Reestimate(tracking.world_from_camera, prediction_, frame);
      if (!again.ok) break;
      estimate = again;
      if (std::abs(std::log2(frame->exposure_ms / before_ms)) < 0.002) break;  // converged
    }
  }
  frame->exposure_known = false;
  if (!tracking.ok) {  // geometry alone, then the exposure at its pose
    tracking = tracker_.Track(*frame, prediction_, world_from_camera_);
    if (tracking.ok) estimate = exposure_estimator_.Reestimate(tracking.world_from_camera, prediction_, frame);
  }
  report->tracking = tracking;
  report->exposure_estimate = estimate;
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
