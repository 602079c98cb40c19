// Radiometric response (CRF) calibration from an exposure stack of a static scene (section 2.1, Debevec &
// Malik): per channel, the log inverse response g(I) = log U(I) over the valid levels and one log irradiance
// per sampled pixel, fitted with Ceres under a robust loss and a second-difference smoothness prior. Levels with
// few samples (toe, shoulder) keep a less sensitive channel's observations where another channel clips, and the
// prior carries what stays sparse; opt-in models chosen on held-out pixels (a bound on the prior, a
// Mitsunaga-Nayar polynomial blend: crf_grouped_fit.cc, crf_sparse_levels.cc) are measured in docs/calibration.md.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

struct CrfCalibrationOptions {
  // Inclusive range of levels that carry information; -1 = detect (the clip levels at either end, where
  // pixels pile up, are excluded).
  int valid_min = -1;
  int valid_max = -1;
  int saturation_dilation_px = 2;  // pixels around an overexposed pixel also excluded (blooming), per image
  // An overexposed channel masks every channel of the pixel (blooming, demosaicing), except: a channel that has
  // such observations (masked only because of another channel; it is itself neither overexposed nor next to it)
  // on one of its sparse levels (SparseLevelThreshold; typically the shoulder of a less sensitive channel, which
  // it reaches mostly where the others are overexposed) takes them back at every level.
  // crf_bench: worst case 23.1% -> 5.7% of range, goal met on 25 of 32 curves instead of 22 (docs/results.md
  // section 3). false for a camera whose demosaicing couples the channels where one clips (docs/calibration.md).
  bool admit_cross_saturated = true;
  // A level that falls by more than this as the exposure grows marks both observations as outliers
  // (moving objects, glitches); -1 = no check.
  int monotonicity_tolerance = 6;
  int samples_per_level = 50;      // target observations per level and channel (stratified sampling)
  int max_pixels = 20000;          // upper bound on sampled pixels
  int min_samples_per_level = 20;  // levels with fewer are reported (the sparse-level model carries them)
  double smoothness = 0.5;         // weight of the second-difference prior relative to a typical level's data
  double robust_loss_scale = 0.1;  // Huber threshold on the weighted residual, log units
  // Robust acceptance (docs/calibration.md): a pixel observation is an inlier when its residual (log units) lies
  // within inlier_sigmas robust sigmas (1.4826 MAD, widened by the level's quantisation) of the channel's median.
  // The fit fails when a channel's inlier fraction is below min_inlier_fraction, or when its inliers' residual
  // RMS exceeds max_residual_rms (log units; good stacks give 0.05-0.2): the images do not follow the model (a
  // moving scene or camera, automatic gain, shuffled exposure times, ...).
  double inlier_sigmas = 3.0;
  double min_inlier_fraction = 0.6;
  double max_residual_rms = 0.5;
  // Pixels whose every channel stays within this many levels in every image although the exposure varies by more
  // than 4x (fill, clipped borders) are excluded before sampling; -1 = keep them.
  int constant_tolerance = 2;
  // Refit once without the first fit's outlier observations, so that moving or misregistered pixels do not bias
  // the curve (the acceptance figures are those of the refit, over all observations).
  bool refit_without_outliers = true;
  // Pass 2 groups all pixels into this many samples of equal irradiance (under the pass-1 curve) and refits
  // with every pixel of the stack; 0 = pass 1 only (the stratified sample).
  int irradiance_groups = 1000;
  // Sparse levels (docs/calibration.md, "Sparse levels"). Opt-in, a bound on the prior: where a level has few
  // observations the second-difference prior outweighs them, so pass 2 may bound the prior's weight at a level by
  // a multiple r of its own observations (SparseLevelModel::prior_ratio): r is one of sparse_prior_ratios, or none
  // (the usual weight everywhere), the one with the lowest error on held-out pixels over
  // prior_cross_validation_folds folds of all pixels, each fold refitted in pass 2 as the final curve is, taken
  // only when it beats the usual weight by more than 2 standard errors; only for a channel with sparse levels in
  // pass 2 (fewer than min_samples_per_level observations, or under 10% of the median level's). 0 folds: the
  // usual weight. Off by default: on crf_bench it chose a bound on 2 of 11 curves tried and made both slightly
  // worse, at 3-4x the fit time (docs/results.md, section 3); 3 folds to use it.
  int prior_cross_validation_folds = 0;
  std::vector<double> sparse_prior_ratios = {1.0, 0.3, 0.1};
  // Opt-in: levels above a channel's highest observation (the valid range is the stack's, over all channels) are
  // continued by a polynomial U of order 1-3 fitted to the 24 observed levels below, its order the one that best
  // predicts the channel's own top observed levels. false: the prior's straight line in log U, which on the
  // benchmark's shoulders is the better guess (docs/calibration.md, "Sparse levels").
  bool extend_unobserved_levels = false;
  // Opt-in, a second model of the sparse levels: per channel, a polynomial inverse response U(x) = sum_k c_k x^k,
  // x = level / 255, U(1) = 1, of an order in [polynomial_min_order, polynomial_max_order] fitted to the
  // stratified sample (Ceres, the same robust loss) and blended into the nonparametric curve g by level:
  // g = w g + (1 - w) log U, w = n / (n + n0), n the level's observations in the sample. The order and n0 (one
  // of blend_counts, or no model at all) are those with the lowest error on held-out pixels over
  // cross_validation_folds folds of the sampled pixels (the polynomial fitted with cross_validation_iterations
  // closed-form alternations), taken only when they beat the fit without a model by more than 2 standard errors.
  // cross_validation_folds = 0: no polynomial. Off by default: on the benchmark it has not beaten the prior
  // alone (docs/calibration.md, "Sparse levels"); set cross_validation_folds = 3 to use it.
  int polynomial_min_order = 3;
  int polynomial_max_order = 8;
  std::vector<double> blend_counts = {3, 10, 30, 100, 300};
  int cross_validation_folds = 0;
  int cross_validation_iterations = 10;
  std::uint64_t seed = 7;  // pixel sampling
  int num_threads = 0;     // 0 = all cores
  ceres::Solver::Options solver = DefaultSolverOptions();

