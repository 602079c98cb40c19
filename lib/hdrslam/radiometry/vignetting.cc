#include "hdrslam/radiometry/vignetting.h"

#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

namespace hdrslam {

std::string VignettingMap::Validate(const cv::Mat& factors) {
  if (factors.empty()) return "empty map";
  if (factors.type() != CV_32FC3) return "map must be 3-channel 32-bit float";
  for (int y = 0; y < factors.rows; ++y) {
    const auto* row = factors.ptr<cv::Vec3f>(y);
    for (int x = 0; x < factors.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float v = row[x][c];
        if (!std::isfinite(v) || v <= 0.0f || v > 1.0f + 1e-6f)
          return fmt::format("value {} at pixel ({}, {}) channel {} is outside (0, 1]", v, x, y, "RGB"[c]);
      }
    }
  }
  return {};
}

VignettingMap::VignettingMap(cv::Mat factors) : factors_(std::move(factors)) {
  const std::string problem = Validate(factors_);
  if (!problem.empty()) throw Error("invalid vignetting map: " + problem);
}

VignettingMap VignettingMap::Uniform(int width, int height) {
  return VignettingMap(cv::Mat(height, width, CV_32FC3, cv::Scalar(1.0f, 1.0f, 1.0f)));
}

cv::Mat VignettingMap::NormalizeToUnitMax(const cv::Mat& factors) {
  std::vector<cv::Mat> planes;
  cv::split(factors, planes);
  for (auto& plane : planes) {
    double max_value = 0.0;
    cv::minMaxLoc(plane, nullptr, &max_value);
    if (max_value > 0.0) plane /= max_value;
    cv::max(plane, kMinFactor, plane);
    cv::min(plane, 1.0f, plane);
  }
  cv::Mat out;
  cv::merge(planes, out);
  return out;
}

}  // namespace hdrslam
