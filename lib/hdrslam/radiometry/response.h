// The inverse camera response U_c(I) = f_c^-1(I) of eq. (1)-(2), one 256-entry table per channel (R, G, B).
// Known only up to one scale per channel; by convention each row is 1 at the top valid level.
#pragma once

#include <array>
#include <string>

namespace hdrslam {

class InverseResponse {
 public:
  static constexpr int kLevels = 256;
  static constexpr int kChannels = 3;
  using Table = std::array<std::array<double, kLevels>, kChannels>;

  // sRGB transfer curve (IEC 61966-2-1) on every channel, valid range [1, 254]: the assumption when no
  // CRF is given.
  static InverseResponse Srgb();

  InverseResponse() : InverseResponse(Srgb()) {}
  // Throws hdrslam::Error if the table is not finite, not non-decreasing, or the range is empty.
  InverseResponse(const Table& table, int valid_min, int valid_max);

  // U_c(level): relative irradiance x time (linear) for an 8-bit level.
  double operator()(int channel, int level) const { return table_[channel][level]; }
  const std::array<double, kLevels>& channel(int c) const { return table_[c]; }
  const Table& table() const { return table_; }
  int valid_min() const { return valid_min_; }
  int valid_max() const { return valid_max_; }
  bool IsValidLevel(int level) const { return level >= valid_min_ && level <= valid_max_; }

  // Each row divided by its value at valid_max, so that U_c(valid_max) = 1.
  InverseResponse Normalized() const;

  // Empty string when the table is usable; otherwise what is wrong ("row G not non-decreasing at level 17").
  static std::string Validate(const Table& table, int valid_min, int valid_max);

 private:
  Table table_{};
  int valid_min_ = 1;
  int valid_max_ = 254;
};

const char* ChannelName(int c);  // "R", "G", "B"

}  // namespace hdrslam
