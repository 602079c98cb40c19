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

// A level of [lo, hi] is sparse when it has fewer observations in `counts` than this: max(min_samples_per_level,
// 10% of the median level's).
double SparseLevelThreshold(const std::vector<double>& counts, int lo, int hi, const CrfCalibrationOptions& options);

// The candidates of a channel are its observations masked only because another channel of the pixel is
// overexposed: the channel itself is neither overexposed nor within dilation_px of it. For a channel with candidates
// on a level where its own observations under the saturation masks are sparse (the shoulder of a less sensitive
// channel, reached mostly where the others are overexposed), clears the channel's bit at every candidate, whatever
// its level. Call on the saturation masks alone. Returns per channel the observations admitted.
std::array<int, 3> AdmitCrossSaturated(const std::vector<cv::Mat>& images, std::vector<cv::Mat>& masks, int lo,
                                       int hi, int dilation_px, const CrfCalibrationOptions& options);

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

// One residual of the Debevec-Malik problem: sample `sample` (a pixel, or a group of pixels of equal irradiance)
// seen at one exposure, its members on `terms` levels (fractions sum to 1).
struct Term {
  int level;
  double fraction;
};
struct Observation {
  int sample;
  double log_exposure;
  double members;  // pixels behind this observation
  std::vector<Term> terms;
};

// One Ceres solve of the Debevec-Malik problem for one channel (crf_calibration.cc): samples are eliminated
// (Schur), the reduced system is the curve g; g(anchor) is held at its value. robust: Huber loss on each residual;
// otherwise linear least squares. sparse_prior_ratio as SparseLevelModel::prior_ratio.
ceres::Solver::Summary SolveCurve(const std::vector<Observation>& observations, int num_samples,
                                  const std::vector<double>& weight, const std::vector<double>& counts, int lo, int hi,
                                  int anchor, const CrfCalibrationOptions& options, bool robust,
                                  double sparse_prior_ratio, std::vector<double>& g,
                                  std::vector<double>& log_irradiance);

// Everything one channel's fit reads: the stack, masks and valid range.
struct ChannelData {
  const std::vector<cv::Mat>& images;
  const std::vector<cv::Mat>& masks;
  const std::vector<double>& log_exposures;
  int channel, lo, hi;

  // The level of `pixel` in `image` if it is a valid observation of this channel, else -1.
  int Level(std::size_t image, int pixel) const {
    if (masks[image].ptr<std::uint8_t>()[pixel] >> channel & 1) return -1;
    const int level = images[image].ptr<cv::Vec3b>()[pixel][channel];
    return (level < lo || level > hi) ? -1 : level;
  }
};

// Log irradiance of every pixel under curve g (weighted mean over its valid observations); NaN if none.
std::vector<double> PixelLogIrradiance(const ChannelData& data, const std::vector<double>& g,
                                       const std::vector<double>& weight);

// Groups the pixels with a finite log_irradiance into `num_groups` bins of equal log irradiance and returns one
// observation per group and image, on the levels its members hit there. A member observation whose residual under
// the pass-1 curve g exceeds outlier_threshold[level] is left out (the squared loss of pass 2 is not robust).
std::vector<Observation> GroupObservations(const ChannelData& data, const std::vector<double>& log_irradiance,
                                           const std::vector<double>& g,
                                           const std::vector<double>& outlier_threshold, int num_groups,
                                           std::vector<double>& group_log_irradiance);

// Pass 2 of the fit (crf_grouped_fit.cc), every pixel: pixels of equal log irradiance under the pass-1 curve
// form one sample each. What it reads besides the stack: the pass-1 curve g, each pixel's log irradiance under
// it (NaN: not used), the level weights, the per-level outlier gate on the pass-1 residual, the anchor level.
struct GroupedFitInput {
  const ChannelData& data;
  const std::vector<double>& pixel_log_irradiance;
  const std::vector<double>& g;
  const std::vector<double>& weight;
  const std::vector<double>& outlier_threshold;
  int anchor;
};
struct GroupedFit {
  std::vector<double> g;
  std::vector<double> counts;  // observations per level that entered the fit (members x fraction)
  ceres::Solver::Summary summary;
};
// Pixels whose fold (PixelFold) is `excluded_fold` are left out (-1: none).
GroupedFit FitGrouped(const GroupedFitInput& input, const CrfCalibrationOptions& options, double sparse_prior_ratio,
                      int excluded_fold = -1, int folds = 1);

// The fold of a pixel for cross-validation over pixels: a seeded hash of its index, in [0, folds).
int PixelFold(int pixel, int folds, std::uint64_t seed);

// Chooses pass 2's prior bound at sparse levels on held-out pixels (CrfCalibrationOptions::
// prior_cross_validation_folds): for each fold, pass 2 refitted on the other folds' pixels with the usual prior
// and with each of sparse_prior_ratios, and scored on the fold's pixels (each one's log irradiance from its own
// observations, the Huber loss of its residuals, log units). A bound is taken only when it beats the usual prior
// by more than 2 standard errors of the paired per-pixel differences. Fills model.prior_ratio and the
// prior_held_out_* fields. The caller runs it only for a channel with sparse levels in pass 2 (HasSparseLevels).
void ChooseGroupedPriorRatio(const GroupedFitInput& input, const CrfCalibrationOptions& options,
                             SparseLevelModel& model);

// True when some level of [lo, hi] is sparse in `counts` (SparseLevelThreshold).
bool HasSparseLevels(const std::vector<double>& counts, int lo, int hi, const CrfCalibrationOptions& options);

// The highest level of [lo, hi] with an observation (counts >= 0.5); lo if none.
int HighestObservedLevel(const std::vector<double>& counts, int lo, int hi);

// Levels of [lo, hi] above the channel's highest observed level (counts > 0) carry no data (another channel set
// the range): they are not data but a continuation (crf_curve_ends.cc), a polynomial U(x) of order 1-3 fitted to
// the observed levels just below, its order the one that best predicts the channel's own top observed levels from
// the levels below them (held-out levels). Replaces g there, keeping it non-decreasing; fills model.observed_max,
// extrapolation_order and extrapolated_levels. No-op when the channel is observed up to hi.
void ExtendBeyondObserved(const std::vector<double>& counts, int lo, int hi, std::vector<double>& g,
                          SparseLevelModel& model);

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
