// The levels of the toe and shoulder that few pixels reach: a low-order Mitsunaga-Nayar polynomial inverse
// response, fitted to the same sample, carries them where the nonparametric curve has too little data; its
// order and weight are chosen by cross-validation on held-out pixels (docs/calibration.md, "Sparse levels").
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <spdlog/spdlog.h>

#include "hdrslam/util/statistics.h"

#include "hdrslam/radiometry/response.h"

#include "hdrslam/radiometry/crf_internal.h"

namespace hdrslam::crf_internal {
namespace {

// U(x) = sum_k c_k x^k over all K + 1 coefficients.
double Polynomial(const std::vector<double>& coefficients, double x) {
  double u = 0.0;
  for (auto it = coefficients.rbegin(); it != coefficients.rend(); ++it) u = u * x + *it;
  return u;
}

double X(int level) { return level / 255.0; }

// The sample's observations per level.
std::vector<double> LevelCounts(const std::vector<PixelObservation>& observations) {
  std::vector<double> counts(kLevels, 0.0);
  for (const PixelObservation& obs : observations) counts[obs.level] += 1.0;
  return counts;
}

// g blended with log U by w = n / (n + n0); false if U is not > 0 on every level of [lo, hi].
bool Blend(const std::vector<double>& coefficients, double blend_count, const std::vector<double>& counts, int lo,
           int hi, std::vector<double>& g) {
  std::vector<double> log_u(kLevels, 0.0);
  double offset = 0.0, total = 0.0;
  for (int level = lo; level <= hi; ++level) {
    const double u = Polynomial(coefficients, X(level));
    if (!(u > 0.0)) return false;
    log_u[level] = std::log(u);
    offset += counts[level] * (g[level] - log_u[level]);
    total += counts[level];
  }
  if (total <= 0.0) return false;
  offset /= total;
  for (int level = lo; level <= hi; ++level) {
    const double w = counts[level] / (counts[level] + blend_count);
    g[level] = w * g[level] + (1.0 - w) * (log_u[level] + offset);
  }
  return true;
}

// The polynomial of `order` fitted to the observations (all K + 1 coefficients, U(1) = 1), started from the
// count-weighted least-squares fit of U to exp(g); nullopt when it is not > 0 over [lo, hi].
std::optional<std::vector<double>> FitPolynomial(const std::vector<PixelObservation>& observations,
                                                 int num_samples, int lo, int hi, int order,
                                                 const std::vector<double>& g, const CrfCalibrationOptions& options,
                                                 int max_iterations) {
  const std::vector<double> counts = LevelCounts(observations);
  // Start: relative least squares of sum_{k<K} c_k (x^k - x^K) = exp(g - g(hi)) - x^K over the observed levels.
  int rows = 0;
  for (int level = lo; level <= hi; ++level) rows += counts[level] > 0 ? 1 : 0;
  if (rows < order + 1) return std::nullopt;
  cv::Mat a(rows, order, CV_64F), b(rows, 1, CV_64F);
  int row = 0;
  for (int level = lo; level <= hi; ++level) {
    if (counts[level] <= 0) continue;
    const double u = std::exp(g[level] - g[hi]), x = X(level), top = std::pow(x, order);
    const double scale = std::sqrt(counts[level]) / u;
    for (int k = 0; k < order; ++k) a.at<double>(row, k) = scale * (std::pow(x, k) - top);
    b.at<double>(row, 0) = scale * (u - top);
    ++row;
  }
  cv::Mat solution;
  if (!cv::solve(a, b, solution, cv::DECOMP_SVD)) return std::nullopt;
  std::vector<double> free(order);
  for (int k = 0; k < order; ++k) free[k] = solution.at<double>(k, 0);
  // All K + 1 coefficients from the K free ones: c_K = 1 - sum_{k<K} c_k.
  const auto full = [](const std::vector<double>& first) {
    std::vector<double> coefficients(first);
    double sum = 0.0;
    for (double c : first) sum += c;
    coefficients.push_back(1.0 - sum);
    return coefficients;
  };
  for (int level = lo; level <= hi; ++level)
    if (counts[level] > 0 && !(Polynomial(full(free), X(level)) > 0.0)) return std::nullopt;

  // Alternation, each step in closed form: every sample's log irradiance given U (hat- and Huber-weighted mean),
  // then one Gauss-Newton step of the coefficients given the irradiances (the K x K normal equations of the
  // log residuals), halved until U stays > 0 over [lo, hi]. Huber weights come from the last residuals (IRLS).
  const std::vector<double> weight = HatWeights(lo, hi);
  const double delta = options.robust_loss_scale;
  std::vector<double> robust(observations.size(), 1.0), log_irradiance(num_samples), total(num_samples);
  std::vector<double> coefficients = full(free);
  const auto positive = [&](const std::vector<double>& c) {
    for (int level = lo; level <= hi; ++level)
      if (!(Polynomial(c, X(level)) > 0.0)) return false;
    return true;
  };
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    std::fill(log_irradiance.begin(), log_irradiance.end(), 0.0);
    std::fill(total.begin(), total.end(), 0.0);
    for (std::size_t o = 0; o < observations.size(); ++o) {
      const PixelObservation& obs = observations[o];
      const double w = weight[obs.level] * weight[obs.level] * robust[o];
      log_irradiance[obs.sample] += w * (std::log(Polynomial(coefficients, X(obs.level))) - obs.log_exposure);
      total[obs.sample] += w;
    }
    for (int s = 0; s < num_samples; ++s)
      if (total[s] > 0) log_irradiance[s] /= total[s];
    cv::Mat normal = cv::Mat::zeros(order, order, CV_64F), rhs = cv::Mat::zeros(order, 1, CV_64F);
    std::vector<double> jacobian(order);
    double cost = 0.0;
    for (std::size_t o = 0; o < observations.size(); ++o) {
      const PixelObservation& obs = observations[o];
      const double x = X(obs.level), u = Polynomial(coefficients, x), top = std::pow(x, order);
      const double r = log_irradiance[obs.sample] + obs.log_exposure - std::log(u);
      const double weighted = std::abs(weight[obs.level] * r);
      robust[o] = weighted <= delta ? 1.0 : delta / weighted;
      cost += weighted <= delta ? weighted * weighted : 2 * delta * weighted - delta * delta;
      const double w = weight[obs.level] * weight[obs.level] * robust[o];
      for (int k = 0; k < order; ++k) jacobian[k] = (std::pow(x, k) - top) / u;
      for (int i = 0; i < order; ++i) {
        rhs.at<double>(i) += w * jacobian[i] * r;
        for (int j = 0; j <= i; ++j) normal.at<double>(i, j) += w * jacobian[i] * jacobian[j];
      }
    }
    for (int i = 0; i < order; ++i)
      for (int j = i + 1; j < order; ++j) normal.at<double>(i, j) = normal.at<double>(j, i);
    cv::Mat step;
    if (!cv::solve(normal, rhs, step, cv::DECOMP_SVD)) break;
    double change = 0.0;
    for (double scale = 1.0; scale > 1e-3; scale *= 0.5) {
      std::vector<double> trial(free);
      for (int k = 0; k < order; ++k) trial[k] += scale * step.at<double>(k);
      const std::vector<double> candidate = full(trial);
      if (!positive(candidate)) continue;
      for (int k = 0; k < order; ++k) change = std::max(change, std::abs(scale * step.at<double>(k)));
      free = std::move(trial);
      coefficients = candidate;
      break;
    }
    spdlog::trace("crf: polynomial order {} iteration {} cost {:.6g} step {:.3g}", order, iteration, cost, change);
    if (change < 1e-9) break;
  }
  if (!positive(coefficients)) return std::nullopt;
  return coefficients;
}

// Held-out pixels: each one's log irradiance from its own observations under g (hat-weighted mean), then the
// Huber loss of each observation's residual, summed. Pixels with a single observation say nothing.
struct HeldOut {
  std::vector<std::vector<PixelObservation>> pixels;
  int observations = 0;
};

std::vector<double> Score(const HeldOut& held_out, const std::vector<double>& g, const std::vector<double>& weight,
                          double huber_scale) {
  std::vector<double> scores;
  scores.reserve(held_out.pixels.size());
  for (const auto& pixel : held_out.pixels) {
    double sum = 0.0;
    double mean = 0.0, total = 0.0;
    for (const PixelObservation& obs : pixel) {
      mean += weight[obs.level] * (g[obs.level] - obs.log_exposure);
      total += weight[obs.level];
    }
    mean /= total;
    for (const PixelObservation& obs : pixel) {
      const double r = std::abs(mean + obs.log_exposure - g[obs.level]);
      sum += r <= huber_scale ? r * r : 2.0 * huber_scale * r - huber_scale * huber_scale;
    }
    scores.push_back(sum);
  }
  return scores;
}

void SetCarriedLevels(SparseLevelModel& model, const std::vector<double>& counts, int lo, int hi) {
  model.carried_levels.clear();
  if (model.order == 0) return;
  for (int level = lo; level <= hi; ++level)
    if (counts[level] < model.blend_count) model.carried_levels.push_back(level);
}

}  // namespace

