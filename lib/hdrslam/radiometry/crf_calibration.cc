#include "hdrslam/radiometry/crf_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <set>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/radiometry/crf_costs.h"
#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/plot.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/statistics.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {
using namespace crf_internal;

constexpr int kMinObservedLevels = 8;  // fewer observed levels per channel cannot define a curve

struct ChannelFit {
  std::vector<double> g;  // log inverse response, valid levels only meaningful
  std::vector<int> counts;
  int grouped_pixels = 0;
  std::string report;
  bool usable = true;  // Ceres returned a usable solution in every pass
  SparseLevelModel model;
};

// Pool-adjacent-violators: the weighted least-squares non-decreasing fit to values[lo..hi].
void MakeNonDecreasing(std::vector<double>& values, const std::vector<double>& weights, int lo, int hi) {
  struct Block {
    double value, weight;
    int size;
  };
  std::vector<Block> blocks;
  for (int i = lo; i <= hi; ++i) {
    blocks.push_back({values[i], std::max(weights[i], 1e-9), 1});
    while (blocks.size() >= 2 && blocks[blocks.size() - 2].value > blocks.back().value) {
      Block last = blocks.back();
      blocks.pop_back();
      Block& prev = blocks.back();
      prev.value = (prev.value * prev.weight + last.value * last.weight) / (prev.weight + last.weight);
      prev.weight += last.weight;
      prev.size += last.size;
    }
  }
  int i = lo;
  for (const Block& block : blocks)
    for (int k = 0; k < block.size; ++k) values[i++] = block.value;
}

}  // namespace

ceres::Solver::Summary crf_internal::SolveCurve(const std::vector<Observation>& observations, int num_samples,
                                                const std::vector<double>& weight, const std::vector<double>& counts,
                                                int lo, int hi, int anchor, const CrfCalibrationOptions& options,
                                                bool robust, double sparse_prior_ratio, std::vector<double>& g,
                                                std::vector<double>& log_irradiance) {
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::HuberLoss huber(options.robust_loss_scale);
  ceres::LossFunction* loss = robust ? &huber : nullptr;
  std::vector<double*> blocks;
  for (const Observation& obs : observations) {
    double mean_weight = 0.0;
    std::vector<double> fractions;
    blocks.assign(1, &log_irradiance[obs.sample]);
    for (const Term& term : obs.terms) {
      mean_weight += term.fraction * weight[term.level];
      fractions.push_back(term.fraction);
      blocks.push_back(&g[term.level]);
    }
    problem.AddResidualBlock(new CrfDataCost(std::sqrt(obs.members) * mean_weight, obs.log_exposure, fractions),
                             loss, blocks);
  }
  // The prior's strength is relative to a typical level's data, so it interpolates sparse levels and barely
  // moves well-sampled ones.
  const double typical = std::max(1.0, Median(std::vector<double>(counts.begin() + lo, counts.begin() + hi + 1)));
  for (int level = lo + 1; level < hi; ++level) {
    // Where the cross-validation chose it, a sparse level's prior is bounded by a multiple of the data around it,
    // so that the few observations there can bend the curve (SparseLevelModel::prior_ratio).
    double strength = typical;
    if (sparse_prior_ratio > 0) {
      const double local = (counts[level - 1] + counts[level] + counts[level + 1]) / 3.0;
      strength = std::min(typical, sparse_prior_ratio * std::max(1.0, local));
    }
    problem.AddResidualBlock(CrfSmoothnessCost::Create(std::sqrt(options.smoothness * strength) * weight[level]),
                             nullptr, &g[level - 1], &g[level], &g[level + 1]);
  }
  for (int level = lo; level <= hi; ++level)
    if (!problem.HasParameterBlock(&g[level])) problem.AddParameterBlock(&g[level], 1);
  problem.SetParameterBlockConstant(&g[anchor]);

  ceres::Solver::Options solver = options.solver;
  solver.num_threads = 1;  // channels run in parallel
  if (!robust) solver.initial_trust_region_radius = 1e12;  // linear: the first step is the Gauss-Newton solution
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (int s = 0; s < num_samples; ++s)
    if (problem.HasParameterBlock(&log_irradiance[s])) ordering->AddElementToGroup(&log_irradiance[s], 0);
  for (int level = lo; level <= hi; ++level) ordering->AddElementToGroup(&g[level], 1);
  solver.linear_solver_ordering = ordering;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  spdlog::debug("{}", summary.FullReport());
  return summary;
}

