// Synthetic exposure stacks for CRF calibration: a static scene with a wide, continuous range of
// irradiance, seen at a list of exposure times through a known response, with shot + read noise and
// 8-bit quantisation. Ground truth for tests, the CRF benchmark and the README demo.
#pragma once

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
  // Scene irradiance per millisecond of exposure (x = t_ms * E feeds the response curve), log-uniform.
  double min_irradiance = 0.002;
  double max_irradiance = 5.0;
  double tint = 0.25;  // per-channel colour variation, decades (smooth across the image)
  // Sensor noise: electrons collected at response level 128 and read noise (electrons, Gaussian).
  double mid_grey_electrons = 2000.0;
  double read_noise_electrons = 4.0;
  std::uint64_t seed = 1;
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct SimulatedStack {
  std::vector<cv::Mat> images;       // CV_8UC3, RGB
  std::vector<double> exposures_ms;  // one per image, increasing
  cv::Mat irradiance;                // CV_32FC3, the true E per ms (ground truth)
};

SimulatedStack SimulateExposureStack(const CameraResponseModel& response, const StackSimulationOptions& options);

// Writes stack_NN.png images and a list file `stack.txt` (docs/formats.md) into `directory`; returns the
// list file's path.
std::filesystem::path WriteSimulatedStack(const SimulatedStack& stack, const std::filesystem::path& directory);

}  // namespace hdrslam
