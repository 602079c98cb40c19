// Structure-of-arrays bookkeeping shared by the surfel map and the surfel PLY's data: dropping entries from
// every array at once.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace hdrslam {

// Keeps the entries of `values` whose keep flag is set, in order. `first` (<= the first dropped index) skips the
// leading entries that stay where they are: the surfel map drops mostly recent surfels, near its end.
template <typename T>
void CompactArray(const std::vector<std::uint8_t>& keep, std::vector<T>* values, std::size_t first = 0) {
  std::size_t out = first;
  for (std::size_t i = first; i < values->size(); ++i)
    if (keep[i]) (*values)[out++] = (*values)[i];
  values->resize(out);
}

}  // namespace hdrslam
