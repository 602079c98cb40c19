#include "hdrslam/sim/flat_field.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {
namespace fs = std::filesystem;

bool VignettingShape::Check() const {
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(VignettingShape, k1, -1, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(VignettingShape, k2, -1, 0);
  HDRSLAM_CHECK(k1 * 1.21 * (1 + channel_spread) + k2 * 1.47 > -0.9,
                "VignettingShape.k1 = {} with k2 = {} is too strong a falloff (the map would reach 0 in the corners)",
                k1, k2);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(VignettingShape, channel_spread, 0, 0.5);
  HDRSLAM_CHECK_OPTION_IN_OPEN(VignettingShape, centre_x, -0.25, 0.25);
  HDRSLAM_CHECK_OPTION_IN_OPEN(VignettingShape, centre_y, -0.25, 0.25);
  HDRSLAM_CHECK_OPTION_IN_OPEN(VignettingShape, aspect, 0.5, 2);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(VignettingShape, non_radial, 0, 0.2);
  return true;
}

cv::Mat MakeVignettingMap(int width, int height, const VignettingShape& shape) {
  shape.Check();
  HDRSLAM_CHECK(width > 1 && height > 1, "vignetting map size {}x{} must be at least 2x2", width, height);
  const double half_diagonal = 0.5 * std::hypot(width, height);
  cv::Mat map(height, width, CV_32FC3);
  const double sign[3] = {-1.0, 0.0, 1.0};
  for (int y = 0; y < height; ++y) {
    auto* row = map.ptr<cv::Vec3f>(y);
    for (int x = 0; x < width; ++x) {
      const double u = (x + 0.5) / width, v = (y + 0.5) / height;  // [0, 1]
      // Smooth non-radial pattern (lens decentring, sensor tilt): a low-frequency product of cosines.
      const double pattern = std::cos(std::numbers::pi * (1.3 * u + 0.2)) * std::cos(std::numbers::pi * (0.8 * v - 0.1));
      for (int c = 0; c < 3; ++c) {
        const double cx = width * (0.5 + shape.centre_x + sign[c] * shape.channel_centre_shift);
        const double cy = height * (0.5 + shape.centre_y - sign[c] * shape.channel_centre_shift);
        const double dx = (x + 0.5 - cx) / (shape.aspect * half_diagonal), dy = (y + 0.5 - cy) / half_diagonal;
        const double rho2 = dx * dx + dy * dy;
        const double k1 = shape.k1 * (1.0 + sign[c] * shape.channel_spread);
        row[x][c] = static_cast<float>((1.0 + k1 * rho2 + shape.k2 * rho2 * rho2) *
                                       (1.0 + shape.non_radial * (c == 1 ? pattern : 0.8 * pattern)));
      }
    }
  }
  return VignettingMap::NormalizeToUnitMax(map);
}

bool FlatFieldSimulationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, width, 16);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, height, 16);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, num_frames, 1);
  shape.Check();
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, min_gradient, 0);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(FlatFieldSimulationOptions, max_gradient, min_gradient, 1);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldSimulationOptions, min_gain, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, max_gain, min_gain);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(FlatFieldSimulationOptions, light_tint, 0, 0.5);
  HDRSLAM_CHECK_OPTION_IN(FlatFieldSimulationOptions, shadow_probability, 0, 1);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(FlatFieldSimulationOptions, shadow_depth, 0, 1);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldSimulationOptions, shadow_radius_px, 0);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldSimulationOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, max_exposure_ms, min_exposure_ms);
  HDRSLAM_CHECK_OPTION_IN_OPEN(FlatFieldSimulationOptions, peak_level, 1, 255);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldSimulationOptions, peak_electrons, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldSimulationOptions, read_noise_electrons, 0);
  return true;
}

