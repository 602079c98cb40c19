// Order statistics with one convention for the whole library.
//
// - Median: the middle value of an odd count, the mean of the two middle values of an even count.
// - Percentile(p): the nearest rank, the smallest value with at least p% of the values at or below it
//   (rank ceil(p/100 n), at least 1). Percentile(50) of an even count is therefore the lower middle value, not
//   Median's mean of the two.
// - Empty input gives NaN. Callers that want another value for "no data" say so at the call site.
// - NaN values are the caller's to remove; the result is unspecified when the input holds any.
//
// Each function takes its values by value and reorders its copy (std::nth_element, O(n)); pass an rvalue to
// avoid the copy.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace hdrslam {

template <typename T>
double Median(std::vector<T> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  const double upper = static_cast<double>(*middle);
  if (values.size() % 2 == 1) return upper;
  const double lower = static_cast<double>(*std::max_element(values.begin(), middle));
  return 0.5 * (lower + upper);
}

template <typename T>
double Percentile(std::vector<T> values, double percent) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double wanted = std::ceil(std::clamp(percent, 0.0, 100.0) / 100.0 * static_cast<double>(values.size()));
  const std::size_t rank = std::min(values.size(), static_cast<std::size_t>(std::max(1.0, wanted))) - 1;
  const auto nth = values.begin() + static_cast<std::ptrdiff_t>(rank);
  std::nth_element(values.begin(), nth, values.end());
  return static_cast<double>(*nth);
}

// The median absolute deviation from the median, scaled by 1.4826 so that it estimates the standard deviation
// of normally distributed values (a robust sigma). NaN for empty input.
template <typename T>
double RobustSigma(const std::vector<T>& values) {
  const double median = Median(values);
  std::vector<double> deviations(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) deviations[i] = std::abs(static_cast<double>(values[i]) - median);
  return 1.4826 * Median(std::move(deviations));
}

// The weighted median: the smallest value whose cumulative weight reaches half the total weight. Pairs are
// (value, weight) with weight >= 0; NaN when the total weight is not positive. By weighted selection, O(n)
// expected (a three-way partition around a median-of-three pivot, then on into the side that holds the half
// weight) rather than a sort: issue 22 found the sort of the exposure estimation's ~77k pixels, twice a frame,
// at 5% of a real frame's time. Which value is chosen does not depend on the order of the pairs; the weight
// sums do, in their last bits (double sums of the weights), as with the sort's order of equal values.
template <typename T>
double WeightedMedian(std::vector<std::pair<T, T>> values) {
  double total = 0.0;
  for (const auto& [value, weight] : values) total += static_cast<double>(weight);
  if (!(total > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  const double half = 0.5 * total;
  double below = 0.0;  // the weight of the values left behind below [first, last); always < half
  auto first = values.begin(), last = values.end();
  for (;;) {
    const T a = first->first, b = first[(last - first) / 2].first, c = (last - 1)->first;
    const T pivot = std::max(std::min(a, b), std::min(std::max(a, b), c));
    const auto equal_begin = std::partition(first, last, [&](const auto& p) { return p.first < pivot; });
    const auto equal_end = std::partition(equal_begin, last, [&](const auto& p) { return !(pivot < p.first); });
    double lower = 0.0, equal = 0.0;
    for (auto it = first; it != equal_begin; ++it) lower += static_cast<double>(it->second);
    if (below + lower >= half) {  // reached before the pivot's values (below < half: that range is not empty)
      last = equal_begin;
      continue;
    }
    for (auto it = equal_begin; it != equal_end; ++it) equal += static_cast<double>(it->second);
    // Nothing above the pivot: the largest value (where rounding left the sums a hair short of half).
    if (below + lower + equal >= half || equal_end == last) return static_cast<double>(pivot);
    below += lower + equal;
    first = equal_end;
  }
}

}  // namespace hdrslam