  static ceres::Solver::Options DefaultSolverOptions();
  bool Check() const;  // throws hdrslam::Error naming the field
};

// What carried one channel's sparse levels (CrfCalibrationOptions, "Sparse levels").
struct SparseLevelModel {
  int order = 0;              // polynomial order chosen by cross-validation; 0 = none (the prior alone won)
  double blend_count = 0.0;   // n0 of the blend weight w = n / (n + n0); 0 with order 0
  // > 0: in pass 2 the prior's weight at a level is at most prior_ratio times the level's observations (the
  // mean over it and its two neighbours); 0: the prior's usual weight. Chosen on held-out pixels in pass 2.
  double prior_ratio = 0.0;
  // That choice's held-out error (Huber-RMS of the held-out pixels' residuals, log units), the usual prior's,
  // and the held-out pixels scored; 0 when the channel was not cross-validated.
  double prior_held_out_error = 0.0;
  double prior_held_out_error_usual = 0.0;
  int prior_held_out_pixels = 0;
  // The channel's highest observed level; above it, up to the valid maximum, a polynomial continuation of this
  // order (0: none was needed or none fitted) whose held-out-levels error (log units) chose it.
  int observed_max = 0;
  int extrapolation_order = 0;
  double extrapolation_held_out_error = 0.0;
  std::vector<double> coefficients;  // c_0..c_order of U(x) = sum_k c_k x^k, x = level / 255, U(1) = 1
  std::vector<int> carried_levels;   // valid levels where the model outweighs the data (n < n0)
  // Cross-validation: the Huber-RMS (robust_loss_scale) of the held-out pixels' residuals, log units, of the
  // chosen candidate and of the nonparametric curve alone; 0 when cross-validation is off.
  double held_out_error = 0.0;
  double held_out_error_prior_only = 0.0;
  int held_out_observations = 0;
};

struct CrfCalibrationResult {
  bool ok = true;       // false: the fit failed (message says why); `response` must not be used
  std::string message;
  InverseResponse response;
  std::array<std::vector<int>, 3> samples_per_level;  // 256 counts per channel
  std::array<std::vector<int>, 3> sparse_levels;      // valid levels with < min_samples_per_level
  std::array<double, 3> residual_rms{};     // unweighted, log units, all observations
  std::array<double, 3> inlier_rms{};       // the same over the inliers (compared with max_residual_rms)
  std::array<double, 3> inlier_fraction{};  // of the channel's observations (compared with min_inlier_fraction)
  std::array<double, 3> robust_sigma{};     // 1.4826 MAD of the residuals, log units
  double constant_fraction = 0.0;           // of the pixels, excluded as constant across the stack
  std::vector<double> outliers_per_image;   // fraction of each image's observations (all channels) that are outliers
  std::array<double, 4> outliers_per_quadrant{};  // fraction of the pixels flagged: top-left, top-right, bottom-left, -right
  cv::Mat outlier_mask;  // CV_8UC1, image size: 255 where a pixel had an outlier observation in any image/channel
  bool refitted = false;  // the curve is the refit without the first fit's outliers
  // Per channel, observations admitted at sparse levels although another channel was overexposed
  // (CrfCalibrationOptions::admit_cross_saturated).
  std::array<int, 3> cross_saturated_admitted{};
  std::array<std::string, 3> solver_report;          // Ceres BriefReport of the final pass
  std::array<SparseLevelModel, 3> sparse_model;       // what carried the sparse levels, per channel
  int num_pixels = 0;          // pass 1: stratified sample, one unknown each
  int num_grouped_pixels = 0;  // pass 2: pixels behind the irradiance groups (0 if pass 2 is off)
  int num_images = 0;
  double seconds = 0.0;

  std::string BriefReport(bool with_seconds = true) const;  // without: the same text for the same inputs
  std::string OutlierReport() const;  // where the outliers lie: the worst image and quadrant, the excluded pixels
  nlohmann::json ToJson() const;
};

// images: CV_8UC3 (RGB), all the same size; exposures_ms: one per image, > 0, at least 3 distinct.
// Throws hdrslam::Error for inconsistent input or a stack with no unsaturated level range.
CrfCalibrationResult CalibrateCrf(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const CrfCalibrationOptions& options);

// Two panels, linear and log axes, of the three curves U_c(I) over the valid range; `reference`
// (e.g. ground truth or an earlier calibration), if given, is drawn dashed after a per-channel scale fit.
cv::Mat RenderResponsePlot(const InverseResponse& response, const InverseResponse* reference = nullptr,
                           const std::string& reference_label = "reference");

// Reads and validates a stack's images: 8-bit colour, one size (the first mismatch is named), >= 3 distinct
// exposure times. Shows progress.
std::vector<cv::Mat> LoadStackImages(const ExposureStack& stack);

}  // namespace hdrslam
