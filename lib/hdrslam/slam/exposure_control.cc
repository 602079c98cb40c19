#include "hdrslam/slam/exposure_control.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

bool MapExposureOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(MapExposureOptions, sigma, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MapExposureOptions, step, 1);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(MapExposureOptions, keep_fraction, 0, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MapExposureOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(MapExposureOptions, max_exposure_ms, min_exposure_ms);
  return true;
}

constexpr EnumName<ExposureDecision> kExposureDecisionNames[] = {
    {ExposureDecision::kDecrease, "decrease"},
    {ExposureDecision::kKeep, "keep"},
    {ExposureDecision::kIncrease, "increase"}};

const char* ToString(ExposureDecision decision) { return ToName(decision, kExposureDecisionNames); }

std::string MapExposureResult::BriefReport() const {
  return fmt::format("{} -> {:.4g} ms ({} saturated pixels, vote {:.3g} of {:.3g})", ToString(decision),
                     next_exposure_ms, saturated_pixels, signed_sum, weight_sum);
}

double MapExposureWeight(double saturation, double exposure_ms, double gamma, double sigma) {
  const double d = 1.0 + std::abs(std::log2(std::abs(saturation) / exposure_ms));  // stops asked for, + 1
  return std::exp(1.0 / d) * std::exp(-gamma * gamma / (2.0 * sigma * sigma));
}

MapExposureResult ChooseNextExposure(const cv::Mat& saturation, double current_exposure_ms,
                                     const MapExposureOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!saturation.empty() && saturation.type() == CV_32F, "exposure control: S must be CV_32F");
  HDRSLAM_CHECK(std::isfinite(current_exposure_ms) && current_exposure_ms > 0.0,
                "exposure control: current exposure {} ms must be > 0", current_exposure_ms);
  const double cx = 0.5 * (saturation.cols - 1), cy = 0.5 * (saturation.rows - 1);
  const double half_diagonal = 0.5 * std::hypot(saturation.cols, saturation.rows);
  MapExposureResult result;
  const double min_vote_ms = options.min_exposure_ms * (1.0 + 1e-6), max_vote_ms = options.max_exposure_ms * (1.0 - 1e-6);
  for (int y = 0; y < saturation.rows; ++y) {
    const float* row = saturation.ptr<float>(y);
    for (int x = 0; x < saturation.cols; ++x) {
      const double s = row[x];
      if (s == 0.0 || !std::isfinite(s)) continue;
      // Hard limits: a surfel overexposed even at the shortest exposure the controller may ask for (or
      // underexposed at the longest) cannot be helped by a step its way, so it does not vote; otherwise a lamp
      // bulb would pin the exposure at the minimum for good.
      if (s > 0.0 && s <= min_vote_ms) continue;
      if (s < 0.0 && -s >= max_vote_ms) continue;
      const double gamma = std::hypot(x - cx, y - cy) / half_diagonal;
      const double w = MapExposureWeight(s, current_exposure_ms, gamma, options.sigma);
      result.signed_sum += s > 0.0 ? -w : w;  // overexposed: shorter; underexposed: longer
      result.weight_sum += w;
      ++result.saturated_pixels;
    }
  }
  double next = current_exposure_ms;
  if (std::abs(result.signed_sum) > options.keep_fraction * result.weight_sum && result.saturated_pixels > 0) {
    result.decision = result.signed_sum > 0.0 ? ExposureDecision::kIncrease : ExposureDecision::kDecrease;
    next = result.signed_sum > 0.0 ? current_exposure_ms * options.step : current_exposure_ms / options.step;
  }
  result.next_exposure_ms = std::clamp(next, options.min_exposure_ms, options.max_exposure_ms);
  return result;
}

MapExposureController::MapExposureController(double initial_request_ms, const MapExposureOptions& options)
    : options_(options), request_ms_(std::clamp(initial_request_ms, options.min_exposure_ms, options.max_exposure_ms)) {
  CheckInputs(initial_request_ms, options_);
}

void MapExposureController::CheckInputs(double initial_request_ms, const MapExposureOptions& options) {
  options.Check();
  HDRSLAM_CHECK(std::isfinite(initial_request_ms) && initial_request_ms > 0.0,
                "exposure control: the initial exposure {} ms must be > 0", initial_request_ms);
}

MapExposureResult MapExposureController::Update(const cv::Mat& saturation, double used_exposure_ms) {
  MapExposureResult result = ChooseNextExposure(saturation, used_exposure_ms, options_);
  if (result.decision == ExposureDecision::kIncrease) request_ms_ *= options_.step;
  if (result.decision == ExposureDecision::kDecrease) request_ms_ /= options_.step;
  request_ms_ = std::clamp(request_ms_, options_.min_exposure_ms, options_.max_exposure_ms);
  result.next_exposure_ms = request_ms_;
  return result;
}

}  // namespace hdrslam
