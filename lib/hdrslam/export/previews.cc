#include "hdrslam/export/previews.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

constexpr auto kValid = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
constexpr auto kUnder = static_cast<std::uint8_t>(SurfelPlyColourState::kUnderexposed);
constexpr auto kOver = static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed);
constexpr double kLowestValid = 51.0;  // viridis position (of 255) of the least confident valid colour

void CheckView(const ModelView& view) {
  HDRSLAM_CHECK(!view.state.empty() && view.state.type() == CV_8U && view.radiance.size() == view.state.size() &&
                    view.normal.size() == view.state.size() && view.confidence.size() == view.state.size(),
                "preview: the rendered view's maps are missing or differ in size");
}

}  // namespace

cv::Mat TonemappedPreview(const ModelView& view, const TonemapOptions& options) {
  CheckView(view);
  cv::Mat valid = view.state == kValid;
  cv::Mat out = TonemapImage(view.radiance, valid, options);
  out.setTo(cv::Scalar(255, 255, 255), view.state == kOver);
  return out;
}

cv::Mat SaturationPreview(const ModelView& view) {
  CheckView(view);
  const Eigen::Vector3f axis = view.world_from_camera.rotation().col(2).cast<float>();
  cv::Mat out(view.state.size(), CV_8UC3, cv::Scalar::all(0));
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const std::uint8_t state = view.state.at<std::uint8_t>(y, x);
      cv::Vec3b& pixel = out.at<cv::Vec3b>(y, x);
      if (state == kOver) {
        pixel = kPreviewOverexposed;
      } else if (state == kUnder) {
        pixel = kPreviewUnderexposed;
      } else if (state == kValid) {
        const cv::Vec3f n = view.normal.at<cv::Vec3f>(y, x);
        const float facing = std::abs(axis.dot(Eigen::Vector3f(n[0], n[1], n[2])));
        const auto grey = static_cast<std::uint8_t>(std::lround(60.0f + 100.0f * std::clamp(facing, 0.0f, 1.0f)));
        pixel = cv::Vec3b(grey, grey, grey);
      }
    }
  return out;
}

cv::Mat ConfidencePreview(const ModelView& view, double min_confidence, double max_confidence) {
  CheckView(view);
  HDRSLAM_CHECK(min_confidence > 0.0 && max_confidence >= min_confidence,
                "ConfidencePreview: need 0 < min_confidence <= max_confidence, got {} and {}", min_confidence,
                max_confidence);
  const double lo = std::log10(min_confidence), range = std::log10(max_confidence) - lo;
  cv::Mat grey(view.state.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x)
      if (view.state.at<std::uint8_t>(y, x) == kValid) {
        // One confidence for the whole model (range 0): all at the top, confident.
        const double t =
            range > 1e-9 ? (std::log10(std::max<double>(view.confidence.at<float>(y, x), 1e-30)) - lo) / range : 1.0;
        // The colour map's darkest fifth is left to the invalid colour: the least confident valid colour is a
        // blue violet that cannot be mistaken for kPreviewInvalid.
        grey.at<std::uint8_t>(y, x) =
            static_cast<std::uint8_t>(std::lround(kLowestValid + (255.0 - kLowestValid) * std::clamp(t, 0.0, 1.0)));
      }
  cv::Mat bgr, out;
  cv::applyColorMap(grey, bgr, cv::COLORMAP_VIRIDIS);
  cv::cvtColor(bgr, out, cv::COLOR_BGR2RGB);
  out.setTo(cv::Scalar(kPreviewInvalid[0], kPreviewInvalid[1], kPreviewInvalid[2]),
            (view.state == kUnder) | (view.state == kOver));
  out.setTo(cv::Scalar::all(0), view.state == kEmptyPixel);
  return out;
}

cv::Mat SideBySide(const cv::Mat& left, const std::string& left_title, const cv::Mat& right,
                   const std::string& right_title) {
  HDRSLAM_CHECK(left.type() == CV_8UC3 && right.type() == CV_8UC3 && left.size() == right.size(),
                "SideBySide: needs two CV_8UC3 images of the same size");
  const int bar = 24;
  cv::Mat out(left.rows + bar, 2 * left.cols, CV_8UC3, cv::Scalar::all(255));
  left.copyTo(out(cv::Rect(0, bar, left.cols, left.rows)));
  right.copyTo(out(cv::Rect(left.cols, bar, right.cols, right.rows)));
  for (int i = 0; i < 2; ++i)
    cv::putText(out, i == 0 ? left_title : right_title, cv::Point(i * left.cols + 6, bar - 7),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar::all(0), 1, cv::LINE_AA);
  return out;
}

}  // namespace hdrslam