namespace {

// The observed level nearest the middle of [lo, hi]: g is held at 0 there, as U is known only up to scale.
int AnchorLevel(const std::vector<double>& counts, int lo, int hi) {
  int anchor = (lo + hi) / 2;
  for (int d = 0; d <= hi - lo; ++d) {
    if (anchor + d <= hi && counts[anchor + d] > 0) return anchor + d;
    if (anchor - d >= lo && counts[anchor - d] > 0) return anchor - d;
  }
  return anchor;
}

}  // namespace

std::vector<double> crf_internal::FitSampleCurve(const std::vector<PixelObservation>& sample_observations,
                                                 int num_samples, int lo, int hi, const CrfCalibrationOptions& options,
                                                 int max_iterations, double sparse_prior_ratio,
                                                 ceres::Solver::Summary* summary) {
  std::vector<Observation> observations;
  observations.reserve(sample_observations.size());
  std::vector<double> counts(kLevels, 0.0);
  for (const PixelObservation& obs : sample_observations) {
    observations.push_back({obs.sample, obs.log_exposure, 1.0, {{obs.level, 1.0}}});
    counts[obs.level] += 1.0;
  }
  const int anchor = AnchorLevel(counts, lo, hi);
  // Start: a linear response, irradiance from each pixel's observations.
  std::vector<double> g(kLevels, 0.0);
  for (int level = lo; level <= hi; ++level) g[level] = std::log((level + 0.5) / (anchor + 0.5));
  std::vector<double> log_irradiance(num_samples, 0.0), seen(num_samples, 0.0);
  for (const PixelObservation& obs : sample_observations) {
    log_irradiance[obs.sample] += g[obs.level] - obs.log_exposure;
    seen[obs.sample] += 1.0;
  }
  for (int i = 0; i < num_samples; ++i)
    if (seen[i] > 0) log_irradiance[i] /= seen[i];
  CrfCalibrationOptions capped = options;
  if (max_iterations > 0) capped.solver.max_num_iterations = max_iterations;
  const ceres::Solver::Summary result = SolveCurve(observations, num_samples, HatWeights(lo, hi), counts, lo, hi,
                                                   anchor, capped, /*robust=*/true, sparse_prior_ratio, g,
                                                   log_irradiance);
  if (summary) *summary = result;
  return g;
}

namespace {

ChannelFit FitChannel(const ChannelData& data, const std::vector<int>& pixels, const CrfCalibrationOptions& options,
                      const SparseLevelModel* previous_model) {
  const int lo = data.lo, hi = data.hi;
  ChannelFit fit;
  std::vector<double> weight = HatWeights(lo, hi);

  // Pass 1, Debevec-Malik on the stratified sample: one unknown log irradiance per sampled pixel.
  std::vector<PixelObservation> sample_observations;
  std::vector<double> counts(kLevels, 0.0);
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    for (std::size_t k = 0; k < data.images.size(); ++k) {
      const int level = data.Level(k, pixels[i]);
      if (level < 0) continue;
      sample_observations.push_back({static_cast<int>(i), level, data.log_exposures[k]});
      counts[level] += 1.0;
    }
  }
  const int observed_levels = static_cast<int>(std::count_if(counts.begin(), counts.end(), [](double n) { return n > 0; }));
  HDRSLAM_CHECK(observed_levels >= kMinObservedLevels,
                "crf: channel {} has unsaturated observations on only {} levels in [{}, {}] (need {}): is the "
                "channel blank, or is every image over- or underexposed in it?",
                ChannelName(data.channel), observed_levels, lo, hi, kMinObservedLevels);
  const int anchor = AnchorLevel(counts, lo, hi);
  const int num_samples = static_cast<int>(pixels.size());
  Timer timer;
  ceres::Solver::Summary summary;
  fit.g = FitSampleCurve(sample_observations, num_samples, lo, hi, options, 0, 0.0, &summary);
  fit.usable = summary.IsSolutionUsable();
  fit.report = summary.BriefReport();
  spdlog::debug("crf: channel {} pass 1 {:.3f} s", data.channel, timer.ElapsedSeconds());

  // The sparse levels' model, chosen on held-out pixels (a refit keeps the first fit's choice), blended into
  // pass 1 so that pass 2 groups the bright and dark pixels by a better irradiance.
  std::vector<double> level_counts(kLevels, 0.0);
  for (std::size_t k = 0; k < data.images.size(); ++k)
    for (int p = 0; p < static_cast<int>(data.images[k].total()); ++p)
      if (const int level = data.Level(k, p); level >= 0) level_counts[level] += 1.0;
  fit.model =
      ChooseSparseLevelModel(sample_observations, num_samples, lo, hi, fit.g, level_counts, options, previous_model);
  BlendSparseLevelModel(fit.model, level_counts, lo, hi, fit.g);
  spdlog::debug("crf: channel {} sparse-level model (order {}) {:.3f} s", data.channel, fit.model.order,
                timer.ElapsedSeconds());

