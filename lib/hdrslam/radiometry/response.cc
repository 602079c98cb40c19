#include "hdrslam/radiometry/response.h"

#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

namespace hdrslam {

const char* ChannelName(int c) {
  static const char* kNames[] = {"R", "G", "B"};
  return (c >= 0 && c < 3) ? kNames[c] : "?";
}

InverseResponse InverseResponse::Srgb() {
  Table table{};
  for (int i = 0; i < kLevels; ++i) {
    const double v = i / 255.0;
    const double linear = v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
    for (auto& row : table) row[i] = linear;
  }
  return InverseResponse(table, 1, 254).Normalized();
}

std::string InverseResponse::Validate(const Table& table, int valid_min, int valid_max) {
  if (valid_min < 0 || valid_max > 255 || valid_min >= valid_max)
    return fmt::format("valid range [{}, {}] must satisfy 0 <= LO < HI <= 255", valid_min, valid_max);
  for (int c = 0; c < kChannels; ++c) {
    for (int i = 0; i < kLevels; ++i) {
      if (!std::isfinite(table[c][i]) || table[c][i] < 0.0)
        return fmt::format("row {} has a non-finite or negative value at level {}", ChannelName(c), i);
      if (i > 0 && table[c][i] < table[c][i - 1])
        return fmt::format("row {} is not non-decreasing at level {} ({} < {})", ChannelName(c), i, table[c][i],
                           table[c][i - 1]);
    }
    if (!(table[c][valid_max] > 0.0)) return fmt::format("row {} is zero at the top valid level", ChannelName(c));
    // A constant curve (every value 1 passed the checks above) maps every level to the same radiance: the
    // model comes out one flat colour, and eq. (3)'s weights see no saturation.
    if (!(table[c][valid_max] > table[c][valid_min]))
      return fmt::format("row {} does not increase over the valid range [{}, {}] (U = {} at both ends)",
                         ChannelName(c), valid_min, valid_max, table[c][valid_min]);
  }
  return {};
}

InverseResponse::InverseResponse(const Table& table, int valid_min, int valid_max)
    : table_(table), valid_min_(valid_min), valid_max_(valid_max) {
  const std::string problem = Validate(table, valid_min, valid_max);
  if (!problem.empty()) throw Error("invalid inverse response: " + problem);
}

InverseResponse InverseResponse::Normalized() const {
  Table table = table_;
  for (auto& row : table) {
    const double scale = row[valid_max_];
    for (double& v : row) v /= scale;
  }
  return InverseResponse(table, valid_min_, valid_max_);
}

}  // namespace hdrslam
