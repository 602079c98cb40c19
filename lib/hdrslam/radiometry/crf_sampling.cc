// The CRF calibration's data selection (crf_internal.h): valid level range, saturation and outlier masks,
// constant regions, and the stratified pixel sample.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <opencv2/imgproc.hpp>

#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam::crf_internal {
namespace {

// A level with fewer observations than this share of the median level's is sparse (with min_samples_per_level).
constexpr double kSparseShare = 0.1;

// A clip level is one where pixels pile up: many more than on the few levels next to it.
bool IsPileUp(const std::array<std::int64_t, kLevels>& histogram, int level, int direction) {
  std::int64_t neighbours = 0;
  for (int k = 1; k <= 4; ++k) neighbours += histogram[std::clamp(level - direction * k, 0, kLevels - 1)];
  return histogram[level] > 0 && histogram[level] > 2 * (neighbours / 4 + 1);
}

}  // namespace

double SparseLevelThreshold(const std::vector<double>& counts, int lo, int hi, const CrfCalibrationOptions& options) {
  return std::max<double>(options.min_samples_per_level,
                          kSparseShare * Median(std::vector<double>(counts.begin() + lo, counts.begin() + hi + 1)));
}

std::pair<int, int> DetectValidRange(const std::vector<cv::Mat>& images, const CrfCalibrationOptions& options) {
  std::array<std::int64_t, kLevels> histogram{};
  for (const cv::Mat& image : images) {
    const auto* p = image.ptr<std::uint8_t>();
    const std::size_t n = image.total() * 3;
    for (std::size_t i = 0; i < n; ++i) ++histogram[p[i]];
  }
  int lowest = 0, highest = kLevels - 1;
  while (lowest < kLevels - 1 && histogram[lowest] == 0) ++lowest;
  while (highest > 0 && histogram[highest] == 0) --highest;
  int lo = IsPileUp(histogram, lowest, -1) ? lowest + 1 : lowest;
  int hi = IsPileUp(histogram, highest, +1) ? highest - 1 : highest;
  if (options.valid_min >= 0) lo = options.valid_min;
  if (options.valid_max >= 0) hi = options.valid_max;
  return {lo, hi};
}

std::vector<cv::Mat> SaturationMasks(const std::vector<cv::Mat>& images, int valid_max, int dilation_px) {
  std::vector<cv::Mat> masks(images.size());
  ParallelFor(0, images.size(), [&](std::size_t k) {
    std::vector<cv::Mat> planes;
    cv::split(images[k], planes);
    cv::Mat over = planes[0] > valid_max;
    over |= planes[1] > valid_max;
    over |= planes[2] > valid_max;
    if (dilation_px > 0) {
      const cv::Mat kernel =
          cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * dilation_px + 1, 2 * dilation_px + 1));
      cv::dilate(over, over, kernel);
    }
    masks[k] = over & 0x7;
  });
  return masks;
}

std::array<int, 3> AdmitCrossSaturated(const std::vector<cv::Mat>& images, std::vector<cv::Mat>& masks, int lo,
                                       int hi, int dilation_px, const CrfCalibrationOptions& options) {
  const int num_pixels = images[0].rows * images[0].cols;
  // Each channel's own observations per level under the saturation masks, and the levels where they are sparse.
  std::array<std::vector<double>, 3> counts;
  for (auto& channel : counts) channel.assign(kLevels, 0.0);
  for (std::size_t k = 0; k < images.size(); ++k) {
    const auto* rgb = images[k].ptr<cv::Vec3b>();
    const auto* mask = masks[k].ptr<std::uint8_t>();
    for (int p = 0; p < num_pixels; ++p)
      for (int c = 0; c < 3; ++c)
        if (!(mask[p] >> c & 1) && rgb[p][c] >= lo && rgb[p][c] <= hi) counts[c][rgb[p][c]] += 1.0;
  }
  // The candidates: per image and pixel, the channels masked only because another channel is overexposed (the
  // channel itself is neither overexposed nor next to it: blooming keeps those masked), and their levels.
  const cv::Mat kernel = dilation_px > 0 ? cv::getStructuringElement(
                                               cv::MORPH_ELLIPSE, cv::Size(2 * dilation_px + 1, 2 * dilation_px + 1))
                                         : cv::Mat();
  std::vector<cv::Mat> candidates(images.size());
  std::array<std::vector<double>, 3> cross;
  for (auto& channel : cross) channel.assign(kLevels, 0.0);
  for (std::size_t k = 0; k < images.size(); ++k) {
    std::vector<cv::Mat> planes;
    cv::split(images[k], planes);
    candidates[k] = cv::Mat::zeros(images[k].size(), CV_8UC1);
    auto* candidate = candidates[k].ptr<std::uint8_t>();
    const auto* rgb = images[k].ptr<cv::Vec3b>();
    const auto* mask = masks[k].ptr<std::uint8_t>();
    for (int c = 0; c < 3; ++c) {
      cv::Mat own = planes[c] > hi;
      if (!kernel.empty()) cv::dilate(own, own, kernel);
      const auto* own_c = own.ptr<std::uint8_t>();
      for (int p = 0; p < num_pixels; ++p) {
        const int level = rgb[p][c];
        if ((mask[p] >> c & 1) && !own_c[p] && level >= lo && level <= hi) {
          candidate[p] |= static_cast<std::uint8_t>(1 << c);
          cross[c][level] += 1.0;
        }
      }
    }
  }
  // A channel that has candidates on one of its sparse levels takes them back at every level, not only at the
  // sparse ones: admitted at some levels and masked at their neighbours, they would skew which levels a pass-2
  // group of equal irradiance hits at an exposure (its members at an admitted level kept, those one level up
  // dropped), and that bias cost the log curves up to 0.14% of range where their counts alternate by level.
  std::array<bool, 3> admit{};
  for (int c = 0; c < 3; ++c) {
    const double below = SparseLevelThreshold(counts[c], lo, hi, options);
    for (int level = lo; level <= hi; ++level) admit[c] = admit[c] || (counts[c][level] < below && cross[c][level] > 0);
  }
  std::array<int, 3> admitted{};
  for (std::size_t k = 0; k < images.size(); ++k) {
    const auto* candidate = candidates[k].ptr<std::uint8_t>();
    auto* mask = masks[k].ptr<std::uint8_t>();
    for (int p = 0; p < num_pixels; ++p) {
      for (int c = 0; c < 3; ++c) {
        if (admit[c] && (candidate[p] >> c & 1)) {
          mask[p] &= static_cast<std::uint8_t>(~(1 << c));
          ++admitted[c];
        }
      }
    }
  }
  return admitted;
}

