// Per-pixel vignetting V(u) of eq. (1)-(2): attenuation factors in (0, 1], maximum 1, one map per channel.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace hdrslam {

class VignettingMap {
 public:
  VignettingMap() = default;
  // `factors` is CV_32FC3 (R, G, B). Throws hdrslam::Error unless every value lies in (0, 1].
  explicit VignettingMap(cv::Mat factors);
  // No vignetting (all ones).
  static VignettingMap Uniform(int width, int height);

  bool empty() const { return factors_.empty(); }
  int width() const { return factors_.cols; }
  int height() const { return factors_.rows; }
  const cv::Mat& factors() const { return factors_; }  // CV_32FC3, RGB
  float at(int x, int y, int c) const { return factors_.at<cv::Vec3f>(y, x)[c]; }

  // Empty string when `factors` is a valid map, else what is wrong (naming the pixel).
  static std::string Validate(const cv::Mat& factors);
  // Divides each channel by its maximum, then clamps to (0, 1] (minimum kMinFactor).
  static cv::Mat NormalizeToUnitMax(const cv::Mat& factors);
  static constexpr float kMinFactor = 1e-3f;

 private:
  cv::Mat factors_;
};

}  // namespace hdrslam
