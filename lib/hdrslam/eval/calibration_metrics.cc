#include "hdrslam/eval/calibration_metrics.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

CrfError CompareInverseResponse(const InverseResponse::Table& candidate, const InverseResponse::Table& truth, int lo,
                                int hi) {
  HDRSLAM_CHECK(lo >= 0 && hi < InverseResponse::kLevels && lo < hi, "crf error: bad level range [{}, {}]", lo, hi);
  CrfError error;
  error.lo = lo;
  error.hi = hi;
  for (int c = 0; c < 3; ++c) {
    double cross = 0.0, norm = 0.0;
    for (int i = lo; i <= hi; ++i) {
      cross += candidate[c][i] * truth[c][i];
      norm += candidate[c][i] * candidate[c][i];
    }
    const double scale = norm > 0.0 ? cross / norm : 0.0;
    const double range = truth[c][hi] - truth[c][lo];
    double worst = 0.0, sum = 0.0;
    for (int i = lo; i <= hi; ++i) {
      const double e = std::abs(scale * candidate[c][i] - truth[c][i]) / range;
      worst = std::max(worst, e);
      sum += e * e;
    }
    error.scale[c] = scale;
    error.max_relative[c] = worst;
    error.rms_relative[c] = std::sqrt(sum / (hi - lo + 1));
  }
  return error;
}

CrfError CompareInverseResponse(const InverseResponse& candidate, const InverseResponse& truth) {
  const int lo = std::max(candidate.valid_min(), truth.valid_min());
  const int hi = std::min(candidate.valid_max(), truth.valid_max());
  HDRSLAM_CHECK(lo < hi, "crf error: the valid ranges [{}, {}] and [{}, {}] share fewer than 2 levels",
                candidate.valid_min(), candidate.valid_max(), truth.valid_min(), truth.valid_max());
  return CompareInverseResponse(candidate.table(), truth.table(), lo, hi);
}

nlohmann::json CrfError::ToJson() const {
  return {{"levels", {lo, hi}}, {"max_relative", max_relative}, {"rms_relative", rms_relative}, {"scale", scale}};
}

VignettingError CompareVignetting(const VignettingMap& candidate, const VignettingMap& truth) {
  HDRSLAM_CHECK(!candidate.empty() && candidate.width() == truth.width() && candidate.height() == truth.height(),
                "vignetting error: the maps are {}x{} and {}x{}", candidate.width(), candidate.height(), truth.width(),
                truth.height());
  VignettingError error;
  error.width = truth.width();
  error.height = truth.height();
  error.rms_relative = RmsRelativeError(candidate.factors(), truth.factors());
  const cv::Mat difference = candidate.factors() - truth.factors();
  error.relative = difference / truth.factors();
  const cv::Scalar mean_square = cv::mean(difference.mul(difference));
  std::vector<cv::Mat> channels;
  cv::split(cv::abs(error.relative), channels);
  for (int c = 0; c < 3; ++c) {
    error.rms_absolute[c] = std::sqrt(mean_square[c]);
    cv::minMaxLoc(channels[c], nullptr, &error.max_relative[c]);
  }
  return error;
}

std::string VignettingError::BriefReport() const {
  return fmt::format("per-pixel RMS relative error R {:.3f}% G {:.3f}% B {:.3f}% (max {:.3f}% {:.3f}% {:.3f}%)",
                     100 * rms_relative[0], 100 * rms_relative[1], 100 * rms_relative[2], 100 * max_relative[0],
                     100 * max_relative[1], 100 * max_relative[2]);
}

nlohmann::json VignettingError::ToJson() const {
  return {{"width", width},
          {"height", height},
          {"rms_relative", rms_relative},
          {"max_relative", max_relative},
          {"rms_absolute", rms_absolute}};
}

std::string CrfError::BriefReport() const {
  return fmt::format("max error R {:.3f}% G {:.3f}% B {:.3f}% of range (RMS {:.3f}% {:.3f}% {:.3f}%)",
                     100 * max_relative[0], 100 * max_relative[1], 100 * max_relative[2], 100 * rms_relative[0],
                     100 * rms_relative[1], 100 * rms_relative[2]);
}

}  // namespace hdrslam
