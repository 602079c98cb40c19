#include "hdrslam/util/plot.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>

namespace hdrslam {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kInk(40, 40, 40);
const cv::Scalar kGrid(225, 225, 225);

// Rounded tick step for a range: 1, 2 or 5 times a power of ten, about `count` ticks.
double TickStep(double range, int count) {
  const double raw = range / std::max(1, count);
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power >= raw) return m * power;
  return 10.0 * power;
}

std::string TickLabel(double value, bool log_axis) {
  if (log_axis) return fmt::format("1e{:.0f}", value);
  if (value != 0.0 && (std::abs(value) < 1e-2 || std::abs(value) >= 1e4)) return fmt::format("{:.0e}", value);
  return fmt::format("{:g}", value);
}

void DrawPanel(cv::Mat& canvas, const PlotPanel& panel) {
  const int left = 70, right = 20, top = 40, bottom = 55;
  const cv::Rect area(left, top, canvas.cols - left - right, canvas.rows - top - bottom);

  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min, y_min = x_min, y_max = -x_min;
  auto value_y = [&](double y) { return panel.log_y ? std::log10(y) : y; };
  for (const auto& s : panel.series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (panel.log_y && !(s.y[i] > 0)) continue;
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x_min = std::min(x_min, s.x[i]);
      x_max = std::max(x_max, s.x[i]);
      y_min = std::min(y_min, value_y(s.y[i]));
      y_max = std::max(y_max, value_y(s.y[i]));
    }
  }
  if (!std::isfinite(x_min)) x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  if (x_max <= x_min) x_max = x_min + 1;
  if (y_max <= y_min) y_max = y_min + 1;
  if (panel.log_y) y_min = std::floor(y_min), y_max = std::ceil(y_max);
  const double pad = panel.log_y ? 0.0 : 0.03 * (y_max - y_min);
  y_min -= pad;
  y_max += pad;

  auto to_pixel = [&](double x, double y) {
    return cv::Point2d(area.x + (x - x_min) / (x_max - x_min) * area.width,
                       area.y + area.height - (y - y_min) / (y_max - y_min) * area.height);
  };

  // Grid and tick labels.
  // Ticks by integer index: x += step would stall when the range is below the values' resolution.
  constexpr int kMaxTicks = 50;
  const double x_step = TickStep(x_max - x_min, 8);
  const double x_first = std::ceil(x_min / x_step);
  for (int i = 0; i < kMaxTicks && (x_first + i) * x_step <= x_max + 1e-9 * std::abs(x_max); ++i) {
    const double x = (x_first + i) * x_step;
    const cv::Point2d p = to_pixel(x, y_min);
    cv::line(canvas, {int(p.x), area.y}, {int(p.x), area.y + area.height}, kGrid, 1);
    cv::putText(canvas, TickLabel(x, false), {int(p.x) - 12, area.y + area.height + 18}, kFont, 0.42, kInk, 1,
                cv::LINE_AA);
  }
  const double y_step = panel.log_y ? std::max(1.0, std::round(TickStep(y_max - y_min, 6))) : TickStep(y_max - y_min, 6);
  const double y_first = std::ceil(y_min / y_step);
  for (int i = 0; i < kMaxTicks && (y_first + i) * y_step <= y_max + 1e-9 * std::abs(y_max); ++i) {
    const double y = (y_first + i) * y_step;
    const cv::Point2d p = to_pixel(x_min, y);
    cv::line(canvas, {area.x, int(p.y)}, {area.x + area.width, int(p.y)}, kGrid, 1);
    cv::putText(canvas, TickLabel(std::abs(y) < 1e-12 ? 0.0 : y, panel.log_y), {4, int(p.y) + 4}, kFont, 0.42, kInk,
                1, cv::LINE_AA);
  }
  cv::rectangle(canvas, area, kInk, 1);

  // Curves.
  for (const auto& s : panel.series) {
    std::vector<cv::Point> points;
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if ((panel.log_y && !(s.y[i] > 0)) || !std::isfinite(s.y[i])) continue;
      const cv::Point2d p = to_pixel(s.x[i], value_y(s.y[i]));
      points.emplace_back(int(std::lround(p.x)), int(std::lround(p.y)));
    }
    if (s.dashed) {
      for (std::size_t i = 1; i < points.size(); ++i)
        if ((i / 3) % 2 == 0) cv::line(canvas, points[i - 1], points[i], s.colour, s.thickness, cv::LINE_AA);
    } else if (points.size() >= 2) {
      cv::polylines(canvas, points, false, s.colour, s.thickness, cv::LINE_AA);
    }
  }

  // Title, axis labels, legend.
  int baseline = 0;
  const cv::Size title_size = cv::getTextSize(panel.title, kFont, 0.6, 1, &baseline);
  cv::putText(canvas, panel.title, {area.x + (area.width - title_size.width) / 2, 18}, kFont, 0.6, kInk, 1,
              cv::LINE_AA);
  cv::putText(canvas, panel.x_label, {area.x + area.width / 2 - 40, canvas.rows - 12}, kFont, 0.5, kInk, 1,
              cv::LINE_AA);
  cv::putText(canvas, panel.y_label, {4, top - 8}, kFont, 0.45, kInk, 1, cv::LINE_AA);
  int legend_y = area.y + 18;
  for (const auto& s : panel.series) {
    if (s.label.empty()) continue;
    const cv::Point start(area.x + 12, legend_y - 4);
    cv::line(canvas, start, start + cv::Point(24, 0), s.colour, s.thickness, cv::LINE_AA);
    cv::putText(canvas, s.label, start + cv::Point(32, 5), kFont, 0.45, kInk, 1, cv::LINE_AA);
    legend_y += 18;
  }
}

}  // namespace

cv::Scalar ChannelColour(int channel) {
  static const cv::Scalar kColours[] = {{215, 40, 40}, {30, 150, 50}, {40, 70, 220}};
  return kColours[std::clamp(channel, 0, 2)];
}

cv::Mat RenderPlot(const std::vector<PlotPanel>& panels, int panel_width, int panel_height) {
  const int n = std::max<int>(1, static_cast<int>(panels.size()));
  cv::Mat canvas(panel_height, panel_width * n, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int i = 0; i < static_cast<int>(panels.size()); ++i) {
    cv::Mat roi = canvas(cv::Rect(i * panel_width, 0, panel_width, panel_height));
    DrawPanel(roi, panels[i]);
  }
  return canvas;
}

PlotSeries HistogramSeries(const std::vector<double>& values, int bins, double max_value, const std::string& label,
                           cv::Scalar colour) {
  bins = std::max(1, bins);
  std::size_t count = 0;
  if (max_value <= 0.0)
    for (double v : values)
      if (std::isfinite(v)) max_value = std::max(max_value, v);
  if (!(max_value > 0.0)) max_value = 1.0;
  std::vector<double> fraction(bins, 0.0);
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    const int bin = std::clamp(static_cast<int>(v / max_value * bins), 0, bins - 1);
    fraction[bin] += 1.0;
    ++count;
  }
  PlotSeries series;
  series.label = label;
  series.colour = colour;
  const double width = max_value / bins;
  for (int b = 0; b < bins; ++b) {  // the bin's top edge, left to right
    const double f = count ? fraction[b] / count : 0.0;
    series.x.insert(series.x.end(), {b * width, (b + 1) * width});
    series.y.insert(series.y.end(), {f, f});
  }
  return series;
}

}  // namespace hdrslam
