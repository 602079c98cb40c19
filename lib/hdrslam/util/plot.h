// Line plots rendered with OpenCV's drawing functions into an RGB image (no plotting dependency):
// the CRF curves, and later trajectories and error histograms.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace hdrslam {

struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  cv::Scalar colour{0, 0, 0};  // RGB
  bool dashed = false;
  int thickness = 2;
};

struct PlotPanel {
  std::string title;
  std::string x_label;
  std::string y_label;
  bool log_y = false;  // log10 axis; non-positive values are skipped
  std::vector<PlotSeries> series;
};

// Panels side by side, each panel_width x panel_height pixels; returns CV_8UC3 (RGB).
cv::Mat RenderPlot(const std::vector<PlotPanel>& panels, int panel_width = 640, int panel_height = 480);

// The usual channel colours for R, G, B curves.
cv::Scalar ChannelColour(int channel);

}  // namespace hdrslam
