// Vignetting calibration benchmark (issue: hdrslam-calibrate-vignetting). Flat-field frames of
// calib_data/bench/vignetting_bench.yaml (moving >= 10% lighting gradient, shadows, noise, 8-bit): per-pixel
// RMS relative error per channel of hdrslam's flat-field calibration against the true map, side by side with
// the radial polynomial fitted to our map and a naive per-pixel mean without gradient terms; wall time is the
// median of N runs (images preloaded). Usage: vignetting_bench [CONFIG.yaml] [--runs N]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

struct BenchConfig {
  FlatFieldSimulationOptions simulation;
  std::string response;
  double max_rms_error = 0.01;
};

BenchConfig ReadConfig(const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::READ);
  if (!fs.isOpened()) throw Error(path + ": cannot open benchmark config");
  BenchConfig config;
  FlatFieldSimulationOptions& s = config.simulation;
  auto real = [&](const char* key) {
    if (fs[key].empty()) throw Error(fmt::format("{}: missing key '{}'", path, key));
    return static_cast<double>(fs[key]);
  };
  s.width = static_cast<int>(real("width"));
  s.height = static_cast<int>(real("height"));
  s.num_frames = static_cast<int>(real("num_frames"));
  config.response = static_cast<std::string>(fs["response"]);
  s.shape.k1 = real("k1");
  s.shape.k2 = real("k2");
  s.shape.channel_spread = real("channel_spread");
  s.shape.centre_x = real("centre_x");
  s.shape.centre_y = real("centre_y");
  s.shape.channel_centre_shift = real("channel_centre_shift");
  s.shape.aspect = real("aspect");
  s.shape.non_radial = real("non_radial");
  s.min_gradient = real("min_gradient");
  s.max_gradient = real("max_gradient");
  s.direction_jitter_rad = real("direction_jitter_rad");
  s.min_gain = real("min_gain");
  s.max_gain = real("max_gain");
  s.light_tint = real("light_tint");
  s.shadow_probability = real("shadow_probability");
  s.shadow_depth = real("shadow_depth");
  s.shadow_radius_px = real("shadow_radius_px");
  s.min_exposure_ms = real("min_exposure_ms");
  s.max_exposure_ms = real("max_exposure_ms");
  s.peak_level = real("peak_level");
  s.peak_electrons = real("peak_electrons");
  s.read_noise_electrons = real("read_noise_electrons");
  s.seed = static_cast<std::uint64_t>(real("seed"));
  config.max_rms_error = real("max_rms_error");
  return config;
}

void PrintRow(const char* name, const std::array<double, 3>& error) {
  std::printf("%-34s %8.3f%% %8.3f%% %8.3f%%\n", name, 100 * error[0], 100 * error[1], 100 * error[2]);
}

