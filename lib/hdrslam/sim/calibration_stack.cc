#include "hdrslam/sim/calibration_stack.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {
namespace {

// A smooth random field with a uniform histogram in [0, 1]: low-resolution noise upsampled (bicubic),
// plus a finer octave, then rank-equalised so every irradiance in the range is equally common.
cv::Mat UniformSmoothField(int width, int height, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  cv::Mat field = cv::Mat::zeros(height, width, CV_32F);
  for (const auto& [cells, amplitude] : {std::pair{6, 1.0f}, std::pair{23, 0.35f}}) {
    cv::Mat coarse(cells * height / width + 2, cells + 2, CV_32F);
    for (int y = 0; y < coarse.rows; ++y)
      for (int x = 0; x < coarse.cols; ++x) coarse.at<float>(y, x) = uniform(rng) * amplitude;
    cv::Mat fine;
    cv::resize(coarse, fine, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
    field += fine;
  }
  // Rank equalisation.
  std::vector<std::pair<float, int>> order(static_cast<std::size_t>(width) * height);
  const float* data = field.ptr<float>();
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = {data[i], static_cast<int>(i)};
  std::sort(order.begin(), order.end());
  cv::Mat equalised(height, width, CV_32F);
  float* out = equalised.ptr<float>();
  for (std::size_t rank = 0; rank < order.size(); ++rank)
    out[order[rank].second] = (static_cast<float>(rank) + 0.5f) / static_cast<float>(order.size());
  return equalised;
}

// The fill strips and the outlier observations, drawn after the images so that they do not change the rest.
void AddFillAndOutliers(SimulatedStack& stack, const StackSimulationOptions& options) {
  std::mt19937_64 rng(options.seed * 104729u + 3u);
  const int w = options.width, h = options.height;
  const cv::Vec3b fill(static_cast<std::uint8_t>(options.fill_rgb[0]), static_cast<std::uint8_t>(options.fill_rgb[1]),
                       static_cast<std::uint8_t>(options.fill_rgb[2]));
  std::uniform_int_distribution<int> jitter(0, options.fill_jitter_px);
  std::uniform_int_distribution<int> pixel(0, w * h - 1), level(0, 255);
  for (cv::Mat& image : stack.images) {
    if (options.fill_border_px > 0) {
      const int border = options.fill_border_px + jitter(rng);
      cv::Mat strips = cv::Mat::ones(h, w, CV_8UC1) * 255;
      strips(cv::Rect(border, border, w - 2 * border, h - 2 * border)).setTo(0);
      image.setTo(fill, strips);
      stack.disturbed |= strips;
    }
    const int outliers = static_cast<int>(std::lround(options.outlier_fraction * w * h));
    for (int i = 0; i < outliers; ++i) {
      const int p = pixel(rng);
      for (int c = 0; c < 3; ++c) image.ptr<cv::Vec3b>()[p][c] = static_cast<std::uint8_t>(level(rng));
      stack.disturbed.ptr<std::uint8_t>()[p] = 255;
    }
  }
}

}  // namespace

bool StackSimulationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, width, 8);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, height, 8);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, num_exposures, 1);
  HDRSLAM_CHECK_OPTION_GT(StackSimulationOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, max_exposure_ms, min_exposure_ms);
  for (std::size_t k = 0; k < exposures_ms.size(); ++k)
    HDRSLAM_CHECK(std::isfinite(exposures_ms[k]) && exposures_ms[k] > 0 &&
                      (k == 0 || exposures_ms[k] > exposures_ms[k - 1]),
                  "StackSimulationOptions.exposures_ms[{}] = {} must be finite, > 0 and greater than the one before",
                  k, exposures_ms[k]);
  HDRSLAM_CHECK_OPTION_GT(StackSimulationOptions, min_irradiance, 0);
  HDRSLAM_CHECK_OPTION_GT(StackSimulationOptions, max_irradiance, min_irradiance);
  HDRSLAM_CHECK_OPTION_GT(StackSimulationOptions, mid_grey_electrons, 0);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, read_noise_electrons, 0);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, fill_border_px, 0);
  HDRSLAM_CHECK_OPTION_GE(StackSimulationOptions, fill_jitter_px, 0);
  HDRSLAM_CHECK(2 * (fill_border_px + fill_jitter_px) < std::min(width, height),
                "StackSimulationOptions.fill_border_px = {} with fill_jitter_px = {} must leave an interior",
                fill_border_px, fill_jitter_px);
  for (const int level : fill_rgb)
    HDRSLAM_CHECK(level >= 0 && level <= 255, "StackSimulationOptions.fill_rgb: {} must lie in [0, 255]", level);
  HDRSLAM_CHECK_OPTION_IN(StackSimulationOptions, outlier_fraction, 0, 1);
  HDRSLAM_CHECK_OPTION_IN(StackSimulationOptions, moving_patch_fraction, 0, 0.5);
  HDRSLAM_CHECK_OPTION_FINITE_GT(StackSimulationOptions, moving_patch_gain, 0);
  return true;
}