SparseLevelModel ChooseSparseLevelModel(const std::vector<PixelObservation>& observations, int num_samples, int lo,
                                        int hi, const std::vector<double>& g, const std::vector<double>& level_counts,
                                        const CrfCalibrationOptions& options, const SparseLevelModel* previous) {
  SparseLevelModel model;
  const std::vector<double>& counts = level_counts;
  if (previous) {
    model = *previous;
    if (model.order > 0) {
      const auto coefficients = FitPolynomial(observations, num_samples, lo, hi, model.order, g, options,
                                              options.solver.max_num_iterations);
      if (coefficients) {
        model.coefficients = *coefficients;
      } else {
        model.order = 0;
        model.blend_count = 0.0;
        model.coefficients.clear();
      }
    }
    SetCarriedLevels(model, counts, lo, hi);
    return model;
  }
  const int folds = options.cross_validation_folds;
  // Only a channel with sparse levels needs a model.
  const bool sparse = HasSparseLevels(counts, lo, hi, options);
  if (folds < 2 || !sparse) return model;

  // Candidates: the fit without a model (candidate 0), and blended with the polynomial of every order and blend
  // count. The prior's bound at sparse levels is chosen later, in pass 2 (ChooseGroupedPriorRatio).
  struct Candidate {
    int order;
    double blend_count;
    double score = 0.0;
    // Paired with candidate 0 over the held-out pixels: sums of d and d^2, d = its pixel score - candidate 0's.
    double difference = 0.0, difference_squared = 0.0;
    bool valid = true;
  };
  std::vector<Candidate> candidates{{0, 0.0}};
  for (int order = options.polynomial_min_order; order <= options.polynomial_max_order; ++order)
    for (double n0 : options.blend_counts) candidates.push_back({order, n0});
  const std::vector<double> weight = HatWeights(lo, hi);
  int held_out_observations = 0, held_out_pixels = 0;
  for (int fold = 0; fold < folds; ++fold) {
    // The samples are in the sampler's seeded random order, so sample % folds is a random, deterministic split.
    std::vector<PixelObservation> training;
    HeldOut held_out;
    held_out.pixels.resize((num_samples + folds - 1) / folds);
    for (const PixelObservation& obs : observations) {
      if (obs.sample % folds != fold) training.push_back(obs);
      else held_out.pixels[obs.sample / folds].push_back(obs);
    }
    std::erase_if(held_out.pixels, [](const auto& pixel) { return pixel.size() < 2; });
    for (const auto& pixel : held_out.pixels) held_out_observations += static_cast<int>(pixel.size());
    held_out_pixels += static_cast<int>(held_out.pixels.size());
    const std::vector<double> prior_curve = FitSampleCurve(training, num_samples, lo, hi, options, 0, 0.0);
    std::vector<std::optional<std::vector<double>>> polynomials(options.polynomial_max_order + 1);
    for (int order = options.polynomial_min_order; order <= options.polynomial_max_order; ++order)
      polynomials[order] = FitPolynomial(training, num_samples, lo, hi, order, prior_curve, options,
                                         options.cross_validation_iterations);
    std::vector<double> reference;
    for (Candidate& candidate : candidates) {
      if (!candidate.valid) continue;
      std::vector<double> curve = prior_curve;
      if (candidate.order > 0) {
        const auto& coefficients = polynomials[candidate.order];
        candidate.valid = coefficients && Blend(*coefficients, candidate.blend_count, counts, lo, hi, curve);
        if (!candidate.valid) continue;
      }
      const std::vector<double> scores = Score(held_out, curve, weight, options.robust_loss_scale);
      if (&candidate == &candidates[0]) reference = scores;
      for (std::size_t p = 0; p < scores.size(); ++p) {
        const double d = scores[p] - reference[p];
        candidate.score += scores[p];
        candidate.difference += d;
        candidate.difference_squared += d * d;
      }
    }
  }
  // The lowest held-out error; ties go to the earlier candidate (no model, then lower orders and weights). A
  // model is taken only when it beats the fit without one by more than twice the standard error of the paired
  // per-pixel differences: the held-out observations on sparse levels are few, and CV noise must not choose.
  const Candidate* best = &candidates[0];
  for (const Candidate& candidate : candidates) {
    if (!candidate.valid || candidate.score >= best->score) continue;
    const double n = std::max(2, held_out_pixels), mean = candidate.difference / n;
    const double variance = std::max(0.0, candidate.difference_squared / n - mean * mean) / (n - 1);
    if (mean < -2.0 * std::sqrt(variance)) best = &candidate;
  }
  const double observations_seen = std::max(1, held_out_observations);
  model.held_out_observations = held_out_observations;
  model.held_out_error_prior_only = std::sqrt(candidates[0].score / observations_seen);
  model.held_out_error = std::sqrt(best->score / observations_seen);
  if (best->order > 0) {
    const auto coefficients = FitPolynomial(observations, num_samples, lo, hi, best->order, g, options,
                                            options.solver.max_num_iterations);
    if (coefficients) {
      model.order = best->order;
      model.blend_count = best->blend_count;
      model.coefficients = *coefficients;
    }
  }
  SetCarriedLevels(model, counts, lo, hi);
  return model;
}