  // Pass 2, every pixel: pixels of equal irradiance under the pass-1 curve form one sample each, so the fit
  // sees the whole stack at the cost of a few thousand unknowns.
  if (options.irradiance_groups > 0) {
    // Group means average the noise but not the quantisation: a level whose bin spans a wide range of log
    // exposure (the shoulder and toe of the curve) gets a weight inversely proportional to that width.
    std::vector<double> slope(kLevels, 0.0);
    for (int level = lo; level <= hi; ++level) {
      const int a = std::max(lo, level - 1), b = std::min(hi, level + 1);
      slope[level] = std::max(1e-9, (fit.g[b] - fit.g[a]) / std::max(1, b - a));
    }
    const double typical_slope = Median(std::vector<double>(slope.begin() + lo, slope.begin() + hi + 1));
    std::vector<double> outlier_threshold(kLevels, 0.0);
    for (int level = lo; level <= hi; ++level) {
      weight[level] *= std::min(1.0, typical_slope / slope[level]);
      outlier_threshold[level] = 3.0 * options.robust_loss_scale + slope[level];
    }
    const std::vector<double> pixel_log_irradiance = PixelLogIrradiance(data, fit.g, weight);
    fit.grouped_pixels = static_cast<int>(std::count_if(pixel_log_irradiance.begin(), pixel_log_irradiance.end(),
                                                        [](double e) { return std::isfinite(e); }));
    const GroupedFitInput input{data, pixel_log_irradiance, fit.g, weight, outlier_threshold, anchor};
    // The prior's bound at sparse levels, chosen on held-out pixels in this same pass (a refit keeps the first
    // fit's choice).
    // Sparse is judged on the observations pass 2 keeps (a group is dropped at an exposure where a member leaves
    // the valid range, so the top levels keep fewer than they have).
    GroupedFit grouped = FitGrouped(input, options, fit.model.prior_ratio);
    if (!previous_model && HasSparseLevels(grouped.counts, lo, hi, options)) {
      ChooseGroupedPriorRatio(input, options, fit.model);
      if (fit.model.prior_ratio > 0) grouped = FitGrouped(input, options, fit.model.prior_ratio);
    }
    fit.g = std::move(grouped.g);
    counts = std::move(grouped.counts);
    fit.usable = fit.usable && grouped.summary.IsSolutionUsable();
    fit.report = grouped.summary.BriefReport();
  }
  spdlog::debug("crf: channel {} pass 2 done {:.3f} s", data.channel, timer.ElapsedSeconds());
  BlendSparseLevelModel(fit.model, level_counts, lo, hi, fit.g);
  // Levels above the channel's highest observation (the range is the stack's, over all channels): a
  // continuation of the observed curve, not the prior's straight line in log U.
  fit.model.observed_max = HighestObservedLevel(counts, lo, hi);
  if (options.extend_unobserved_levels) ExtendBeyondObserved(counts, lo, hi, fit.g, fit.model);
  fit.counts.assign(kLevels, 0);
  for (int level = 0; level < kLevels; ++level) fit.counts[level] = static_cast<int>(std::lround(counts[level]));

  std::vector<double> monotone_weight(kLevels);
  for (int level = 0; level < kLevels; ++level) monotone_weight[level] = counts[level] + 1.0;
  MakeNonDecreasing(fit.g, monotone_weight, lo, hi);

  return fit;
}

// U = exp(g) on [lo, hi], normalised to 1 at hi; below lo a linear ramp to 0, above hi the last slope.
std::array<double, kLevels> ToTable(const std::vector<double>& g, int lo, int hi) {
  std::array<double, kLevels> table{};
  for (int level = lo; level <= hi; ++level) table[level] = std::exp(g[level] - g[hi]);
  for (int level = 0; level < lo; ++level) table[level] = table[lo] * level / lo;
  const double top_slope = hi > lo ? table[hi] - table[hi - 1] : 0.0;
  for (int level = hi + 1; level < kLevels; ++level) table[level] = table[hi] + (level - hi) * top_slope;
  return table;
}

