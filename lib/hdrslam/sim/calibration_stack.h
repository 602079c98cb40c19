// Synthetic exposure stacks for CRF calibration: a static scene with a wide, continuous range of
// irradiance, seen at a list of exposure times through a known response, with shot + read noise and
// 8-bit quantisation. Ground truth for tests, the CRF benchmark and the README demo.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "hdrslam/radiometry/response_models.h"

namespace hdrslam {

struct StackSimulationOptions {
  int width = 640;   // pixels
  int height = 480;  // pixels
  int num_exposures = 24;
  double min_exposure_ms = 0.25;  // shortest exposure; the others follow geometrically
  double max_exposure_ms = 320.0;
  // Explicit exposure times (ms, > 0, increasing) instead of the geometric series: a photographer's bracket or
  // a camera's shutter steps, which rarely form one. Non-empty: num_exposures and the range above are ignored.
  std::vector<double> exposures_ms;
  // Scene irradiance per millisecond of exposure (x = t_ms * E feeds the response curve), log-uniform.
  double min_irradiance = 0.002;
  double max_irradiance = 5.0;
  double tint = 0.25;  // per-channel colour variation, decades (smooth across the image)
  // Sensor noise: electrons collected at response level 128 and read noise (electrons, Gaussian).
  double mid_grey_electrons = 2000.0;
  double read_noise_electrons = 4.0;
  // Disturbances of a real stack (issue 21), each drawn from its own seeded generator so that the undisturbed
  // pixels are exactly those of the same stack without them.
  // Constant fill, as at the borders of a registered scanned film stack: strips of fill_border_px pixels along all
  // four edges set to fill_rgb in every image, each image's strips wider by a seeded 0..fill_jitter_px (the
  // borders shift with the registration, so a band along the inner edge is fill in some images only). 0 = none.
  int fill_border_px = 0;
  int fill_jitter_px = 0;
  std::array<int, 3> fill_rgb = {0, 0, 255};  // levels, RGB
  // Outlier observations: in each image this fraction of the pixels, drawn at random, get uniform random levels.
  double outlier_fraction = 0.0;
  // A moving object: a square covering this fraction of the image at a seeded random position in each image,
  // which scales the irradiance of what it covers by moving_patch_gain (a passing shadow for gains < 1).
  double moving_patch_fraction = 0.0;
  double moving_patch_gain = 0.25;
  std::uint64_t seed = 1;
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct SimulatedStack {
  std::vector<cv::Mat> images;       // CV_8UC3, RGB
  std::vector<double> exposures_ms;  // one per image, increasing
  cv::Mat irradiance;                // CV_32FC3, the true E per ms (ground truth)
  // CV_8UC1, 255 where some image's pixel is disturbed by the fill, an outlier or the moving patch; the others
  // are static and follow the model.
  cv::Mat disturbed;
  // CV_8UC1, 255 where the moving patch changed an observable observation: some image where the patch covers the
  // pixel, no channel is above 253 and one channel (at >= 2) differs by more than 4 levels from the unmoved scene.
  cv::Mat moved;
};

SimulatedStack SimulateExposureStack(const CameraResponseModel& response, const StackSimulationOptions& options);

// Writes stack_NN.png images and a list file `stack.txt` (docs/formats.md) into `directory`; returns the
// list file's path.
std::filesystem::path WriteSimulatedStack(const SimulatedStack& stack, const std::filesystem::path& directory);

}  // namespace hdrslam