// Least-squares slope (per normalised image coordinate, longer side = 1) of the G channel's relative error.
cv::Vec2d ErrorTilt(const cv::Mat& estimate, const cv::Mat& truth) {
  const int w = truth.cols, h = truth.rows;
  const double side = std::max(w, h);
  double sx = 0, sy = 0, sxx = 0, syy = 0, mean = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) mean += estimate.at<cv::Vec3f>(y, x)[1] / truth.at<cv::Vec3f>(y, x)[1] - 1.0;
  mean /= static_cast<double>(w) * h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double e = estimate.at<cv::Vec3f>(y, x)[1] / truth.at<cv::Vec3f>(y, x)[1] - 1.0 - mean;
      const double nx = (x - 0.5 * (w - 1)) / side, ny = (y - 0.5 * (h - 1)) / side;
      sx += e * nx, sy += e * ny, sxx += nx * nx, syy += ny * ny;
    }
  return {sx / sxx, sy / syy};
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path = "calib_data/bench/vignetting_bench.yaml";
  int runs = 5;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--runs") == 0 && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else config_path = argv[i];
  }
  try {
    ConfigureLogging(-1);
    const BenchConfig config = ReadConfig(config_path);
    const CameraResponseModel model = BuiltinResponseModel(config.response);
    const InverseResponse crf = model.ToInverseResponse();
    const SimulatedFlatField data = SimulateFlatField(model, config.simulation);
    std::vector<FlatFieldFrame> frames;
    for (std::size_t k = 0; k < data.images.size(); ++k)
      frames.push_back({data.images[k], data.exposures_ms[k], "frame " + std::to_string(k)});

    std::vector<double> seconds;
    VignettingCalibrationResult result;
    for (int run = 0; run < runs; ++run) {
      Timer timer;
      result = CalibrateVignettingFlatField(frames, crf);
      seconds.push_back(timer.ElapsedSeconds());
    }
    std::sort(seconds.begin(), seconds.end());
    if (!result.ok) throw Error("calibration failed: " + result.message);

    std::vector<cv::Mat> truth_planes;
    cv::split(data.vignetting, truth_planes);
    std::array<double, 3> radial_error{};
    for (int c = 0; c < 3; ++c) {
      cv::Mat radial = result.channels[c].radial->Render(data.vignetting.cols, data.vignetting.rows);
      cv::Mat relative = (radial - truth_planes[c]) / truth_planes[c];
      radial_error[c] = std::sqrt(cv::mean(relative.mul(relative))[0]);
    }
    Timer naive_timer;
    const cv::Mat naive = NaiveFlatFieldMap(frames, crf);
    const double naive_seconds = naive_timer.ElapsedSeconds();
    const std::array<double, 3> error = RmsRelativeError(result.map, data.vignetting);

    double true_corner[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      const int w = data.vignetting.cols - 1, h = data.vignetting.rows - 1;
      true_corner[c] = 0.25 * (truth_planes[c].at<float>(0, 0) + truth_planes[c].at<float>(0, w) +
                               truth_planes[c].at<float>(h, 0) + truth_planes[c].at<float>(h, w));
    }
    std::printf("vignetting benchmark: %s, %dx%d, %d frames, gradient %.0f-%.0f%%, response %s\n", config_path.c_str(),
                config.simulation.width, config.simulation.height, config.simulation.num_frames,
                100 * config.simulation.min_gradient, 100 * config.simulation.max_gradient, config.response.c_str());
    std::printf("true corner mean R %.3f G %.3f B %.3f\n", true_corner[0], true_corner[1], true_corner[2]);
    std::printf("%-34s %9s %9s %9s\n", "per-pixel RMS relative error", "R", "G", "B");
    PrintRow("hdrslam flat-field (nonparametric)", error);
    cv::Mat smoothed;  // the low-frequency part of the error: bias, not per-pixel noise
    cv::GaussianBlur(result.map, smoothed, cv::Size(), 8.0, 8.0, cv::BORDER_REPLICATE);
    PrintRow("  of which low-frequency (8 px)", RmsRelativeError(smoothed, data.vignetting));
    PrintRow("radial polynomial (fit to ours)", radial_error);
    // The gauge: a linear tilt of V is indistinguishable from the mean of the per-frame gradients, which the
    // fit pins to zero; the true frames' mean gradient is what is left as tilt in the error.
    cv::Vec2d true_mean_gradient(0, 0);
    for (const cv::Vec2d& g : data.gradients) true_mean_gradient += g / static_cast<double>(data.gradients.size());
    const cv::Vec2d tilt = ErrorTilt(result.map, data.vignetting);
    PrintRow("naive mean, no gradient terms", RmsRelativeError(naive, data.vignetting));
    std::printf("gauge: true mean frame gradient (%.4f, %.4f), tilt of the G error (%.4f, %.4f)\n",
                true_mean_gradient[0], true_mean_gradient[1], tilt[0], tilt[1]);
    std::printf("gradient RMS fitted %.3f, isotropy %.2f; %d cells\n", result.channels[1].gradient_rms,
                result.channels[1].gradient_isotropy, result.num_cells_or_points);
    std::printf("time: hdrslam median %.3f s of %d runs (min %.3f, max %.3f; Ceres %.3f s), naive %.3f s\n",
                seconds[seconds.size() / 2], runs, seconds.front(), seconds.back(), result.solve_seconds,
                naive_seconds);
    const bool pass = *std::max_element(error.begin(), error.end()) <= config.max_rms_error;
    std::printf("%s: max channel error %.3f%% (bar %.1f%%)\n", pass ? "PASS" : "FAIL",
                100 * *std::max_element(error.begin(), error.end()), 100 * config.max_rms_error);
    return pass ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vignetting_bench: %s\n", e.what());
    return 1;
  }
}
