#include "hdrslam/slam/hdr_colour.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace hdrslam {

const double* LogCode16::BuildDecodeTable() {
  static std::vector<double> values(kMaxCode + 1, 0.0);
  for (int code = 1; code <= kMaxCode; ++code) values[code] = std::exp2(kMinLog2 + (code - 1) * kStep);
  return values.data();
}

const float* LogCode16::BuildDecodeTableFloat() {
  static std::vector<float> values(kMaxCode + 1, 0.0f);
  const double* decode = DecodeTable();
  for (int code = 0; code <= kMaxCode; ++code) values[code] = static_cast<float>(decode[code]);
  return values.data();
}

double LogCode16::MaxRelativeError() { return std::exp2(0.5 * kStep) - 1.0; }

double HdrColour::shortest_exposure_ms() const { return valid() ? 0.0 : LogCode16::Decode(c2); }
double HdrColour::longest_exposure_ms() const { return valid() ? 0.0 : LogCode16::Decode(c3); }

double Saturation(const HdrColour& colour) {
  if (colour.valid() || colour.unobserved()) return 0.0;
  return colour.c4 == 0 ? colour.shortest_exposure_ms() : -colour.longest_exposure_ms();
}

}  // namespace hdrslam