// The three channels' fits on one sample.
std::array<ChannelFit, 3> FitChannels(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks,
                                      const std::vector<double>& log_exposures, const std::vector<int>& pixels, int lo,
                                      int hi, const CrfCalibrationOptions& options,
                                      const std::array<ChannelFit, 3>* previous = nullptr) {
  std::array<ChannelFit, 3> fits;
  Progress progress("fitting response (3 channels)", 3);
  const auto fit = [&](std::size_t c) {
    const ChannelData data{images, masks, log_exposures, static_cast<int>(c), lo, hi};
    fits[c] = FitChannel(data, pixels, options, previous ? &(*previous)[c].model : nullptr);
    progress.Step();
  };
  // One thread per channel unless told to use fewer: three equal tasks on two cores finish sooner
  // interleaved than as two rounds.
  if (options.num_threads > 0 && options.num_threads < 3)
    ParallelFor(0, 3, fit, options.num_threads);
  else
    ParallelTasks(3, fit);
  progress.Done();
  return fits;
}

std::array<std::vector<double>, 3> Curves(const std::array<ChannelFit, 3>& fits) {
  return {fits[0].g, fits[1].g, fits[2].g};
}

bool Usable(const std::array<ChannelFit, 3>& fits) { return fits[0].usable && fits[1].usable && fits[2].usable; }

}  // namespace

ceres::Solver::Options CrfCalibrationOptions::DefaultSolverOptions() {
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_SCHUR;  // pixels are eliminated; the reduced system is the curve
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-7;
  solver.logging_type = ceres::SILENT;
  return solver;
}

bool CrfCalibrationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, valid_min, -1, 254, "-1 = auto");
  HDRSLAM_CHECK(valid_max == -1 || (valid_max >= 1 && valid_max <= 255),
                "CrfCalibrationOptions.valid_max = {} must be -1 (auto) or lie in [1, 255]", valid_max);
  HDRSLAM_CHECK(valid_min < 0 || valid_max < 0 || valid_max - valid_min >= 8,
                "CrfCalibrationOptions.valid_max = {} must be >= valid_min = {} + 8 (a range of at least 8 levels)",
                valid_max, valid_min);
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, monotonicity_tolerance, -1, 255, "-1 = off");
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, saturation_dilation_px, 0, 50);
  HDRSLAM_CHECK_OPTION_GE(CrfCalibrationOptions, samples_per_level, 1);
  HDRSLAM_CHECK_OPTION_GE(CrfCalibrationOptions, max_pixels, 10);
  HDRSLAM_CHECK_OPTION_GE(CrfCalibrationOptions, min_samples_per_level, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(CrfCalibrationOptions, smoothness, 0);
  HDRSLAM_CHECK_OPTION_GE(CrfCalibrationOptions, irradiance_groups, 0);
  HDRSLAM_CHECK_OPTION_GT(CrfCalibrationOptions, max_residual_rms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(CrfCalibrationOptions, inlier_sigmas, 0);
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, min_inlier_fraction, 0, 1);
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, constant_tolerance, -1, 255, "-1 = off");
  HDRSLAM_CHECK_OPTION_GT(CrfCalibrationOptions, robust_loss_scale, 0);
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, polynomial_min_order, 1, 12);
  HDRSLAM_CHECK_OPTION_IN(CrfCalibrationOptions, polynomial_max_order, polynomial_min_order, 12);
  for (double n0 : blend_counts)
    HDRSLAM_CHECK(std::isfinite(n0) && n0 > 0, "CrfCalibrationOptions.blend_counts: {} must be finite and > 0", n0);
  HDRSLAM_CHECK(cross_validation_folds == 0 || (cross_validation_folds >= 2 && cross_validation_folds <= 20),
                "CrfCalibrationOptions.cross_validation_folds = {} must be 0 (off) or lie in [2, 20]",
                cross_validation_folds);
  HDRSLAM_CHECK_OPTION_GE(CrfCalibrationOptions, cross_validation_iterations, 1);
  HDRSLAM_CHECK(prior_cross_validation_folds == 0 || (prior_cross_validation_folds >= 2 && prior_cross_validation_folds <= 20),
                "CrfCalibrationOptions.prior_cross_validation_folds = {} must be 0 (off) or lie in [2, 20]",
                prior_cross_validation_folds);
  for (double ratio : sparse_prior_ratios)
    HDRSLAM_CHECK(std::isfinite(ratio) && ratio > 0,
                  "CrfCalibrationOptions.sparse_prior_ratios: {} must be finite and > 0", ratio);
  std::string why;
  HDRSLAM_CHECK(solver.IsValid(&why), "CrfCalibrationOptions.solver: invalid Ceres solver options: {}", why);
  return true;
}

