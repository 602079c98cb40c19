#include "hdrslam/radiometry/exposure_stack.h"

#include <algorithm>
#include <cstdlib>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <spdlog/spdlog.h>

#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

bool StackAlignmentOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(StackAlignmentOptions, max_bits, 1, 10);
  HDRSLAM_CHECK_OPTION_IN(StackAlignmentOptions, exclude_range, 0, 64);
  return true;
}

std::string StackAlignment::BriefReport() const {
  std::string text;
  for (std::size_t k = 0; k < shifts.size(); ++k)
    text += fmt::format("{}({},{})", k == 0 ? "" : " ", shifts[k].x, shifts[k].y);
  return fmt::format("aligned to image {} (AlignMTB), shifts dx,dy px: {}; common area {}x{} at ({}, {})", reference,
                     text, common.width, common.height, common.x, common.y);
}

nlohmann::json StackAlignment::ToJson() const {
  nlohmann::json json = {{"reference", reference}, {"max_shift_px", max_shift_px},
                         {"common", {common.x, common.y, common.width, common.height}},
                         {"shifts", nlohmann::json::array()}};
  for (const cv::Point& s : shifts) json["shifts"].push_back({s.x, s.y});
  return json;
}

StackAlignment AlignExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const StackAlignmentOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!images.empty() && images.size() == exposures_ms.size(),
                "AlignExposureStack: need one exposure per image (got {} images and {} exposures)", images.size(),
                exposures_ms.size());
  std::vector<int> order(images.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return exposures_ms[a] < exposures_ms[b]; });
  StackAlignment alignment;
  alignment.reference = order[order.size() / 2];
  const cv::Ptr<cv::AlignMTB> mtb = cv::createAlignMTB(options.max_bits, options.exclude_range, true);
  std::vector<cv::Mat> grey(images.size());
  for (std::size_t k = 0; k < images.size(); ++k) cv::cvtColor(images[k], grey[k], cv::COLOR_RGB2GRAY);
  const cv::Size size = images.front().size();
  int x0 = 0, y0 = 0, x1 = size.width, y1 = size.height;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const cv::Point shift = static_cast<int>(k) == alignment.reference
                                ? cv::Point(0, 0)
                                : mtb->calculateShift(grey[alignment.reference], grey[k]);
    alignment.shifts.push_back(shift);
    alignment.max_shift_px = std::max({alignment.max_shift_px, std::abs(shift.x), std::abs(shift.y)});
    x0 = std::max(x0, shift.x), y0 = std::max(y0, shift.y);
    x1 = std::min(x1, size.width + shift.x), y1 = std::min(y1, size.height + shift.y);
  }
  HDRSLAM_CHECK(x1 - x0 >= 16 && y1 - y0 >= 16,
                "the alignment shifts the images apart (up to {} px): their common area is {}x{} pixels",
                alignment.max_shift_px, std::max(0, x1 - x0), std::max(0, y1 - y0));
  alignment.common = cv::Rect(x0, y0, x1 - x0, y1 - y0);
  return alignment;
}

std::vector<cv::Mat> CropToCommon(const std::vector<cv::Mat>& images, const StackAlignment& alignment) {
  std::vector<cv::Mat> crops;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const cv::Rect source = alignment.common - alignment.shifts[k];  // the reference's (x, y) is image k's (x - s)
    crops.push_back(images[k](source).clone());
  }
  return crops;
}

std::vector<cv::Mat> ShiftOntoReference(const std::vector<cv::Mat>& images, const StackAlignment& alignment,
                                        std::vector<cv::Mat>* covered) {
  std::vector<cv::Mat> moved;
  if (covered) covered->clear();
  for (std::size_t k = 0; k < images.size(); ++k) {
    const cv::Size size = images[k].size();
    const cv::Point s = alignment.shifts[k];
    const cv::Rect target = cv::Rect(std::max(s.x, 0), std::max(s.y, 0), size.width - std::abs(s.x),
                                     size.height - std::abs(s.y));
    cv::Mat out = cv::Mat::zeros(size, images[k].type());
    images[k](target - s).copyTo(out(target));
    moved.push_back(out);
    if (covered) {
      cv::Mat mask = cv::Mat::zeros(size, CV_8UC1);
      mask(target).setTo(255);
      covered->push_back(mask);
    }
  }
  return moved;
}

cv::Mat PlaceInReference(const cv::Mat& part, const StackAlignment& alignment, cv::Size size) {
  cv::Mat full = cv::Mat::zeros(size, part.type());
  part.copyTo(full(alignment.common));
  return full;
}

cv::Mat ConstantStackPixels(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                            int tolerance) {
  return crf_internal::ConstantPixels(images, exposures_ms, tolerance);
}

LoadedStack LoadStack(const ExposureStack& stack) {
  LoadedStack loaded;
  loaded.stack = stack;
  loaded.images = LoadStackImages(stack);
  for (const StackImage& image : stack.images) loaded.exposures_ms.push_back(image.exposure_ms);
  return loaded;
}

}  // namespace hdrslam
