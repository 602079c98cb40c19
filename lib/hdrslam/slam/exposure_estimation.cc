#include "hdrslam/slam/exposure_estimation.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

inline float Luminance(const cv::Vec3f& rgb) { return 0.2126f * rgb[0] + 0.7152f * rgb[1] + 0.0722f * rgb[2]; }

using WeightedValue = std::pair<float, float>;  // (value, weight), weight > 0

}  // namespace

bool ExposureEstimationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(ExposureEstimationOptions, min_pixels, 1);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, max_depth_difference_m, 0);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, max_exposure_ms, min_exposure_ms);
  return true;
}

std::string ExposureEstimate::BriefReport() const {
  if (!ok) return fmt::format("no exposure estimate ({} pixels)", pixels);
  return fmt::format("estimated exposure {:.4g} ms from {} pixels (spread {:.3f} stops)", exposure_ms, pixels, spread);
}

namespace {

// EstimateExposure with `options` checked.
ExposureEstimate Estimate(const Frame& frame, const Eigen::Isometry3d& world_from_camera,
                          const ModelPrediction& prediction, const ExposureEstimationOptions& options) {
  ExposureEstimate estimate;
  const PredictedLevel& predicted = prediction.levels[0];
  if (predicted.vertex.empty() || prediction.radiance.empty()) return estimate;
  const Eigen::Isometry3f predicted_from_frame =
      (prediction.world_from_camera.inverse() * world_from_camera).cast<float>();
  const Intrinsics& k = predicted.intrinsics;
  const FrameLevel& level = frame.levels[0];
  std::vector<WeightedValue> log_ratios;
  log_ratios.reserve(static_cast<std::size_t>(level.vertex.total() / 4));
  // Every second pixel in both directions is plenty for a single scalar.
  for (int y = 0; y < level.vertex.rows; y += 2) {
    const cv::Vec3f* vertex = level.vertex.ptr<cv::Vec3f>(y);
    const cv::Vec3f* radiance = frame.radiance.ptr<cv::Vec3f>(y);
    const float* weight = frame.colour_weight.ptr<float>(y);
    for (int x = 0; x < level.vertex.cols; x += 2) {
      if (vertex[x][2] <= 0.0f || weight[x] <= 0.0f) continue;
      const float observed = Luminance(radiance[x]);
      if (!(observed > 0.0f)) continue;
      const Eigen::Vector3f p = predicted_from_frame * Eigen::Vector3f(vertex[x][0], vertex[x][1], vertex[x][2]);
      if (p.z() <= 0.0f) continue;
      const Eigen::Vector2f uv = k.Project(p);
      if (!k.Contains(uv.x(), uv.y())) continue;
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      const float z_model = predicted.vertex.at<cv::Vec3f>(v, u)[2];
      if (z_model <= 0.0f || std::abs(z_model - p.z()) > options.max_depth_difference_m) continue;
      const float model = Luminance(prediction.radiance.at<cv::Vec3f>(v, u));
      if (!(model > 0.0f)) continue;
      // Observed at unit exposure: L1 = U / (g V) = t L, so t = L1 / L_model.
      log_ratios.push_back({std::log2(observed / model), weight[x]});
    }
  }
  estimate.pixels = static_cast<int>(log_ratios.size());
  if (estimate.pixels < options.min_pixels) return estimate;
  // Every weight is > 0 (zero-weight pixels are skipped above), so neither weighted median is util's NaN.
  const auto median = static_cast<float>(WeightedMedian(log_ratios));
  std::vector<WeightedValue> deviations;
  deviations.reserve(log_ratios.size());
  for (const auto& [value, weight] : log_ratios) deviations.push_back({std::abs(value - median), weight});
  estimate.spread = static_cast<float>(WeightedMedian(std::move(deviations)));
  estimate.exposure_ms = std::exp2(static_cast<double>(median));
  estimate.ok = estimate.exposure_ms >= options.min_exposure_ms && estimate.exposure_ms <= options.max_exposure_ms;
  return estimate;
}

}  // namespace

ExposureEstimate EstimateExposure(const Frame& frame, const Eigen::Isometry3d& world_from_camera,
                                  const ModelPrediction& prediction, const ExposureEstimationOptions& options) {
  options.Check();
  return Estimate(frame, world_from_camera, prediction, options);
}

ExposureEstimator::ExposureEstimator(const ExposureEstimationOptions& options) : options_(options) { options_.Check(); }

ExposureEstimate ExposureEstimator::EstimateAndApply(const Eigen::Isometry3d& world_from_camera,
                                                     const ModelPrediction& prediction, bool first_frame,
                                                     Frame* frame) {
  if (first_frame) return {true, 1.0, 0, 0.0};  // the unit of the map's exposure scale
  const ExposureEstimate estimate = Estimate(*frame, world_from_camera, prediction, options_);
  if (estimate.ok) {
    ApplyExposure(estimate.exposure_ms, frame);
    last_exposure_ms_ = estimate.exposure_ms;
  } else {
    ApplyExposure(last_exposure_ms_, frame);  // the previous frame's, so the map keeps growing
  }
  return estimate;
}

void ApplyExposure(double exposure_ms, Frame* frame) {
  HDRSLAM_CHECK(std::isfinite(exposure_ms) && exposure_ms > 0.0, "exposure {} ms must be > 0", exposure_ms);
  const double factor = exposure_ms / frame->exposure_ms;  // relative to what the frame was rectified with
  frame->radiance *= 1.0 / factor;
  frame->colour_weight *= factor * factor;
  const float log_factor = static_cast<float>(std::log2(factor));
  for (FrameLevel& level : frame->levels) level.intensity -= log_factor;  // NaN stays NaN
  frame->exposure_ms = exposure_ms;
}

}  // namespace hdrslam
