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
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/plot.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {

constexpr int kLevels = InverseResponse::kLevels;
constexpr int kMinObservedLevels = 8;  // fewer observed levels per channel cannot define a curve

// One residual: sample `sample` (a pixel, or a group of pixels of equal irradiance) seen at one exposure,
// its members on `terms` levels (fractions sum to 1).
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

struct ChannelFit {
  std::vector<double> g;  // log inverse response, valid levels only meaningful
  std::vector<int> counts;
  int grouped_pixels = 0;
  double residual_rms = 0.0;
  std::string report;
  bool usable = true;  // Ceres returned a usable solution in every pass
};

// A clip level is one where pixels pile up: many more than on the few levels next to it.
bool IsPileUp(const std::array<std::int64_t, kLevels>& histogram, int level, int direction) {
  std::int64_t neighbours = 0;
  for (int k = 1; k <= 4; ++k) neighbours += histogram[std::clamp(level - direction * k, 0, kLevels - 1)];
  return histogram[level] > 0 && histogram[level] > 2 * (neighbours / 4 + 1);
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

// Per image, a bit per channel (1 << c) marking observations not to use: every channel of a pixel that is
// overexposed in any channel or within the dilation radius of one (blooming), and any channel whose level
// contradicts the neighbouring exposures. A static scene's level never falls as the exposure grows, so a
// level more than `tolerance` below the next shorter exposure's, or above the next longer one's, is an
// outlier (a moving object, a glitch); both sides of the contradiction are dropped.
std::vector<cv::Mat> ObservationMasks(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                      int valid_max, int dilation_px, int tolerance) {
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
  if (tolerance < 0) return masks;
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
  return masks;
}

// Stratified sampling: walk the pixels in a seeded random order and keep a pixel when one of its valid
// observations falls on a level (of any channel) that still has fewer than the target count.
std::vector<int> SamplePixels(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& masks, int lo,
                              int hi, const CrfCalibrationOptions& options) {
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

// Debevec's hat weight over [lo, hi], floored so the end levels still count.
std::vector<double> HatWeights(int lo, int hi) {
  std::vector<double> weight(kLevels, 0.0);
  const double half = 0.5 * (hi - lo) + 1.0;
  for (int level = lo; level <= hi; ++level)
    weight[level] = std::max(0.05, std::min(level - lo + 1, hi - level + 1) / half);
  return weight;
}

// One Ceres solve of the Debevec-Malik problem for one channel: samples are eliminated (Schur), the reduced
// system is the curve g. g(anchor) is held at its value, as the response is known only up to scale.
// robust: Huber loss on each residual; otherwise the problem is linear least squares (one Gauss-Newton step).
ceres::Solver::Summary Solve(const std::vector<Observation>& observations, int num_samples,
                             const std::vector<double>& weight, const std::vector<double>& counts, int lo, int hi,
                             int anchor, const CrfCalibrationOptions& options, bool robust, std::vector<double>& g,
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
  std::vector<double> sampled(counts.begin() + lo, counts.begin() + hi + 1);
  std::nth_element(sampled.begin(), sampled.begin() + sampled.size() / 2, sampled.end());
  const double typical = std::max(1.0, sampled[sampled.size() / 2]);
  for (int level = lo + 1; level < hi; ++level) {
    problem.AddResidualBlock(CrfSmoothnessCost::Create(std::sqrt(options.smoothness * typical) * weight[level]),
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

// Everything one channel's fit reads: the stack, masks and valid range.
struct ChannelData {
  const std::vector<cv::Mat>& images;
  const std::vector<cv::Mat>& masks;
  const std::vector<double>& log_exposures;
  int channel, lo, hi;

  int Level(std::size_t image, int pixel) const {
    if (masks[image].ptr<std::uint8_t>()[pixel] >> channel & 1) return -1;
    const int level = images[image].ptr<cv::Vec3b>()[pixel][channel];
    return (level < lo || level > hi) ? -1 : level;
  }
};

// Log irradiance of every pixel under curve g (weighted mean over its valid observations); NaN if none.
std::vector<double> PixelLogIrradiance(const ChannelData& data, const std::vector<double>& g,
                                       const std::vector<double>& weight) {
  const int num_pixels = data.images[0].rows * data.images[0].cols;
  std::vector<double> sum(num_pixels, 0.0), total(num_pixels, 0.0);
  for (std::size_t k = 0; k < data.images.size(); ++k) {
    for (int p = 0; p < num_pixels; ++p) {
      const int level = data.Level(k, p);
      if (level < 0) continue;
      sum[p] += weight[level] * (g[level] - data.log_exposures[k]);
      total[p] += weight[level];
    }
  }
  for (int p = 0; p < num_pixels; ++p) sum[p] = total[p] > 0 ? sum[p] / total[p] : std::nan("");
  return sum;
}

// Groups all pixels into `num_groups` bins of equal log irradiance and returns one observation per group and
// image, on the levels its members hit there. A member observation whose residual under the pass-1 curve g
// exceeds outlier_threshold[level] is left out (the squared loss of pass 2 is not robust by itself).
std::vector<Observation> GroupObservations(const ChannelData& data, const std::vector<double>& log_irradiance,
                                           const std::vector<double>& g,
                                           const std::vector<double>& outlier_threshold, int num_groups,
                                           std::vector<double>& group_log_irradiance) {
  double lowest = std::numeric_limits<double>::infinity(), highest = -lowest;
  for (double e : log_irradiance)
    if (std::isfinite(e)) lowest = std::min(lowest, e), highest = std::max(highest, e);
  const double width = std::max(1e-9, (highest - lowest) / num_groups);
  std::vector<std::vector<int>> members(num_groups);
  for (int p = 0; p < static_cast<int>(log_irradiance.size()); ++p) {
    if (!std::isfinite(log_irradiance[p])) continue;
    members[std::min(num_groups - 1, static_cast<int>((log_irradiance[p] - lowest) / width))].push_back(p);
  }
  std::vector<Observation> observations;
  std::array<int, kLevels> histogram{};
  std::vector<int> touched;
  for (const auto& group : members) {
    if (group.empty()) continue;
    const int sample = static_cast<int>(group_log_irradiance.size());
    double mean = 0.0;
    for (int p : group) mean += log_irradiance[p];
    group_log_irradiance.push_back(mean / group.size());
    for (std::size_t k = 0; k < data.images.size(); ++k) {
      // All or nothing: if any member left the valid range at this exposure, the rest would be the members of
      // lower (or higher) irradiance, and their mean would no longer match the group's. Members excluded
      // only by the blooming mask are dropped individually.
      int valid = 0;
      bool censored = false;
      for (int p : group) {
        const int own = data.images[k].ptr<cv::Vec3b>()[p][data.channel];
        if (own < data.lo || own > data.hi) {
          censored = true;
          break;
        }
        const int level = data.Level(k, p);
        if (level < 0) continue;
        if (std::abs(log_irradiance[p] + data.log_exposures[k] - g[level]) > outlier_threshold[level]) continue;
        if (histogram[level]++ == 0) touched.push_back(level);
        ++valid;
      }
      if (censored || valid == 0) {
        for (int level : touched) histogram[level] = 0;
        touched.clear();
        continue;
      }
      Observation obs{sample, data.log_exposures[k], static_cast<double>(valid), {}};
      std::sort(touched.begin(), touched.end());
      for (int level : touched) {
        obs.terms.push_back({level, static_cast<double>(histogram[level]) / valid});
        histogram[level] = 0;
      }
      touched.clear();
      observations.push_back(std::move(obs));
    }
  }
  return observations;
}

ChannelFit FitChannel(const ChannelData& data, const std::vector<int>& pixels, const CrfCalibrationOptions& options) {
  const int lo = data.lo, hi = data.hi;
  ChannelFit fit;
  std::vector<double> weight = HatWeights(lo, hi);

  // Pass 1, Debevec-Malik on the stratified sample: one unknown log irradiance per sampled pixel.
  std::vector<Observation> observations;
  std::vector<double> counts(kLevels, 0.0);
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    for (std::size_t k = 0; k < data.images.size(); ++k) {
      const int level = data.Level(k, pixels[i]);
      if (level < 0) continue;
      observations.push_back({static_cast<int>(i), data.log_exposures[k], 1.0, {{level, 1.0}}});
      counts[level] += 1.0;
    }
  }
  const int observed_levels = static_cast<int>(std::count_if(counts.begin(), counts.end(), [](double n) { return n > 0; }));
  HDRSLAM_CHECK(observed_levels >= kMinObservedLevels,
                "crf: channel {} has unsaturated observations on only {} levels in [{}, {}] (need {}): is the "
                "channel blank, or is every image over- or underexposed in it?",
                ChannelName(data.channel), observed_levels, lo, hi, kMinObservedLevels);
  int anchor = (lo + hi) / 2;
  for (int d = 0; d <= hi - lo; ++d) {
    if (anchor + d <= hi && counts[anchor + d] > 0) { anchor += d; break; }
    if (anchor - d >= lo && counts[anchor - d] > 0) { anchor -= d; break; }
  }
  // Start: a linear response, irradiance from each pixel's observations.
  fit.g.assign(kLevels, 0.0);
  for (int level = lo; level <= hi; ++level) fit.g[level] = std::log((level + 0.5) / (anchor + 0.5));
  std::vector<double> log_irradiance(pixels.size(), 0.0), seen(pixels.size(), 0.0);
  for (const Observation& obs : observations) {
    log_irradiance[obs.sample] += fit.g[obs.terms[0].level] - obs.log_exposure;
    seen[obs.sample] += 1.0;
  }
  for (std::size_t i = 0; i < pixels.size(); ++i)
    if (seen[i] > 0) log_irradiance[i] /= seen[i];
  Timer timer;
  ceres::Solver::Summary summary = Solve(observations, static_cast<int>(pixels.size()), weight, counts, lo, hi,
                                         anchor, options, /*robust=*/true, fit.g, log_irradiance);
  fit.usable = summary.IsSolutionUsable();
  fit.report = summary.BriefReport();
  spdlog::debug("crf: channel {} pass 1 {:.3f} s", data.channel, timer.ElapsedSeconds());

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
    std::vector<double> sorted(slope.begin() + lo, slope.begin() + hi + 1);
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double typical_slope = sorted[sorted.size() / 2];
    std::vector<double> outlier_threshold(kLevels, 0.0);
    for (int level = lo; level <= hi; ++level) {
      weight[level] *= std::min(1.0, typical_slope / slope[level]);
      outlier_threshold[level] = 3.0 * options.robust_loss_scale + slope[level];
    }
    std::vector<double> group_log_irradiance;
    const std::vector<double> pixel_log_irradiance = PixelLogIrradiance(data, fit.g, weight);
    fit.grouped_pixels = static_cast<int>(std::count_if(pixel_log_irradiance.begin(), pixel_log_irradiance.end(),
                                                        [](double e) { return std::isfinite(e); }));
    observations = GroupObservations(data, pixel_log_irradiance, fit.g, outlier_threshold,
                                     options.irradiance_groups, group_log_irradiance);
    std::fill(counts.begin(), counts.end(), 0.0);
    for (const Observation& obs : observations)
      for (const Term& term : obs.terms) counts[term.level] += obs.members * term.fraction;
    summary = Solve(observations, static_cast<int>(group_log_irradiance.size()), weight, counts, lo, hi, anchor,
                    options, /*robust=*/false, fit.g, group_log_irradiance);
    fit.usable = fit.usable && summary.IsSolutionUsable();
    fit.report = summary.BriefReport();
  }
  spdlog::debug("crf: channel {} pass 2 done {:.3f} s", data.channel, timer.ElapsedSeconds());
  fit.counts.assign(kLevels, 0);
  for (int level = 0; level < kLevels; ++level) fit.counts[level] = static_cast<int>(std::lround(counts[level]));

  std::vector<double> monotone_weight(kLevels);
  for (int level = 0; level < kLevels; ++level) monotone_weight[level] = counts[level] + 1.0;
  MakeNonDecreasing(fit.g, monotone_weight, lo, hi);

  // Per-pixel residual RMS under the final curve.
  const std::vector<double> final_log_irradiance = PixelLogIrradiance(data, fit.g, weight);
  double sum = 0.0, n = 0.0;
  const int num_pixels = data.images[0].rows * data.images[0].cols;
  for (std::size_t k = 0; k < data.images.size(); ++k) {
    for (int p = 0; p < num_pixels; p += 7) {  // every 7th pixel is plenty for a summary figure
      const int level = data.Level(k, p);
      if (level < 0 || !std::isfinite(final_log_irradiance[p])) continue;
      const double r = final_log_irradiance[p] + data.log_exposures[k] - fit.g[level];
      sum += r * r;
      n += 1.0;
    }
  }
  fit.residual_rms = n > 0 ? std::sqrt(sum / n) : 0.0;
  spdlog::debug("crf: channel {} residuals done {:.3f} s", data.channel, timer.ElapsedSeconds());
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
  HDRSLAM_CHECK_OPTION_GT(CrfCalibrationOptions, robust_loss_scale, 0);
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

  const auto masks =
      ObservationMasks(images, exposures_ms, hi, options.saturation_dilation_px, options.monotonicity_tolerance);
  spdlog::debug("crf: masks after {:.3f} s", timer.ElapsedSeconds());
  const std::vector<int> pixels = SamplePixels(images, masks, lo, hi, options);
  spdlog::debug("crf: sampled {} pixels after {:.3f} s", pixels.size(), timer.ElapsedSeconds());
  HDRSLAM_CHECK(!pixels.empty(), "crf: no pixel has an unsaturated observation in [{}, {}]", lo, hi);

  std::vector<double> log_exposures;
  for (double t : exposures_ms) log_exposures.push_back(std::log(t));

  CrfCalibrationResult result;
  std::array<ChannelFit, 3> fits;
  Progress progress("fitting response (3 channels)", 3);
  const auto fit = [&](std::size_t c) {
    const ChannelData data{images, masks, log_exposures, static_cast<int>(c), lo, hi};
    fits[c] = FitChannel(data, pixels, options);
    progress.Step();
  };
  // One thread per channel unless told to use fewer: three equal tasks on two cores finish sooner
  // interleaved than as two rounds.
  if (options.num_threads > 0 && options.num_threads < 3) ParallelFor(0, 3, fit, options.num_threads);
  else ParallelTasks(3, fit);
  progress.Done();

  InverseResponse::Table table{};
  for (int c = 0; c < 3; ++c) {
    table[c] = ToTable(fits[c].g, lo, hi);
    result.samples_per_level[c] = fits[c].counts;
    result.residual_rms[c] = fits[c].residual_rms;
    result.solver_report[c] = fits[c].report;
    for (int level = lo; level <= hi; ++level)
      if (fits[c].counts[level] < options.min_samples_per_level) result.sparse_levels[c].push_back(level);
    if (!result.sparse_levels[c].empty())
      spdlog::warn("crf: channel {}: {} valid levels have fewer than {} samples (first: {}); the smoothness prior "
                   "interpolates them",
                   ChannelName(c), result.sparse_levels[c].size(), options.min_samples_per_level,
                   result.sparse_levels[c].front());
  }
  result.response = InverseResponse(table, lo, hi);
  // Expected failures are results, not exceptions: the tool reports them and writes nothing.
  for (int c = 0; c < 3 && result.ok; ++c) {
    if (!fits[c].usable) {
      result.ok = false;
      result.message = fmt::format("channel {}: the solver found no usable solution ({})", ChannelName(c),
                                   fits[c].report);
    } else if (fits[c].residual_rms > options.max_residual_rms) {
      result.ok = false;
      result.message = fmt::format(
          "channel {}: the images do not fit the model (residual RMS {:.3f} > {:.3f} log units): is the scene static, "
          "the camera fixed, and did only the exposure time change between images?",
          ChannelName(c), fits[c].residual_rms, options.max_residual_rms);
    }
  }
  result.num_pixels = static_cast<int>(pixels.size());
  result.num_grouped_pixels = std::max({fits[0].grouped_pixels, fits[1].grouped_pixels, fits[2].grouped_pixels});
  result.num_images = static_cast<int>(images.size());
  result.seconds = timer.ElapsedSeconds();
  return result;
}

std::string CrfCalibrationResult::BriefReport(bool with_seconds) const {
  return fmt::format("CRF fit: {} images, {} sampled + {} grouped pixels, levels [{}, {}], residual RMS (log) "
                     "R {:.4f} G {:.4f} B {:.4f}{}",
                     num_images, num_pixels, num_grouped_pixels, response.valid_min(), response.valid_max(),
                     residual_rms[0], residual_rms[1], residual_rms[2],
                     with_seconds ? fmt::format(", {:.2f} s", seconds) : std::string());
}

nlohmann::json CrfCalibrationResult::ToJson() const {
  nlohmann::json json;
  json["valid_range"] = {response.valid_min(), response.valid_max()};
  json["num_images"] = num_images;
  json["num_sampled_pixels"] = num_pixels;
  json["num_grouped_pixels"] = num_grouped_pixels;
  json["seconds"] = seconds;
  for (int c = 0; c < 3; ++c) {
    nlohmann::json channel;
    channel["samples_per_level"] = samples_per_level[c];
    channel["levels_with_too_few_samples"] = sparse_levels[c];
    channel["residual_rms_log"] = residual_rms[c];
    channel["ceres_summary"] = solver_report[c];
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