cv::Mat ConstantPixels(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms, int tolerance) {
  cv::Mat constant = cv::Mat::zeros(images[0].size(), CV_8UC1);
  const auto [shortest, longest] = std::minmax_element(exposures_ms.begin(), exposures_ms.end());
  if (tolerance < 0 || !(*longest > kConstantMinExposureRatio * *shortest)) return constant;
  cv::Mat low = images[0].clone(), high = images[0].clone();
  for (std::size_t k = 1; k < images.size(); ++k) {
    cv::min(low, images[k], low);
    cv::max(high, images[k], high);
  }
  std::vector<cv::Mat> spread;
  cv::split(high - low, spread);  // saturating subtraction: high >= low
  constant = (spread[0] <= tolerance) & (spread[1] <= tolerance) & (spread[2] <= tolerance);
  return constant;
}

void MaskPixels(std::vector<cv::Mat>& masks, const cv::Mat& pixels) {
  for (cv::Mat& mask : masks) mask.setTo(0x7, pixels);
}

void AddMonotonicityOutliers(std::vector<cv::Mat>& masks, const std::vector<cv::Mat>& images,
                             const std::vector<double>& exposures_ms, int tolerance) {
  if (tolerance < 0) return;
  std::vector<int> order(images.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return exposures_ms[a] < exposures_ms[b]; });
  const int num_pixels = images[0].rows * images[0].cols;
  for (std::size_t r = 1; r < order.size(); ++r) {
    const int shorter = order[r - 1], longer = order[r];
    if (exposures_ms[longer] <= exposures_ms[shorter]) continue;  // equal exposures: no ordering to check
    const auto* a = images[shorter].ptr<cv::Vec3b>();
    const auto* b = images[longer].ptr<cv::Vec3b>();
    auto* mask_a = masks[shorter].ptr<std::uint8_t>();
    auto* mask_b = masks[longer].ptr<std::uint8_t>();
    for (int p = 0; p < num_pixels; ++p) {
      for (int c = 0; c < 3; ++c) {
        if (b[p][c] + tolerance < a[p][c]) {
          mask_a[p] |= 1 << c;
          mask_b[p] |= 1 << c;
        }
      }
    }
  }
}

std::vector<int> SamplePixels(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks, int lo, int hi,
                              const CrfCalibrationOptions& options) {
  const int num_pixels = images[0].rows * images[0].cols;
  std::vector<int> order(num_pixels);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(options.seed);
  std::shuffle(order.begin(), order.end(), rng);

  std::array<std::array<int, kLevels>, 3> counts{};
  int levels_missing = 3 * (hi - lo + 1);
  std::vector<int> selected;
  std::vector<std::array<int, 3>> levels(images.size());
  for (int pixel : order) {
    bool wanted = false;
    for (std::size_t k = 0; k < images.size(); ++k) {
      const int masked = masks[k].ptr<std::uint8_t>()[pixel];
      const auto& rgb = images[k].ptr<cv::Vec3b>()[pixel];
      for (int c = 0; c < 3; ++c) {
        const int level = rgb[c];
        levels[k][c] = ((masked >> c & 1) || level < lo || level > hi) ? -1 : level;
        if (levels[k][c] >= 0 && counts[c][level] < options.samples_per_level) wanted = true;
      }
    }
    if (!wanted) continue;
    selected.push_back(pixel);
    for (std::size_t k = 0; k < images.size(); ++k) {
      for (int c = 0; c < 3; ++c) {
        const int level = levels[k][c];
        if (level >= 0 && ++counts[c][level] == options.samples_per_level) --levels_missing;
      }
    }
    if (levels_missing <= 0 || static_cast<int>(selected.size()) >= options.max_pixels) break;
  }
  return selected;
}

}  // namespace hdrslam::crf_internal
