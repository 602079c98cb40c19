// Synthetic flat-field sets for vignetting calibration: a known off-centre, slightly anisotropic and
// channel-dependent vignetting map, a uniform surface under lighting whose gain and linear gradient change
// from frame to frame (the camera is turned), shot + read noise and 8-bit quantisation through a known
// response. Ground truth for tests, the vignetting benchmark and the README demo.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "hdrslam/radiometry/response_models.h"

namespace hdrslam {

// The true map: V_c(u) = (1 + k1_c rho^2 + k2 rho^4) (1 + non_radial * n(u)), normalised to maximum 1,
// rho = the anisotropic distance from an off-centre point over the half-diagonal, n a smooth non-radial
// pattern in [-1, 1].
struct VignettingShape {
  double k1 = -0.36;             // rho^2 coefficient (green)
  double k2 = -0.06;             // rho^4 coefficient
  double channel_spread = 0.06;  // k1 of R and B = k1 * (1 -+ spread)
  double centre_x = 0.04;        // optical centre offset, fraction of the width (+ right)
  double centre_y = -0.03;       // fraction of the height (+ down)
  double channel_centre_shift = 0.01;  // R and B centres shifted by this fraction, opposite ways
  double aspect = 1.06;          // x distances divided by this (elliptical falloff)
  double non_radial = 0.015;     // amplitude of the non-radial component (relative)
  bool Check() const;
};

// CV_32FC3 RGB map in (0, 1] with maximum 1.
cv::Mat MakeVignettingMap(int width, int height, const VignettingShape& shape);

struct FlatFieldSimulationOptions {
  int width = 160;  // pixels
  int height = 120;
  int num_frames = 24;
  VignettingShape shape;
  // Lighting: relative change across the longer image side along the gradient direction, uniform in
  // [min, max]; directions evenly spread over the circle (the camera is turned) plus Gaussian jitter.
  double min_gradient = 0.10;
  double max_gradient = 0.20;
  double direction_jitter_rad = 0.25;
  double min_gain = 0.85;  // per-frame light level, uniform
  double max_gain = 1.15;
  double light_tint = 0.03;  // per-frame, per-channel colour change of the light (relative, uniform +-)
  // Blemishes the robust fit has to reject: per frame, with this probability, a soft shadow blob.
  double shadow_probability = 0.15;
  double shadow_depth = 0.3;       // relative darkening at the blob centre
  double shadow_radius_px = 12.0;  // Gaussian sigma of the blob
  // Exposure: uniform in [min, max] ms; the brightest point of a frame at the mean exposure and gain reaches
  // `peak_level` (0..255, of the green response).
  double min_exposure_ms = 8.0;
  double max_exposure_ms = 16.0;
  double peak_level = 215.0;
  // Sensor noise: electrons at the peak and read noise (electrons, Gaussian).
  double peak_electrons = 6000.0;
  double read_noise_electrons = 5.0;
  std::uint64_t seed = 1;
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct SimulatedFlatField {
  std::vector<cv::Mat> images;       // CV_8UC3, RGB
  std::vector<double> exposures_ms;  // one per image
  std::vector<cv::Vec3d> gains;      // true light level per frame and channel
  std::vector<cv::Vec2d> gradients;  // true gradient (bx, by) per frame
  cv::Mat vignetting;                // CV_32FC3, the true map
};

SimulatedFlatField SimulateFlatField(const CameraResponseModel& response,
                                     const FlatFieldSimulationOptions& options);

// Writes flat_NN.png, the list file `flat.txt` (`path exposure_ms`), the true map `true_vignetting.exr` and
// the response `crf.txt` into `directory` (created if needed); returns the list file's path.
std::filesystem::path WriteSimulatedFlatField(const SimulatedFlatField& data, const CameraResponseModel& response,
                                              const std::filesystem::path& directory);

}  // namespace hdrslam
