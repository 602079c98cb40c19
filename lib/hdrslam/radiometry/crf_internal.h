// What the CRF calibration's stages share (radiometry/crf_calibration.h): the valid level range, the observation
// masks, the stratified sample (crf_sampling.cc), the model of the sparse levels (crf_sparse_levels.cc) and the
// robust acceptance of a fitted curve (crf_acceptance.cc).
// Internal to radiometry/.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <ceres/ceres.h>
#include <opencv2/core.hpp>

#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam::crf_internal {

constexpr int kLevels = InverseResponse::kLevels;

// Debevec's hat weight over [lo, hi], floored at 0.05 so the end levels still count; 0 outside.
std::vector<double> HatWeights(int lo, int hi);

// Inclusive range of levels that carry information: the options' explicit range, or the levels between the
// clip levels at either end (where pixels pile up).
std::pair<int, int> DetectValidRange(const std::vector<cv::Mat>& images, const CrfCalibrationOptions& options);

// Per image, a CV_8UC1 with a bit per channel (1 << c) marking observations not to use: every channel of a pixel
// that is overexposed in any channel (level > valid_max) or within `dilation_px` of one (blooming).
std::vector<cv::Mat> SaturationMasks(const std::vector<cv::Mat>& images, int valid_max, int dilation_px);

// Pixels constant across the whole stack (fill, clipped borders): every channel within `tolerance` levels in every
// image although the exposure varies by more than kConstantMinExposureRatio. CV_8UC1, 255 = constant; all zero
// when tolerance < 0 or the exposures vary less.
constexpr double kConstantMinExposureRatio = 4.0;
cv::Mat ConstantPixels(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms, int tolerance);

// Marks every channel of the pixels set in `pixels` (CV_8UC1, non-zero) in each mask.
void MaskPixels(std::vector<cv::Mat>& masks, const cv::Mat& pixels);

// A static scene's level never falls as the exposure grows: a level more than `tolerance` below the next shorter
// exposure's is a contradiction, and both observations are marked (a moving object, a glitch). tolerance < 0: off.
void AddMonotonicityOutliers(std::vector<cv::Mat>& masks, const std::vector<cv::Mat>& images,
                             const std::vector<double>& exposures_ms, int tolerance);

// Stratified sampling: walk the pixels in a seeded random order and keep a pixel when one of its unmasked
// observations falls on a level (of any channel) in [lo, hi] that still has fewer than the target count.
std::vector<int> SamplePixels(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks, int lo, int hi,
                              const CrfCalibrationOptions& options);

// The robust acceptance of fitted curves (issue 21, docs/calibration.md): every unmasked observation's residual
// r = log E_p + log t_k - g(I) (log units, unweighted), log E_p the pixel's median of g(I) - log t over its
// observations, each weighted by its precision 1 / w(I), w(I) the width of level I in log exposure. An observation
// is an inlier when |r / w(I) - m_b| <= sigmas * s_b: m_b and s_b the median and robust sigma (1.4826 MAD) of
// r / w over the channel's band of 16 levels holding I, s_b clamped to [s, 3 s], s the channel's robust sigma
// over all levels (at least 1/sqrt(12), the quantisation).
struct Acceptance {
  std::array<double, 3> residual_rms{};     // all observations
  std::array<double, 3> inlier_rms{};       // inliers only
  std::array<double, 3> inlier_fraction{};  // of the channel's observations
  std::array<double, 3> robust_sigma{};     // s
  std::array<double, 3> median{};           // of the residuals
  std::vector<cv::Mat> outliers;            // per image, CV_8UC1 bits (1 << c): outlier observations
  cv::Mat outlier_pixels;  // CV_8UC1, 255 where some image's observation is an outlier in 2 channels (or its only one)
  std::vector<double> outliers_per_image;   // fraction of each image's observations (all channels)
  std::array<double, 4> outliers_per_quadrant{};  // fraction of each quadrant's pixels flagged: TL TR BL BR
  std::int64_t num_observations = 0;        // all channels
};
Acceptance Evaluate(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks,
                    const std::vector<double>& log_exposures, const std::array<std::vector<double>, 3>& g, int lo,
                    int hi, double sigmas);

// One observation of a sampled pixel in one channel: sample index, level, log exposure time.
struct PixelObservation {
  int sample;
  int level;
  double log_exposure;
};

// Pass 1 of the nonparametric fit on a sample (crf_calibration.cc): Debevec-Malik with the smoothness prior
// and the Huber loss; g(anchor) = 0 at the observed level nearest the middle of [lo, hi]. At most
// max_iterations Ceres iterations (<= 0: the options' own); sparse_prior_ratio as SparseLevelModel::prior_ratio.
// Returns g over all levels (valid ones meaningful).
std::vector<double> FitSampleCurve(const std::vector<PixelObservation>& observations, int num_samples, int lo, int hi,
                                   const CrfCalibrationOptions& options, int max_iterations, double sparse_prior_ratio,
                                   ceres::Solver::Summary* summary = nullptr);

// The sparse-level model of one channel (CrfCalibrationOptions, "Sparse levels"): the polynomial order and blend
// count chosen by cross-validation over the samples of `observations`, and the chosen polynomial fitted on all
// of them (initialised from the full sample's pass-1 curve g). level_counts: the channel's valid observations
// per level over all pixels (what the final curve rests on), the n of the blend weight. order 0: the prior alone
// won, or CV is off.
// With `previous` (a refit of the same stack), its order and blend count are kept and only the polynomial is
// refitted.
SparseLevelModel ChooseSparseLevelModel(const std::vector<PixelObservation>& observations, int num_samples, int lo,
                                        int hi, const std::vector<double>& g, const std::vector<double>& level_counts,
                                        const CrfCalibrationOptions& options,
                                        const SparseLevelModel* previous = nullptr);

// Blends the model into g over [lo, hi]: g = w g + (1 - w) (log U + offset), w = n / (n + n0), n = counts (the
// observations per level over all pixels), the offset the count-weighted mean of g - log U. No-op for order 0.
void BlendSparseLevelModel(const SparseLevelModel& model, const std::vector<double>& counts, int lo, int hi,
                           std::vector<double>& g);

// One line on the three channels' sparse-level models, for CrfCalibrationResult::BriefReport; empty when no
// channel was cross-validated.
std::string SparseModelReport(const std::array<SparseLevelModel, 3>& models);

}  // namespace hdrslam::crf_internal
