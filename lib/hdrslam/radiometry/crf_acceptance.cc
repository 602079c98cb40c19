// The robust acceptance of a fitted CRF (crf_internal.h, issue 21): residuals of every observation, the inlier
// rule, and where the outliers lie.
#include <algorithm>
#include <cmath>
#include <limits>

#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam::crf_internal {
namespace {

constexpr int kStatisticsStride = 7;  // every 7th pixel's residuals are plenty for the median and MAD
constexpr int kBandLevels = 16;
constexpr std::size_t kMinBandResiduals = 200;
// A band's sigma is at most this many times the channel's: a level that outliers crowd (an in-range fill colour
// in part of the images) must not widen its own gate until they pass.
constexpr double kMaxBandSigmaRatio = 3.0;
constexpr double kQuantisationSigma = 0.2887;  // 1/sqrt(12): rounding to the nearest level, in levels

// Per row of the image: what the classification pass adds up, summed in row order afterwards so the figures do
// not depend on the thread count.
struct RowSums {
  std::array<double, 3> squares{}, inlier_squares{};
  std::array<std::int64_t, 3> observations{}, inliers{};
  std::vector<std::int64_t> image_observations, image_outliers;
  std::array<std::int64_t, 2> flagged{};  // left, right half
};

}  // namespace

std::vector<double> HatWeights(int lo, int hi) {
  std::vector<double> weight(kLevels, 0.0);
  const double half = 0.5 * (hi - lo) + 1.0;
  for (int level = lo; level <= hi; ++level)
    weight[level] = std::max(0.05, std::min(level - lo + 1, hi - level + 1) / half);
  return weight;
}

