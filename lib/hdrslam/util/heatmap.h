// Heat-map images of scalar fields (vignetting maps, error maps) for reports: a colour map, a colour bar
// and min/max labels, so a PNG can be read without the tool that wrote it.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace hdrslam {

struct HeatmapOptions {
  int colormap = 2;                   // cv::ColormapTypes value (2 = COLORMAP_JET, 20 = TURBO)
  std::optional<double> min_value;    // colour range; default: the minimum over all panels
  std::optional<double> max_value;    // default: the maximum over all panels
  int max_panel_width = 480;          // panels larger than this are downscaled (pixels)
  std::string title;                  // drawn above the panels
  bool Check() const;
};

// Renders CV_32F `panels` side by side (same colour scale), each with its name and min/max, plus a colour
// bar with the range. Returns CV_8UC3 in RGB order.
cv::Mat RenderHeatmap(const std::vector<cv::Mat>& panels, const std::vector<std::string>& names,
                      const HeatmapOptions& options = {});

}  // namespace hdrslam
