#include "hdrslam/radiometry/display.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

class SrgbTable {
 public:
  SrgbTable() : table_(kSize) {
    for (int i = 0; i < kSize; ++i) {
      const double c = static_cast<double>(i) / (kSize - 1);
      const double encoded = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
      table_[i] = static_cast<std::uint8_t>(std::lround(255.0 * encoded));
    }
  }
  std::uint8_t operator()(double linear) const {
    const double c = std::clamp(linear, 0.0, 1.0);  // NaN -> 0 below
    const int index = static_cast<int>(c * (kSize - 1) + 0.5);
    return table_[static_cast<std::size_t>(std::clamp(index, 0, kSize - 1))];
  }

 private:
  static constexpr int kSize = 1 << 16;
  std::vector<std::uint8_t> table_;
};

}  // namespace

std::uint8_t SrgbEncode8(double linear) {
  static const SrgbTable table;
  return table(linear);
}

double PercentileScale(std::vector<double>& luminance, double percentile) {
  const double value = Percentile(luminance, percentile);
  return value > 0.0 && std::isfinite(value) ? 1.0 / value : 1.0;
}

}  // namespace hdrslam