SimulatedFlatField SimulateFlatField(const CameraResponseModel& response, const FlatFieldSimulationOptions& options) {
  options.Check();
  SimulatedFlatField data;
  data.vignetting = MakeVignettingMap(options.width, options.height, options.shape);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);

  // Exposure x fed to the response at the brightest point of an average frame.
  const double peak_x = response.channels[1].Inverse(options.peak_level / 255.0);
  const double mean_exposure_ms = 0.5 * (options.min_exposure_ms + options.max_exposure_ms);
  const double mean_gain = 0.5 * (options.min_gain + options.max_gain);
  const double side = std::max(options.width, options.height);
  const double phase = 2.0 * std::numbers::pi * uniform(rng);

  Progress progress("simulating flat-field frames", options.num_frames);
  for (int k = 0; k < options.num_frames; ++k, progress.Step()) {
    const double exposure_ms = options.min_exposure_ms + (options.max_exposure_ms - options.min_exposure_ms) * uniform(rng);
    const double level = options.min_gain + (options.max_gain - options.min_gain) * uniform(rng);
    cv::Vec3d gain;
    for (int c = 0; c < 3; ++c) gain[c] = level * (1.0 + options.light_tint * (2.0 * uniform(rng) - 1.0));
    const double magnitude = options.min_gradient + (options.max_gradient - options.min_gradient) * uniform(rng);
    const double angle = phase + 2.0 * std::numbers::pi * k / options.num_frames +
                         options.direction_jitter_rad * normal(rng);
    const cv::Vec2d gradient(magnitude * std::cos(angle), magnitude * std::sin(angle));
    const bool shadow = uniform(rng) < options.shadow_probability;
    const double shadow_x = options.width * uniform(rng), shadow_y = options.height * uniform(rng);

    cv::Mat image(options.height, options.width, CV_8UC3);
    for (int y = 0; y < options.height; ++y) {
      auto* row = image.ptr<cv::Vec3b>(y);
      const auto* v_row = data.vignetting.ptr<cv::Vec3f>(y);
      for (int x = 0; x < options.width; ++x) {
        const double nx = (x - 0.5 * (options.width - 1)) / side, ny = (y - 0.5 * (options.height - 1)) / side;
        double light = 1.0 + gradient[0] * nx + gradient[1] * ny;
        if (shadow) {
          const double d2 = (x - shadow_x) * (x - shadow_x) + (y - shadow_y) * (y - shadow_y);
          light *= 1.0 - options.shadow_depth * std::exp(-0.5 * d2 / (options.shadow_radius_px * options.shadow_radius_px));
        }
        for (int c = 0; c < 3; ++c) {
          // Eq. (1): I = f(t V L); the noise lives in the electron domain before the response.
          const double relative = exposure_ms / mean_exposure_ms * gain[c] / mean_gain * light * v_row[x][c];
          const double electrons = relative * options.peak_electrons;
          const double noisy = electrons + normal(rng) * std::sqrt(electrons + options.read_noise_electrons *
                                                                                   options.read_noise_electrons);
          const double y_value = response.channels[c].Forward(std::max(0.0, noisy) / options.peak_electrons * peak_x);
          row[x][c] = static_cast<std::uint8_t>(std::clamp(std::lround(255.0 * y_value), 0L, 255L));
        }
      }
    }
    data.images.push_back(image);
    data.exposures_ms.push_back(exposure_ms);
    data.gains.push_back(gain);
    data.gradients.push_back(gradient);
  }
  return data;
}

fs::path WriteSimulatedFlatField(const SimulatedFlatField& data, const CameraResponseModel& response,
                                 const fs::path& directory) {
  fs::create_directories(directory);
  std::vector<StackImage> list;
  for (std::size_t k = 0; k < data.images.size(); ++k) {
    const fs::path path = directory / fmt::format("flat_{:02d}.png", k);
    WriteImage(path, data.images[k]);
    list.push_back({path, data.exposures_ms[k], 0});
  }
  WriteVignetting(directory / "true_vignetting.exr", VignettingMap(data.vignetting));
  WriteInverseResponse(directory / "crf.txt", response.ToInverseResponse(),
                       {"synthetic response of the flat-field simulator (hdrslam::SimulateFlatField)"});
  const fs::path list_file = directory / "flat.txt";
  WriteExposureList(list_file, list);
  return list_file;
}

}  // namespace hdrslam
