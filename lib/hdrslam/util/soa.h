// Structure-of-arrays bookkeeping shared by the surfel map and the surfel PLY's data: dropping entries from
// every array at once.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace hdrslam {

// Keeps the entries of `values` whose keep flag is set, in order.
template <typename T>
void CompactArray(const std::vector<std::uint8_t>& keep, std::vector<T>* values) {
  std::size_t out = 0;
  for (std::size_t i = 0; i < values->size(); ++i)
    if (keep[i]) (*values)[out++] = (*values)[i];
  values->resize(out);
}

}  // namespace hdrslam