SimulatedStack SimulateExposureStack(const CameraResponseModel& response, const StackSimulationOptions& options) {
  options.Check();
  std::mt19937_64 rng(options.seed);
  const int w = options.width, h = options.height;
  const cv::Mat base = UniformSmoothField(w, h, rng);
  std::array<cv::Mat, 3> tints;
  for (auto& tint : tints) tint = UniformSmoothField(w, h, rng);

  SimulatedStack stack;
  stack.irradiance.create(h, w, CV_32FC3);
  const double log_min = std::log10(options.min_irradiance), log_max = std::log10(options.max_irradiance);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double level = log_min + (log_max - log_min) * base.at<float>(y, x);
      for (int c = 0; c < 3; ++c) {
        const double tinted = level + options.tint * (tints[c].at<float>(y, x) - 0.5);
        stack.irradiance.at<cv::Vec3f>(y, x)[c] = static_cast<float>(std::pow(10.0, tinted));
      }
    }
  }

  // Exposure x producing level 128 per channel: the reference for the electron count.
  std::array<double, 3> mid_exposure{};
  for (int c = 0; c < 3; ++c) mid_exposure[c] = response.channels[c].Inverse(128.0 / 255.0);

  const int n = options.exposures_ms.empty() ? options.num_exposures : static_cast<int>(options.exposures_ms.size());
  // The moving patch's square, one seeded position per image.
  std::mt19937_64 patch_rng(options.seed * 7919u + 17u);
  const int side = static_cast<int>(std::lround(std::sqrt(options.moving_patch_fraction * w * h)));
  std::vector<cv::Rect> patches;
  for (int k = 0; k < n; ++k) {
    std::uniform_int_distribution<int> px(0, std::max(0, w - side)), py(0, std::max(0, h - side));
    const int x0 = px(patch_rng), y0 = py(patch_rng);
    patches.emplace_back(x0, y0, side, side);
  }
  stack.disturbed = cv::Mat::zeros(h, w, CV_8UC1);
  stack.moved = cv::Mat::zeros(h, w, CV_8UC1);
  Progress progress("simulating exposure stack", n);
  for (int k = 0; k < n; ++k, progress.Step()) {
    const double t = !options.exposures_ms.empty() ? options.exposures_ms[k]
                     : n == 1                      ? options.min_exposure_ms
                                                   : options.min_exposure_ms *
                                  std::pow(options.max_exposure_ms / options.min_exposure_ms, double(k) / (n - 1));
    stack.exposures_ms.push_back(t);
    cv::Mat image(h, w, CV_8UC3);
    ParallelFor(0, h, [&](std::size_t row) {
      // One generator per (image, row): deterministic for any thread count.
      std::mt19937_64 row_rng(options.seed * 1000003u + static_cast<std::uint64_t>(k) * 7919u + row);
      std::normal_distribution<double> normal(0.0, 1.0);
      const auto* e = stack.irradiance.ptr<cv::Vec3f>(static_cast<int>(row));
      auto* out = image.ptr<cv::Vec3b>(static_cast<int>(row));
      const cv::Rect& patch = patches[k];
      const bool patch_row = side > 0 && static_cast<int>(row) >= patch.y && static_cast<int>(row) < patch.br().y;
      for (int x = 0; x < w; ++x) {
        const bool covered = patch_row && x >= patch.x && x < patch.br().x;
        cv::Vec3b unmoved;
        for (int c = 0; c < 3; ++c) {
          // One normal draw per channel whatever the options, so the undisturbed pixels stay the same.
          const double z = normal(row_rng);
          const auto render = [&](double gain) {
            const double electrons = gain * t * e[x][c] / mid_exposure[c] * options.mid_grey_electrons;
            const double sigma =
                std::sqrt(std::max(electrons, 0.0) + options.read_noise_electrons * options.read_noise_electrons);
            const double noisy = std::max(0.0, electrons + sigma * z);
            const double y_value = response.channels[c].Forward(noisy / options.mid_grey_electrons * mid_exposure[c]);
            return static_cast<std::uint8_t>(std::clamp(std::lround(y_value * 255.0), 0L, 255L));
          };
          unmoved[c] = render(1.0);
          out[x][c] = covered ? render(options.moving_patch_gain) : unmoved[c];
        }
        if (!covered) continue;
        stack.disturbed.ptr<std::uint8_t>(static_cast<int>(row))[x] = 255;
        const cv::Vec3b& seen = out[x];
        bool changed = false;
        for (int c = 0; c < 3; ++c) changed = changed || (seen[c] >= 2 && std::abs(seen[c] - unmoved[c]) > 4);
        if (changed && std::max({seen[0], seen[1], seen[2]}) <= 253)
          stack.moved.ptr<std::uint8_t>(static_cast<int>(row))[x] = 255;
      }
    });
    stack.images.push_back(image);
  }
  AddFillAndOutliers(stack, options);
  return stack;
}

std::filesystem::path WriteSimulatedStack(const SimulatedStack& stack, const std::filesystem::path& directory) {
  std::filesystem::create_directories(directory);
  std::vector<StackImage> list;
  for (std::size_t k = 0; k < stack.images.size(); ++k) {
    const auto path = directory / fmt::format("stack_{:02d}.png", k);
    WriteImage(path, stack.images[k]);
    list.push_back({path, stack.exposures_ms[k], 0});
  }
  const auto list_file = directory / "stack.txt";
  WriteExposureList(list_file, list);
  return list_file;
}

}  // namespace hdrslam
