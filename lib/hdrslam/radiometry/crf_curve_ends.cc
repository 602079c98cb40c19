// The top of a channel's curve where it has no data: the stack's valid range spans all channels, so a channel
// that saturates later or is less sensitive (white balance) may have no observation on its top levels. The
// smoothness prior would continue log U there as a straight line; a low-order polynomial U fitted to the levels
// just below, its order chosen on the channel's own top observed levels, follows the curve's bend instead
// (crf_internal.h, ExtendBeyondObserved; docs/calibration.md, "Sparse levels").
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/core.hpp>
#include <spdlog/spdlog.h>

#include "hdrslam/radiometry/crf_internal.h"

namespace hdrslam::crf_internal {
namespace {

constexpr int kWindow = 24;        // observed levels the continuation is fitted to
constexpr int kMaxOrder = 3;       // polynomial orders 1..kMaxOrder are candidates
constexpr int kMinHeldOut = 3;     // top observed levels held out to choose the order (at least)
constexpr int kMaxHeldOut = 16;    // ... and at most
constexpr double kHalfWeight = 30.0;  // a level's weight n / (n + kHalfWeight): dense levels count alike

// U relative to level `ref`, u = exp(g - g(ref)), as a polynomial of t = (level - ref) / kWindow.
struct Continuation {
  int ref = 0;
  std::vector<double> coefficients;  // of t^0..t^order

  double U(int level) const {
    const double t = static_cast<double>(level - ref) / kWindow;
    double u = 0.0;
    for (auto it = coefficients.rbegin(); it != coefficients.rend(); ++it) u = u * t + *it;
    return u;
  }
  // g at `level` continued from g(ref); nullopt where U is not > 0.
  std::optional<double> G(int level, const std::vector<double>& g) const {
    const double u = U(level);
    if (!(u > 0.0)) return std::nullopt;
    return g[ref] + std::log(u);
  }
};

// Weighted relative least squares of u over the observed levels [first, last] (counts > 0), referenced to `last`;
// nullopt when too few levels or the continuation is not > 0 and non-decreasing over (last, end].
std::optional<Continuation> Fit(const std::vector<double>& counts, const std::vector<double>& g, int first, int last,
                                int end, int order) {
  std::vector<int> levels;
  for (int level = first; level <= last; ++level)
    if (counts[level] > 0) levels.push_back(level);
  if (static_cast<int>(levels.size()) < 2 * (order + 1)) return std::nullopt;
  cv::Mat a(static_cast<int>(levels.size()), order + 1, CV_64F), b(static_cast<int>(levels.size()), 1, CV_64F);
  for (int row = 0; row < a.rows; ++row) {
    const int level = levels[row];
    const double u = std::exp(g[level] - g[last]), t = static_cast<double>(level - last) / kWindow;
    const double scale = std::sqrt(counts[level] / (counts[level] + kHalfWeight)) / u;
    double power = 1.0;
    for (int k = 0; k <= order; ++k, power *= t) a.at<double>(row, k) = scale * power;
    b.at<double>(row) = scale * u;
  }
  cv::Mat solution;
  if (!cv::solve(a, b, solution, cv::DECOMP_SVD)) return std::nullopt;
  Continuation continuation{last, std::vector<double>(solution.begin<double>(), solution.end<double>())};
  double previous = continuation.U(last);
  for (int level = last + 1; level <= end; ++level) {
    const double u = continuation.U(level);
    if (!(u > 0.0) || u < previous) return std::nullopt;
    previous = u;
  }
  return continuation;
}

}  // namespace

int HighestObservedLevel(const std::vector<double>& counts, int lo, int hi) {
  int top = hi;
  while (top > lo && counts[top] < 0.5) --top;
  return top;
}

void ExtendBeyondObserved(const std::vector<double>& counts, int lo, int hi, std::vector<double>& g,
                          SparseLevelModel& model) {
  const int top = HighestObservedLevel(counts, lo, hi);
  model.observed_max = top;
  model.extrapolation_order = 0;
  model.extrapolation_held_out_error = 0.0;
  if (top >= hi) return;
  const int missing = hi - top;
  // The order: the one whose continuation, fitted to the window below the top `held_out` observed levels, best
  // predicts g there (count-weighted RMS, log units). A stand-in for the unobserved levels, which hold no data.
  const int held_out = std::clamp(missing, kMinHeldOut, kMaxHeldOut);
  const int reference = top - held_out;
  int order = 0;
  double best = std::numeric_limits<double>::infinity();
  for (int candidate = 1; candidate <= kMaxOrder; ++candidate) {
    const auto fit = Fit(counts, g, std::max(lo, reference - kWindow + 1), reference, top, candidate);
    if (!fit) continue;
    double error = 0.0, total = 0.0;
    bool valid = true;
    for (int level = reference + 1; level <= top && valid; ++level) {
      if (counts[level] <= 0) continue;
      const auto predicted = fit->G(level, g);
      valid = predicted.has_value();
      if (!valid) break;
      const double w = counts[level] / (counts[level] + kHalfWeight);
      error += w * (*predicted - g[level]) * (*predicted - g[level]);
      total += w;
    }
    if (!valid || !(total > 0)) continue;
    error = std::sqrt(error / total);
    if (error < best) best = error, order = candidate;
  }
  // The chosen order refitted to the window ending at the top observed level, then lower orders if it does not
  // stay increasing; none fits: the prior's continuation stays.
  for (int candidate = order; candidate >= 1; --candidate) {
    const auto fit = Fit(counts, g, std::max(lo, top - kWindow + 1), top, hi, candidate);
    if (!fit) continue;
    for (int level = top + 1; level <= hi; ++level) g[level] = *fit->G(level, g);
    model.extrapolation_order = candidate;
    model.extrapolation_held_out_error = best;
    break;
  }
  spdlog::debug("crf: levels {}..{} unobserved, continued by a polynomial of order {} (held-out levels {}..{}: "
                "{:.4f} log units)",
                top + 1, hi, model.extrapolation_order, reference + 1, top, best);
}

}  // namespace hdrslam::crf_internal