CrfCalibrationResult CalibrateCrf(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const CrfCalibrationOptions& options) {
  options.Check();
  Timer timer;
  HDRSLAM_CHECK(images.size() == exposures_ms.size(), "crf: {} images but {} exposure times", images.size(),
                exposures_ms.size());
  std::set<double> distinct;
  for (std::size_t k = 0; k < images.size(); ++k) {
    HDRSLAM_CHECK(images[k].type() == CV_8UC3, "crf: image {} is not 8-bit RGB", k);
    HDRSLAM_CHECK(images[k].size() == images[0].size(), "crf: image {} is {}x{}, the first is {}x{}", k,
                  images[k].cols, images[k].rows, images[0].cols, images[0].rows);
    HDRSLAM_CHECK(images[k].isContinuous(), "crf: image {} is not contiguous", k);
    HDRSLAM_CHECK(exposures_ms[k] > 0 && std::isfinite(exposures_ms[k]), "crf: exposure {} of image {} is not > 0",
                  exposures_ms[k], k);
    distinct.insert(exposures_ms[k]);
  }
  HDRSLAM_CHECK(distinct.size() >= 3, "crf: need at least 3 distinct exposure times, got {}", distinct.size());

  const auto [lo, hi] = DetectValidRange(images, options);
  HDRSLAM_CHECK(hi - lo >= 8,
                "crf: no unsaturated level range: valid levels [{}, {}] (is every image over- or underexposed?)", lo,
                hi);
  spdlog::info("crf: {} images {}x{}, valid levels [{}, {}]", images.size(), images[0].cols, images[0].rows, lo, hi);

  std::vector<double> log_exposures;
  for (double t : exposures_ms) log_exposures.push_back(std::log(t));
  CrfCalibrationResult result;

  // What the acceptance judges: every observation in range and away from saturation, outside constant regions.
  std::vector<cv::Mat> observable = SaturationMasks(images, hi, options.saturation_dilation_px);
  if (options.admit_cross_saturated) {
    result.cross_saturated_admitted =
        AdmitCrossSaturated(images, observable, lo, hi, options.saturation_dilation_px, options);
    spdlog::debug("crf: observations admitted at sparse levels although another channel is overexposed: R {} G {} "
                  "B {}",
                  result.cross_saturated_admitted[0], result.cross_saturated_admitted[1],
                  result.cross_saturated_admitted[2]);
  }
  const cv::Mat constant = ConstantPixels(images, exposures_ms, options.constant_tolerance);
  MaskPixels(observable, constant);
  result.constant_fraction = static_cast<double>(cv::countNonZero(constant)) / static_cast<double>(constant.total());
  if (result.constant_fraction > 0)
    spdlog::info("crf: {:.1f}% of the pixels are constant across the stack (fill, clipped borders): excluded",
                 100.0 * result.constant_fraction);
  // What the fit uses: those, less the observations that contradict the exposure order.
  std::vector<cv::Mat> masks(observable.size());
  for (std::size_t k = 0; k < masks.size(); ++k) masks[k] = observable[k].clone();
  AddMonotonicityOutliers(masks, images, exposures_ms, options.monotonicity_tolerance);
  spdlog::debug("crf: masks after {:.3f} s", timer.ElapsedSeconds());
  std::vector<int> pixels = SamplePixels(images, masks, lo, hi, options);
  spdlog::debug("crf: sampled {} pixels after {:.3f} s", pixels.size(), timer.ElapsedSeconds());
  if (pixels.empty() && result.constant_fraction > 0) {
    // Nothing varies with the exposure (the same image at every exposure time): a failure of the stack.
    result.ok = false;
    result.message = fmt::format(
        "the images do not fit the model: {:.1f}% of the pixels are constant across the stack although the "
        "exposure varies {:.0f}x, and no other pixel has an unsaturated observation (the same image at every "
        "exposure time?)",
        100.0 * result.constant_fraction,
        *std::max_element(exposures_ms.begin(), exposures_ms.end()) /
            *std::min_element(exposures_ms.begin(), exposures_ms.end()));
    result.num_images = static_cast<int>(images.size());
    result.seconds = timer.ElapsedSeconds();
    return result;
  }
  HDRSLAM_CHECK(!pixels.empty(), "crf: no pixel has an unsaturated observation in [{}, {}]", lo, hi);

  std::array<ChannelFit, 3> fits = FitChannels(images, masks, log_exposures, pixels, lo, hi, options);
  Acceptance acceptance = Evaluate(images, observable, log_exposures, Curves(fits), lo, hi, options.inlier_sigmas);
  // Refit without the outlier observations: Huber bounds an outlier's pull in pass 1, but not how many there are
  // on a sparse level, and pass 2's gate is centred on pass 1's curve.
  if (options.refit_without_outliers && Usable(fits) && cv::countNonZero(acceptance.outlier_pixels) > 0) {
    for (std::size_t k = 0; k < masks.size(); ++k) masks[k] |= acceptance.outliers[k];
    std::vector<int> refit_pixels = SamplePixels(images, masks, lo, hi, options);
    if (!refit_pixels.empty()) {
      pixels = std::move(refit_pixels);
      fits = FitChannels(images, masks, log_exposures, pixels, lo, hi, options, &fits);
      acceptance = Evaluate(images, observable, log_exposures, Curves(fits), lo, hi, options.inlier_sigmas);
      result.refitted = true;
    }
  }
  spdlog::debug("crf: fitted and evaluated after {:.3f} s", timer.ElapsedSeconds());

  InverseResponse::Table table{};
  for (int c = 0; c < 3; ++c) {
    table[c] = ToTable(fits[c].g, lo, hi);
    result.samples_per_level[c] = fits[c].counts;
    result.solver_report[c] = fits[c].report;
    result.sparse_model[c] = fits[c].model;
    for (int level = lo; level <= hi; ++level)
      if (fits[c].counts[level] < options.min_samples_per_level) result.sparse_levels[c].push_back(level);
    if (!result.sparse_levels[c].empty())
      spdlog::warn("crf: channel {}: {} valid levels have fewer than {} samples (first: {}); {}", ChannelName(c),
                   result.sparse_levels[c].size(), options.min_samples_per_level, result.sparse_levels[c].front(),
                   fits[c].model.order > 0
                       ? fmt::format("a polynomial of order {} carries {} levels (chosen on held-out pixels)",
                                     fits[c].model.order, fits[c].model.carried_levels.size())
                       : fits[c].model.prior_ratio > 0
                             ? fmt::format("the smoothness prior, bounded at {:g}x their data (chosen on held-out "
                                           "pixels), interpolates them",
                                           fits[c].model.prior_ratio)
                             : std::string("the smoothness prior interpolates them"));
  }
  // A curve the fit left flat (U equal at both ends) is a failure of the stack, not an exception.
  const std::string problem = InverseResponse::Validate(table, lo, hi);
  if (problem.empty()) result.response = InverseResponse(table, lo, hi);
  result.residual_rms = acceptance.residual_rms;
  result.inlier_rms = acceptance.inlier_rms;
  result.inlier_fraction = acceptance.inlier_fraction;
  result.robust_sigma = acceptance.robust_sigma;
  result.outliers_per_image = acceptance.outliers_per_image;
  result.outliers_per_quadrant = acceptance.outliers_per_quadrant;
  result.outlier_mask = acceptance.outlier_pixels;
  // Expected failures are results, not exceptions: the tool reports them and writes nothing.
  const char* const kAdvice =
      "is the scene static, the camera fixed, and did only the exposure time change between images?";
  if (!problem.empty()) {
    result.ok = false;
    result.message =
        fmt::format("the images do not fit the model (the fitted response is invalid: {}): {}", problem, kAdvice);
  }
  for (int c = 0; c < 3 && result.ok; ++c) {
    if (!fits[c].usable) {
      result.ok = false;
      result.message = fmt::format("channel {}: the solver found no usable solution ({})", ChannelName(c),
                                   fits[c].report);
    } else if (result.inlier_fraction[c] < options.min_inlier_fraction) {
      result.ok = false;
      result.message = fmt::format(
          "channel {}: the images do not fit the model (only {:.1f}% of the observations are inliers, minimum "
          "{:.1f}%; inlier residual RMS {:.3f} log units): {}",
          ChannelName(c), 100.0 * result.inlier_fraction[c], 100.0 * options.min_inlier_fraction, result.inlier_rms[c],
          kAdvice);
    } else if (result.inlier_rms[c] > options.max_residual_rms) {
      result.ok = false;
      result.message = fmt::format(
          "channel {}: the images do not fit the model (inlier residual RMS {:.3f} > {:.3f} log units, {:.1f}% "
          "inliers): {}",
          ChannelName(c), result.inlier_rms[c], options.max_residual_rms, 100.0 * result.inlier_fraction[c], kAdvice);
    }
  }
  result.num_pixels = static_cast<int>(pixels.size());
  result.num_grouped_pixels = std::max({fits[0].grouped_pixels, fits[1].grouped_pixels, fits[2].grouped_pixels});
  result.num_images = static_cast<int>(images.size());
  result.seconds = timer.ElapsedSeconds();
  return result;
}


