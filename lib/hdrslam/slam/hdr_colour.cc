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

double LogCode16::MaxRelativeError() { return std::exp2(0.5 * kStep) - 1.0; }

Eigen::Vector3f HdrColour::radiance() const {
  if (!valid()) return Eigen::Vector3f::Zero();
  return {static_cast<float>(LogCode16::Decode(c2)), static_cast<float>(LogCode16::Decode(c3)),
          static_cast<float>(LogCode16::Decode(c4))};
}

double HdrColour::shortest_exposure_ms() const { return valid() ? 0.0 : LogCode16::Decode(c2); }
double HdrColour::longest_exposure_ms() const { return valid() ? 0.0 : LogCode16::Decode(c3); }

HdrColour HdrColour::Valid(const Eigen::Vector3f& radiance, double confidence) {
  HdrColour colour;
  colour.c1 = std::max<std::uint16_t>(1, LogCode16::Encode(confidence));  // a valid colour keeps c1 > 0
  colour.c2 = LogCode16::Encode(radiance.x());
  colour.c3 = LogCode16::Encode(radiance.y());
  colour.c4 = LogCode16::Encode(radiance.z());
  return colour;
}

HdrColour HdrColour::Saturated(ColourState state, double exposure_ms) {
  HdrColour colour;
  colour.c2 = colour.c3 = std::max<std::uint16_t>(1, LogCode16::Encode(exposure_ms));
  colour.c4 = state == ColourState::kUnder ? 1 : 0;
  return colour;
}

void FuseColour(const ColourObservation& observation, HdrColour* colour) {
  const bool input_valid = observation.state == ColourState::kValid;
  if (!input_valid) {
    if (colour->valid()) return;  // surfel valid, input invalid: keep
    const std::uint16_t flag = observation.state == ColourState::kUnder ? 1 : 0;
    if (colour->unobserved() || colour->c4 != flag) {  // first observation, or the other kind: restart at t
      *colour = HdrColour::Saturated(observation.state, observation.exposure_ms);
      return;
    }
    const std::uint16_t t = std::max<std::uint16_t>(1, LogCode16::Encode(observation.exposure_ms));
    colour->c2 = std::min(colour->c2, t);  // eq. (4); codes are monotone in the value
    colour->c3 = std::max(colour->c3, t);
    return;
  }
  if (!colour->valid()) {  // surfel invalid, input valid: overwrite
    *colour = HdrColour::Valid(observation.radiance, observation.weight);
    return;
  }
  // Both valid: per-channel weighted average.
  const double w_surfel = colour->confidence(), w_input = observation.weight;
  const double total = w_surfel + w_input;
  const Eigen::Vector3f mean =
      ((colour->radiance().cast<double>() * w_surfel + observation.radiance.cast<double>() * w_input) / total)
          .cast<float>();
  *colour = HdrColour::Valid(mean, total);
}

double Saturation(const HdrColour& colour) {
  if (colour.valid() || colour.unobserved()) return 0.0;
  return colour.c4 == 0 ? colour.shortest_exposure_ms() : -colour.longest_exposure_ms();
}

}  // namespace hdrslam