void BlendSparseLevelModel(const SparseLevelModel& model, const std::vector<double>& counts, int lo, int hi,
                           std::vector<double>& g) {
  if (model.order == 0) return;
  std::vector<double> blended = g;
  if (Blend(model.coefficients, model.blend_count, counts, lo, hi, blended)) g = std::move(blended);
}

// "R: usual prior (held-out 0.0712 vs 0.0712) B: prior bound 0.3 (held-out 0.0688 vs 0.0712), levels 238+
// continued (order 2)"; a channel with nothing to say is left out, and the text is empty when none has.
std::string SparseModelReport(const std::array<SparseLevelModel, 3>& models) {
  std::string text;
  for (int c = 0; c < 3; ++c) {
    const SparseLevelModel& m = models[c];
    std::vector<std::string> parts;
    if (m.held_out_observations > 0)
      parts.push_back(m.order > 0 ? fmt::format("polynomial order {}, n0 {:g}, {} levels carried (held-out {:.4f} "
                                                "vs {:.4f} without)",
                                                m.order, m.blend_count, m.carried_levels.size(), m.held_out_error,
                                                m.held_out_error_prior_only)
                                  : fmt::format("no polynomial (held-out {:.4f})", m.held_out_error_prior_only));
    if (m.prior_held_out_pixels > 0)
      parts.push_back(fmt::format("{} (held-out {:.4f} vs {:.4f} usual)",
                                  m.prior_ratio > 0 ? fmt::format("prior bound {:g}", m.prior_ratio) : "usual prior",
                                  m.prior_held_out_error, m.prior_held_out_error_usual));
    if (m.extrapolation_order > 0)
      parts.push_back(fmt::format("levels {}+ continued (order {})", m.observed_max + 1, m.extrapolation_order));
    if (parts.empty()) continue;
    text += fmt::format("{}{}: ", text.empty() ? "" : " ", ChannelName(c));
    for (std::size_t i = 0; i < parts.size(); ++i) text += (i ? ", " : "") + parts[i];
  }
  return text;
}

}  // namespace hdrslam::crf_internal