std::string CrfCalibrationResult::BriefReport(bool with_seconds) const {
  const std::string sparse = crf_internal::SparseModelReport(sparse_model);
  return fmt::format(
      "CRF fit: {} images, {} sampled + {} grouped pixels, levels [{}, {}], inliers R {:.1f}% G "
      "{:.1f}% B {:.1f}%, inlier residual RMS (log) R {:.4f} G {:.4f} B {:.4f} (all observations R "
      "{:.4f} G {:.4f} B {:.4f}), {:.1f}% of the pixels constant and excluded{}{}{}",
      num_images, num_pixels, num_grouped_pixels, response.valid_min(), response.valid_max(),
      100.0 * inlier_fraction[0], 100.0 * inlier_fraction[1], 100.0 * inlier_fraction[2], inlier_rms[0], inlier_rms[1],
      inlier_rms[2], residual_rms[0], residual_rms[1], residual_rms[2], 100.0 * constant_fraction,
      refitted ? ", refitted without the outliers" : "", sparse.empty() ? sparse : ", sparse levels " + sparse,
      with_seconds ? fmt::format(", {:.2f} s", seconds) : std::string());
}

namespace {
constexpr const char* kQuadrantNames[4] = {"top-left", "top-right", "bottom-left", "bottom-right"};
}  // namespace

