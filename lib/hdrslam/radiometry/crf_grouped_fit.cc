// Pass 2 of the CRF fit (crf_internal.h): every pixel of the stack, grouped by equal log irradiance under the
// pass-1 curve, and the choice of the smoothness prior's bound at sparse levels by cross-validation over pixels
// in this same pass, the one whose curve is kept (docs/calibration.md, "Sparse levels").
#include <algorithm>
#include <cmath>
#include <limits>

#include <spdlog/spdlog.h>

#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam::crf_internal {
namespace {

// Huber loss of a held-out residual, log units.
double Huber(double r, double scale) {
  r = std::abs(r);
  return r <= scale ? r * r : 2.0 * scale * r - scale * scale;
}

// A held-out pixel's score under curve g: its log irradiance from its own valid observations (weighted mean),
// then the summed Huber loss of their residuals. NaN for a pixel with fewer than two observations (it says
// nothing about the curve).
double ScorePixel(const ChannelData& data, int pixel, const std::vector<double>& g, const std::vector<double>& weight,
                  double huber_scale) {
  int n = 0;
  double mean = 0.0, total = 0.0;
  for (std::size_t k = 0; k < data.images.size(); ++k) {
    const int level = data.Level(k, pixel);
    if (level < 0) continue;
    ++n;
    mean += weight[level] * (g[level] - data.log_exposures[k]);
    total += weight[level];
  }
  if (n < 2 || !(total > 0)) return std::nan("");
  mean /= total;
  double score = 0.0;
  for (std::size_t k = 0; k < data.images.size(); ++k)
    if (const int level = data.Level(k, pixel); level >= 0)
      score += Huber(mean + data.log_exposures[k] - g[level], huber_scale);
  return score;
}

}  // namespace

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


int PixelFold(int pixel, int folds, std::uint64_t seed) {
  // SplitMix64 finaliser of the pixel index and seed: a fixed, well-mixed split independent of the image layout.
  std::uint64_t z = static_cast<std::uint64_t>(pixel) + 0x9e3779b97f4a7c15ULL * (seed + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return static_cast<int>(z % static_cast<std::uint64_t>(folds));
}

bool HasSparseLevels(const std::vector<double>& counts, int lo, int hi, const CrfCalibrationOptions& options) {
  const double below = SparseLevelThreshold(counts, lo, hi, options);
  for (int level = lo; level <= hi; ++level)
    if (counts[level] < below) return true;
  return false;
}

GroupedFit FitGrouped(const GroupedFitInput& input, const CrfCalibrationOptions& options, double sparse_prior_ratio,
                      int excluded_fold, int folds) {
  const ChannelData& data = input.data;
  std::vector<double> training;
  const std::vector<double>* log_irradiance = &input.pixel_log_irradiance;
  if (excluded_fold >= 0) {
    training = input.pixel_log_irradiance;
    for (int p = 0; p < static_cast<int>(training.size()); ++p)
      if (PixelFold(p, folds, options.seed) == excluded_fold) training[p] = std::nan("");
    log_irradiance = &training;
  }
  GroupedFit fit;
  std::vector<double> group_log_irradiance;
  const std::vector<Observation> observations = GroupObservations(
      data, *log_irradiance, input.g, input.outlier_threshold, options.irradiance_groups, group_log_irradiance);
  fit.counts.assign(kLevels, 0.0);
  for (const Observation& obs : observations)
    for (const Term& term : obs.terms) fit.counts[term.level] += obs.members * term.fraction;
  fit.g = input.g;
  fit.summary = SolveCurve(observations, static_cast<int>(group_log_irradiance.size()), input.weight, fit.counts,
                           data.lo, data.hi, input.anchor, options, /*robust=*/false, sparse_prior_ratio, fit.g,
                           group_log_irradiance);
  return fit;
}

void ChooseGroupedPriorRatio(const GroupedFitInput& input, const CrfCalibrationOptions& options,
                             SparseLevelModel& model) {
  const int folds = options.prior_cross_validation_folds;
  const ChannelData& data = input.data;
  if (folds < 2 || options.sparse_prior_ratios.empty()) return;
  std::vector<double> ratios{0.0};  // candidate 0: the prior's usual weight
  ratios.insert(ratios.end(), options.sparse_prior_ratios.begin(), options.sparse_prior_ratios.end());
  const int num_pixels = static_cast<int>(input.pixel_log_irradiance.size());
  // Per candidate: the summed held-out score, and the sums of d and d^2, d = its pixel score - candidate 0's.
  std::vector<double> score(ratios.size(), 0.0), difference(ratios.size(), 0.0), squared(ratios.size(), 0.0);
  std::vector<bool> usable(ratios.size(), true);
  std::vector<double> reference(num_pixels, std::nan(""));
  int scored = 0, observations = 0;
  for (int fold = 0; fold < folds; ++fold) {
    for (std::size_t r = 0; r < ratios.size(); ++r) {
      const GroupedFit fit = FitGrouped(input, options, ratios[r], fold, folds);
      usable[r] = usable[r] && fit.summary.IsSolutionUsable();
      for (int p = 0; p < num_pixels; ++p) {
        if (PixelFold(p, folds, options.seed) != fold || !std::isfinite(input.pixel_log_irradiance[p])) continue;
        const double s = ScorePixel(data, p, fit.g, input.weight, options.robust_loss_scale);
        if (!std::isfinite(s)) continue;
        if (r == 0) {
          reference[p] = s;
          ++scored;
          for (std::size_t k = 0; k < data.images.size(); ++k) observations += data.Level(k, p) >= 0 ? 1 : 0;
        }
        const double d = s - reference[p];
        score[r] += s;
        difference[r] += d;
        squared[r] += d * d;
      }
    }
  }
  // The lowest held-out error, taken only when it beats the usual prior by more than twice the standard error of
  // the paired differences: the held-out observations on sparse levels are few, and CV noise must not choose.
  std::size_t best = 0;
  const double n = std::max(2, scored);
  for (std::size_t r = 1; r < ratios.size(); ++r) {
    if (!usable[r] || score[r] >= score[best]) continue;
    const double mean = difference[r] / n;
    const double variance = std::max(0.0, squared[r] / n - mean * mean) / (n - 1);
    if (mean < -2.0 * std::sqrt(variance)) best = r;
  }
  const double seen = std::max(1, observations);
  model.prior_ratio = ratios[best];
  model.prior_held_out_error = std::sqrt(score[best] / seen);
  model.prior_held_out_error_usual = std::sqrt(score[0] / seen);
  model.prior_held_out_pixels = scored;
  spdlog::debug("crf: channel {}: sparse prior ratio {:g} (held-out {:.5f} vs {:.5f} with the usual prior, {} pixels)",
                data.channel, model.prior_ratio, model.prior_held_out_error, model.prior_held_out_error_usual, scored);
}

}  // namespace hdrslam::crf_internal
