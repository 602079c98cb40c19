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

// A histogram as a step line: `bins` equal bins over [0, max_value] (values beyond go into the last bin;
// max_value <= 0: the largest value), y the fraction of the values per bin. NaNs are skipped.
PlotSeries HistogramSeries(const std::vector<double>& values, int bins, double max_value, const std::string& label,
                           cv::Scalar colour = {0, 0, 0});

// The usual channel colours for R, G, B curves.
cv::Scalar ChannelColour(int channel);

}  // namespace hdrslam