std::string CrfCalibrationResult::OutlierReport() const {
  const double flagged =
      outlier_mask.empty() ? 0.0 : static_cast<double>(cv::countNonZero(outlier_mask)) / outlier_mask.total();
  if (outliers_per_image.empty() || flagged == 0.0) return "outliers: none";
  const auto image = std::max_element(outliers_per_image.begin(), outliers_per_image.end());
  const auto quadrant = std::max_element(outliers_per_quadrant.begin(), outliers_per_quadrant.end());
  std::string text = fmt::format(
      "outliers: {:.2f}% of the pixels have one; most in image {} ({:.2f}% of its observations; median over the "
      "images {:.2f}%), and in the {} quadrant ({:.2f}% of its pixels)",
      100.0 * flagged, image - outliers_per_image.begin(), 100.0 * *image, 100.0 * Median(outliers_per_image),
      kQuadrantNames[quadrant - outliers_per_quadrant.begin()], 100.0 * *quadrant);
  // The bounding box of the flagged pixels, when they gather in one part of the image (a moving object).
  const cv::Rect box = cv::boundingRect(outlier_mask);
  if (box.area() < 0.5 * outlier_mask.total())
    text += fmt::format("; all within x {}..{}, y {}..{}", box.x, box.x + box.width - 1, box.y, box.y + box.height - 1);
  return text;
}

nlohmann::json CrfCalibrationResult::ToJson() const {
  nlohmann::json json;
  json["valid_range"] = {response.valid_min(), response.valid_max()};
  json["num_images"] = num_images;
  json["num_sampled_pixels"] = num_pixels;
  json["num_grouped_pixels"] = num_grouped_pixels;
  json["seconds"] = seconds;
  json["constant_pixel_fraction"] = constant_fraction;
  json["outlier_pixel_fraction"] =
      outlier_mask.empty() ? 0.0 : static_cast<double>(cv::countNonZero(outlier_mask)) / outlier_mask.total();
  json["outliers_per_image"] = outliers_per_image;
  for (int q = 0; q < 4; ++q) json["outliers_per_quadrant"][kQuadrantNames[q]] = outliers_per_quadrant[q];
  json["refitted_without_outliers"] = refitted;
  json["cross_saturated_admitted"] = cross_saturated_admitted;
  for (int c = 0; c < 3; ++c) {
    nlohmann::json channel;
    channel["samples_per_level"] = samples_per_level[c];
    channel["levels_with_too_few_samples"] = sparse_levels[c];
    channel["residual_rms_log"] = residual_rms[c];
    channel["inlier_residual_rms_log"] = inlier_rms[c];
    channel["inlier_fraction"] = inlier_fraction[c];
    channel["robust_sigma_log"] = robust_sigma[c];
    channel["ceres_summary"] = solver_report[c];
    const SparseLevelModel& model = sparse_model[c];
    channel["sparse_level_model"] = {{"polynomial_order", model.order},
                                     {"blend_count", model.blend_count},
                                     {"sparse_prior_ratio", model.prior_ratio},
                                     {"coefficients", model.coefficients},
                                     {"carried_levels", model.carried_levels},
                                     {"held_out_error_log", model.held_out_error},
                                     {"held_out_error_prior_only_log", model.held_out_error_prior_only},
                                     {"held_out_observations", model.held_out_observations},
                                     {"prior_held_out_error_log", model.prior_held_out_error},
                                     {"prior_held_out_error_usual_log", model.prior_held_out_error_usual},
                                     {"prior_held_out_pixels", model.prior_held_out_pixels},
                                     {"observed_max", model.observed_max},
                                     {"extrapolation_order", model.extrapolation_order},
                                     {"extrapolation_held_out_error_log", model.extrapolation_held_out_error}};
    json["channels"][ChannelName(c)] = channel;
  }
  return json;
}

