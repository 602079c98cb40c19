#include "hdrslam/util/heatmap.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

constexpr int kMargin = 8;
constexpr int kHeader = 22;   // room for a panel's name above it
constexpr int kFooter = 20;   // room for a panel's min/max below it
constexpr int kBarWidth = 18;
constexpr int kBarLabelWidth = 64;
const cv::Scalar kText(230, 230, 230);
const cv::Scalar kBackground(32, 32, 32);

void PutText(cv::Mat& image, const std::string& text, cv::Point origin) {
  cv::putText(image, text, origin, cv::FONT_HERSHEY_SIMPLEX, 0.42, kText, 1, cv::LINE_AA);
}

// Maps values in [lo, hi] to 0..255 and colours them (BGR, as OpenCV's colour maps produce).
cv::Mat Colourise(const cv::Mat& plane, double lo, double hi, int colormap) {
  cv::Mat grey;
  const double span = hi > lo ? hi - lo : 1.0;
  plane.convertTo(grey, CV_8U, 255.0 / span, -lo * 255.0 / span);
  cv::Mat coloured;
  cv::applyColorMap(grey, coloured, colormap);
  return coloured;
}

}  // namespace

bool HeatmapOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(HeatmapOptions, colormap, 0, 21, "a cv::ColormapTypes value");
  HDRSLAM_CHECK_OPTION_GE(HeatmapOptions, max_panel_width, 16);
  if (min_value && max_value)
    HDRSLAM_CHECK(*max_value > *min_value, "HeatmapOptions.max_value = {} must be > min_value = {}", *max_value,
                  *min_value);
  return true;
}

cv::Mat RenderHeatmap(const std::vector<cv::Mat>& panels, const std::vector<std::string>& names,
                      const HeatmapOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!panels.empty(), "heat map: no panels");
  HDRSLAM_CHECK(names.size() == panels.size(), "heat map: {} names for {} panels", names.size(), panels.size());
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const cv::Mat& panel : panels) {
    HDRSLAM_CHECK(!panel.empty() && panel.type() == CV_32F, "heat map: panels must be non-empty CV_32F");
    double a = 0, b = 0;
    cv::minMaxLoc(panel, &a, &b);
    lo = std::min(lo, a);
    hi = std::max(hi, b);
  }
  lo = options.min_value.value_or(lo);
  hi = options.max_value.value_or(hi);

  const double scale = std::min(1.0, static_cast<double>(options.max_panel_width) / panels[0].cols);
  const int pw = std::max(1, static_cast<int>(std::lround(panels[0].cols * scale)));
  const int ph = std::max(1, static_cast<int>(std::lround(panels[0].rows * scale)));
  const int top = options.title.empty() ? 0 : kHeader;
  const int width = kMargin + static_cast<int>(panels.size()) * (pw + kMargin) + kBarWidth + kBarLabelWidth;
  const int height = top + kHeader + ph + kFooter + kMargin;
  cv::Mat canvas(height, width, CV_8UC3, kBackground);
  if (!options.title.empty()) PutText(canvas, options.title, {kMargin, 16});

  for (std::size_t i = 0; i < panels.size(); ++i) {
    cv::Mat resized;
    cv::resize(panels[i], resized, cv::Size(pw, ph), 0, 0, cv::INTER_AREA);
    const int x0 = kMargin + static_cast<int>(i) * (pw + kMargin);
    Colourise(resized, lo, hi, options.colormap).copyTo(canvas(cv::Rect(x0, top + kHeader, pw, ph)));
    double a = 0, b = 0;
    cv::minMaxLoc(panels[i], &a, &b);
    PutText(canvas, names[i], {x0, top + kHeader - 6});
    PutText(canvas, fmt::format("min {:.3f}  max {:.3f}", a, b), {x0, top + kHeader + ph + 15});
  }

  // Colour bar: top = hi, bottom = lo, labelled at both ends and in the middle.
  const int bx = width - kBarWidth - kBarLabelWidth;
  cv::Mat ramp(ph, 1, CV_32F);
  for (int y = 0; y < ph; ++y) ramp.at<float>(y) = static_cast<float>(hi - (hi - lo) * y / std::max(1, ph - 1));
  cv::Mat bar;
  cv::resize(Colourise(ramp, lo, hi, options.colormap), bar, cv::Size(kBarWidth, ph), 0, 0, cv::INTER_NEAREST);
  bar.copyTo(canvas(cv::Rect(bx, top + kHeader, kBarWidth, ph)));
  PutText(canvas, fmt::format("{:.3f}", hi), {bx + kBarWidth + 4, top + kHeader + 10});
  PutText(canvas, fmt::format("{:.3f}", 0.5 * (lo + hi)), {bx + kBarWidth + 4, top + kHeader + ph / 2 + 4});
  PutText(canvas, fmt::format("{:.3f}", lo), {bx + kBarWidth + 4, top + kHeader + ph});

  cv::Mat rgb;
  cv::cvtColor(canvas, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace hdrslam
