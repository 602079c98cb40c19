#include "hdrslam/export/tonemap.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

cv::Vec3b EncodeScaled(const Eigen::Vector3f& radiance, double scale) {
  return {SrgbEncode8(radiance.x() * scale), SrgbEncode8(radiance.y() * scale), SrgbEncode8(radiance.z() * scale)};
}

float LuminanceOf(const cv::Vec3f& c) { return static_cast<float>(Luminance709(c[0], c[1], c[2])); }

// Durand & Dorsey 2002 on log10 luminance: base = bilateral(log L), detail = log L - base; the base layer's
// [(100 - p)th, pth] percentile range is compressed to log10(contrast), its pth percentile maps to 1, and the
// colour ratios of every pixel are kept.
cv::Mat LocalTonemap(const cv::Mat& radiance, const cv::Mat& valid, const TonemapOptions& options) {
  cv::Mat log_l(radiance.size(), CV_32F, cv::Scalar(0));
  std::vector<double> logs;
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x) {
      const float l = LuminanceOf(radiance.at<cv::Vec3f>(y, x));
      if (valid.at<std::uint8_t>(y, x) && l > 0.0f) logs.push_back(log_l.at<float>(y, x) = std::log10(l));
    }
  cv::Mat out(radiance.size(), CV_8UC3, cv::Scalar::all(0));
  if (logs.empty()) return out;
  // Pixels without a measurement take the median, so the filter neither needs a mask nor drags edges to 0.
  const double median = Percentile(logs, 50.0);
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      if (!valid.at<std::uint8_t>(y, x) || !(LuminanceOf(radiance.at<cv::Vec3f>(y, x)) > 0.0f))
        log_l.at<float>(y, x) = static_cast<float>(median);
  cv::Mat base;
  const int diameter = 2 * static_cast<int>(std::ceil(2.0 * options.local_sigma_px)) + 1;
  cv::bilateralFilter(log_l, base, diameter, options.local_sigma_log10, options.local_sigma_px, cv::BORDER_REPLICATE);
  std::vector<double> bases;
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      if (valid.at<std::uint8_t>(y, x)) bases.push_back(base.at<float>(y, x));
  const double hi = Percentile(bases, options.percentile);
  const double lo = Percentile(bases, 100.0 - options.percentile);
  const double target = std::log10(options.local_contrast);
  const double gamma = hi - lo > target ? target / (hi - lo) : 1.0;  // never expands a small range
  const double offset = options.exposure_stops * std::log10(2.0);
  ParallelFor(0, static_cast<std::size_t>(radiance.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    for (int x = 0; x < radiance.cols; ++x) {
      const cv::Vec3f c = radiance.at<cv::Vec3f>(y, x);
      const float l = LuminanceOf(c);
      if (!valid.at<std::uint8_t>(y, x) || !(l > 0.0f)) continue;
      const double b = base.at<float>(y, x);
      const double log_out = gamma * (b - hi) + (log_l.at<float>(y, x) - b) + offset;
      out.at<cv::Vec3b>(y, x) = EncodeScaled({c[0], c[1], c[2]}, std::pow(10.0, log_out) / l);
    }
  });
  return out;
}

}  // namespace

constexpr EnumName<TonemapOperator> kTonemapOperatorNames[] = {
    {TonemapOperator::kExposure, "exposure"},
    {TonemapOperator::kReinhard, "reinhard"},
    {TonemapOperator::kLocal, "local"}};

const char* ToString(TonemapOperator op) { return ToName(op, kTonemapOperatorNames); }

TonemapOperator TonemapOperatorFromString(const std::string& name) {
  return FromName(name, kTonemapOperatorNames, "tonemap operator", {"", ", "});
}

bool TonemapOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(TonemapOptions, percentile, 0, 100);
  HDRSLAM_CHECK_OPTION_IN(TonemapOptions, exposure_stops, -64, 64);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(TonemapOptions, reinhard_key, 0, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GT(TonemapOptions, local_contrast, 1);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(TonemapOptions, local_sigma_px, 0, 100);
  HDRSLAM_CHECK_OPTION_FINITE_GT(TonemapOptions, local_sigma_log10, 0);
  return true;
}

GlobalTonemap::GlobalTonemap(std::vector<double>& luminance, const TonemapOptions& options) : op_(options.op) {
  options.Check();
  HDRSLAM_CHECK(op_ != TonemapOperator::kLocal, "GlobalTonemap: the local operator works on images only");
  const double gain = std::exp2(options.exposure_stops);
  if (op_ == TonemapOperator::kExposure) {
    scale_ = gain * PercentileScale(luminance, options.percentile);
    return;
  }
  // Reinhard: the log-average ("key") of the scene maps to reinhard_key; L_white is the percentile luminance.
  double sum_log = 0.0;
  std::size_t count = 0;
  for (double l : luminance)
    if (l > 0.0 && std::isfinite(l)) sum_log += std::log(l), ++count;
  if (count == 0) return;
  const double log_average = std::exp(sum_log / count);
  scale_ = gain * options.reinhard_key / log_average;
  white_ = std::max(scale_ / PercentileScale(luminance, options.percentile), 1e-6);
}

cv::Vec3b GlobalTonemap::operator()(const Eigen::Vector3f& radiance) const {
  if (op_ == TonemapOperator::kExposure) return EncodeScaled(radiance, scale_);
  const double l = scale_ * Luminance709(radiance.x(), radiance.y(), radiance.z());
  if (!(l > 0.0)) return {0, 0, 0};
  const double mapped = l * (1.0 + l / (white_ * white_)) / (1.0 + l);
  return EncodeScaled(radiance, scale_ * mapped / l);
}

std::string GlobalTonemap::Describe() const {
  if (op_ == TonemapOperator::kExposure)
    return fmt::format("exposure: sRGB of clip(radiance x {:.9g})", scale_);
  return fmt::format("reinhard: L_s = radiance x {:.9g}, L_white {:.6g}, L_d = L_s (1 + L_s / L_white^2) / (1 + L_s)",
                     scale_, white_);
}

cv::Mat TonemapImage(const cv::Mat& radiance, const cv::Mat& valid, const TonemapOptions& options) {
  options.Check();
  HDRSLAM_CHECK(radiance.type() == CV_32FC3 && valid.type() == CV_8U && radiance.size() == valid.size(),
                "TonemapImage: needs CV_32FC3 radiance and a CV_8U mask of the same size");
  if (options.op == TonemapOperator::kLocal) return LocalTonemap(radiance, valid, options);
  std::vector<double> luminance;
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      if (valid.at<std::uint8_t>(y, x)) luminance.push_back(LuminanceOf(radiance.at<cv::Vec3f>(y, x)));
  const GlobalTonemap tonemap(luminance, options);
  cv::Mat out(radiance.size(), CV_8UC3, cv::Scalar::all(0));
  ParallelFor(0, static_cast<std::size_t>(radiance.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    for (int x = 0; x < radiance.cols; ++x)
      if (valid.at<std::uint8_t>(y, x)) {
        const cv::Vec3f c = radiance.at<cv::Vec3f>(y, x);
        out.at<cv::Vec3b>(y, x) = tonemap({c[0], c[1], c[2]});
      }
  });
  return out;
}

}  // namespace hdrslam