cv::Mat RenderResponsePlot(const InverseResponse& response, const InverseResponse* reference,
                           const std::string& reference_label) {
  PlotPanel linear{"Inverse response U(I), linear", "pixel level I", "U (1 at top valid level)", false, {}};
  PlotPanel log{"Inverse response U(I), log axis", "pixel level I", "U", true, {}};
  PlotPanel difference{"Difference to " + reference_label, "pixel level I", "% of U range", false, {}};
  const int lo = response.valid_min(), hi = response.valid_max();
  std::vector<PlotSeries> references;
  for (int c = 0; c < 3; ++c) {
    PlotSeries series{std::string(ChannelName(c)), {}, {}, ChannelColour(c)};
    for (int level = lo; level <= hi; ++level) {
      series.x.push_back(level);
      series.y.push_back(response(c, level));
    }
    linear.series.push_back(series);
    log.series.push_back(series);
    if (!reference) continue;
    // Scale the reference onto this curve (least squares), as a CRF is known only up to scale.
    double cross = 0.0, norm = 0.0;
    for (int level = lo; level <= hi; ++level) {
      cross += (*reference)(c, level) * response(c, level);
      norm += (*reference)(c, level) * (*reference)(c, level);
    }
    const double scale = norm > 0 ? cross / norm : 1.0;
    PlotSeries ref{c == 0 ? reference_label + " (dashed)" : std::string(), {}, {}, cv::Scalar(20, 20, 20), true, 1};
    PlotSeries diff{std::string(ChannelName(c)), {}, {}, ChannelColour(c)};
    const double range = response(c, hi) - response(c, lo);
    for (int level = lo; level <= hi; ++level) {
      ref.x.push_back(level);
      ref.y.push_back(scale * (*reference)(c, level));
      diff.x.push_back(level);
      diff.y.push_back(100.0 * (response(c, level) - scale * (*reference)(c, level)) / range);
    }
    references.push_back(ref);
    difference.series.push_back(diff);
  }
  // References last, so the dashed curves stay visible on top.
  for (const auto& ref : references) {
    linear.series.push_back(ref);
    log.series.push_back(ref);
  }
  if (!reference) return RenderPlot({linear, log});
  return RenderPlot({linear, log, difference});
}

std::vector<cv::Mat> LoadStackImages(const ExposureStack& stack) {
  HDRSLAM_CHECK(!stack.images.empty(), "{}: the exposure stack is empty", stack.source.string());
  std::set<double> distinct;
  for (const StackImage& image : stack.images) {
    if (!(image.exposure_ms > 0))
      ThrowFileError(stack.source, image.line, fmt::format("exposure time {} ms is not > 0", image.exposure_ms));
    distinct.insert(image.exposure_ms);
  }
  if (distinct.size() < 3)
    ThrowFileError(stack.source, fmt::format("need at least 3 distinct exposure times, found {}", distinct.size()));
  // Every image the first one's size, compared with the headers before any pixel is decoded.
  const ImageInfo first = ReadImageInfo(stack.images[0].path);
  const cv::Size size(first.width, first.height);
  std::vector<cv::Mat> images(stack.images.size());
  Progress progress("reading stack", images.size());
  // An image of a list file is named with its line there: "list.txt:LINE: IMAGE: message".
  const auto fail = [&](const StackImage& image, const std::string& message) {
    if (image.line > 0) ThrowFileError(stack.source, image.line, message);
    throw Error(message);
  };
  ParallelFor(0, images.size(), [&](std::size_t k) {
    try {
      cv::Size found;
      images[k] = ReadRgb8OfSize(stack.images[k].path, size, &found);
      if (images[k].empty())
        ThrowFileError(stack.images[k].path, fmt::format("image is {}x{}, but {} is {}x{}", found.width,
                                                         found.height, stack.images[0].path.filename().string(),
                                                         size.width, size.height));
    } catch (const Error& e) {
      fail(stack.images[k], e.what());
    }
    progress.Step();
  });
  progress.Done();
  return images;
}

}  // namespace hdrslam