Acceptance Evaluate(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks,
                    const std::vector<double>& log_exposures, const std::array<std::vector<double>, 3>& g, int lo,
                    int hi, double sigmas) {
  const int rows = images[0].rows, cols = images[0].cols, num_pixels = rows * cols;
  const std::size_t num_images = images.size();
  // w(I): the width of level I in log exposure (the local slope of g). An observation's noise in log units is
  // about its noise in levels times w(I), so 1 / w(I) weighs each by its precision.
  std::array<std::array<double, kLevels>, 3> width{}, precision{};
  for (int c = 0; c < 3; ++c) {
    for (int level = lo; level <= hi; ++level) {
      const int a = std::max(lo, level - 1), b = std::min(hi, level + 1);
      width[c][level] = std::max(1e-6, (g[c][b] - g[c][a]) / std::max(1, b - a));
      precision[c][level] = 1.0 / width[c][level];
    }
  }
  const auto level_of = [&](std::size_t k, int p, int c) {
    if (masks[k].ptr<std::uint8_t>()[p] >> c & 1) return -1;
    const int level = images[k].ptr<cv::Vec3b>()[p][c];
    return (level < lo || level > hi) ? -1 : level;
  };

  // Each pixel's log irradiance: the precision-weighted median of its observations, so that one moved or misregistered
  // observation does not drag the others off (a mean would make all of them look like outliers).
  std::array<std::vector<double>, 3> log_irradiance;
  for (auto& e : log_irradiance) e.assign(num_pixels, std::numeric_limits<double>::quiet_NaN());
  ParallelFor(0, static_cast<std::size_t>(rows), [&](std::size_t y) {
    std::vector<std::pair<double, double>> values;
    for (int p = static_cast<int>(y) * cols; p < (static_cast<int>(y) + 1) * cols; ++p) {
      for (int c = 0; c < 3; ++c) {
        values.clear();
        for (std::size_t k = 0; k < num_images; ++k) {
          const int level = level_of(k, p, c);
          if (level >= 0) values.emplace_back(g[c][level] - log_exposures[k], precision[c][level]);
        }
        if (!values.empty()) log_irradiance[c][p] = WeightedMedian(values);
      }
    }
  });

  // The noise of a residual in log units grows with the level's width in log exposure (quantisation, and the
  // sensor noise in levels times that width), so the rule measures residuals in levels, z = r / w(I), with a
  // robust sigma per band of kBandLevels levels: the toe, where read noise dominates, is noisier in levels too.
  // A band's sigma is never below the channel's (all levels) nor the quantisation's 1/sqrt(12) level, nor above
  // kMaxBandSigmaRatio times the channel's; a band with fewer than kMinBandResiduals residuals takes the channel's.
  Acceptance result;
  std::array<std::array<double, kLevels>, 3> centre{}, threshold{};
  for (int c = 0; c < 3; ++c) {
    std::vector<double> residuals, all_levels;
    std::vector<std::vector<double>> bands((hi - lo) / kBandLevels + 1);
    for (int p = 0; p < num_pixels; p += kStatisticsStride) {
      for (std::size_t k = 0; k < num_images; ++k) {
        const int level = level_of(k, p, c);
        if (level < 0) continue;
        const double r = log_irradiance[c][p] + log_exposures[k] - g[c][level];
        // The observation that is its pixel's median has residual 0 by construction; counted, it would shrink the
        // MAD (most pixels have only a few observations), so the statistics leave it out.
        if (r == 0.0) continue;
        residuals.push_back(r);
        all_levels.push_back(r / width[c][level]);
        bands[(level - lo) / kBandLevels].push_back(r / width[c][level]);
      }
    }
    result.median[c] = residuals.empty() ? 0.0 : Median(residuals);
    result.robust_sigma[c] = residuals.empty() ? 0.0 : RobustSigma(residuals);
    const double channel_median = all_levels.empty() ? 0.0 : Median(all_levels);
    const double channel_sigma = std::max(kQuantisationSigma, all_levels.empty() ? 0.0 : RobustSigma(all_levels));
    std::vector<double> band_centre(bands.size(), channel_median), band_sigma(bands.size(), channel_sigma);
    for (std::size_t b = 0; b < bands.size(); ++b) {
      if (bands[b].size() < kMinBandResiduals) continue;
      band_centre[b] = Median(bands[b]);
      band_sigma[b] = std::clamp(RobustSigma(bands[b]), channel_sigma, kMaxBandSigmaRatio * channel_sigma);
    }
    for (int level = lo; level <= hi; ++level) {
      centre[c][level] = band_centre[(level - lo) / kBandLevels];
      threshold[c][level] = sigmas * band_sigma[(level - lo) / kBandLevels];
    }
  }

  result.outliers.resize(num_images);
  for (auto& mask : result.outliers) mask = cv::Mat::zeros(rows, cols, CV_8UC1);
  result.outlier_pixels = cv::Mat::zeros(rows, cols, CV_8UC1);
  std::vector<RowSums> sums(rows);
  ParallelFor(0, static_cast<std::size_t>(rows), [&](std::size_t y) {
    RowSums& row = sums[y];
    row.image_observations.assign(num_images, 0);
    row.image_outliers.assign(num_images, 0);
    auto* flagged = result.outlier_pixels.ptr<std::uint8_t>(static_cast<int>(y));
    for (int x = 0; x < cols; ++x) {
      const int p = static_cast<int>(y) * cols + x;
      for (std::size_t k = 0; k < num_images; ++k) {
        int valid = 0, outlying = 0;
        for (int c = 0; c < 3; ++c) {
          const int level = level_of(k, p, c);
          if (level < 0) continue;
          ++valid;
          const double r = log_irradiance[c][p] + log_exposures[k] - g[c][level];
          ++row.observations[c];
          ++row.image_observations[k];
          row.squares[c] += r * r;
          if (std::abs(r / width[c][level] - centre[c][level]) <= threshold[c][level]) {
            ++row.inliers[c];
            row.inlier_squares[c] += r * r;
          } else {
            ++row.image_outliers[k];
            result.outliers[k].ptr<std::uint8_t>()[p] |= static_cast<std::uint8_t>(1 << c);
            ++outlying;
          }
        }
        // The mask marks a pixel whose observation in some image is an outlier in two channels (or in its only
        // valid one): noise tails are independent across channels, while a moved, misregistered or filled pixel
        // is off in all three. One channel alone, over ~30 observations per pixel, would mark a third of a clean
        // stack's pixels.
        if (outlying > 0 && outlying >= std::min(2, valid)) flagged[x] = 255;
      }
      if (flagged[x]) ++row.flagged[2 * x >= cols ? 1 : 0];
    }
  });

  std::array<std::int64_t, 3> observations{}, inliers{};
  std::array<double, 3> squares{}, inlier_squares{};
  std::vector<std::int64_t> image_observations(num_images, 0), image_outliers(num_images, 0);
  std::array<std::int64_t, 4> quadrant{};
  for (int y = 0; y < rows; ++y) {
    const RowSums& row = sums[y];
    for (int c = 0; c < 3; ++c) {
      observations[c] += row.observations[c];
      inliers[c] += row.inliers[c];
      squares[c] += row.squares[c];
      inlier_squares[c] += row.inlier_squares[c];
    }
    for (std::size_t k = 0; k < num_images; ++k) {
      image_observations[k] += row.image_observations[k];
      image_outliers[k] += row.image_outliers[k];
    }
    const int top_bottom = 2 * y >= rows ? 2 : 0;
    quadrant[top_bottom] += row.flagged[0];
    quadrant[top_bottom + 1] += row.flagged[1];
  }
  for (int c = 0; c < 3; ++c) {
    const double n = static_cast<double>(observations[c]), m = static_cast<double>(inliers[c]);
    result.residual_rms[c] = n > 0 ? std::sqrt(squares[c] / n) : 0.0;
    result.inlier_rms[c] = m > 0 ? std::sqrt(inlier_squares[c] / m) : 0.0;
    result.inlier_fraction[c] = n > 0 ? m / n : 0.0;
    result.num_observations += observations[c];
  }
  for (std::size_t k = 0; k < num_images; ++k)
    result.outliers_per_image.push_back(
        image_observations[k] > 0 ? static_cast<double>(image_outliers[k]) / image_observations[k] : 0.0);
  const int left = (cols + 1) / 2, top = (rows + 1) / 2;
  const std::array<double, 4> area = {double(left) * top, double(cols - left) * top, double(left) * (rows - top),
                                      double(cols - left) * (rows - top)};
  for (int q = 0; q < 4; ++q) result.outliers_per_quadrant[q] = area[q] > 0 ? quadrant[q] / area[q] : 0.0;
  return result;
}

}  // namespace hdrslam::crf_internal
