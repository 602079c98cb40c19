// The paper's 64-bit HDR surfel colour (section 4.2) and its fusion (eq. 4) and saturation (eq. 5) rules.
// c1 > 0: valid, c1 is the confidence and c2..c4 the R, G, B radiance. c1 = 0: invalid, c2 the shortest and c3
// the longest exposure the surfel was seen at, c4 = 0 always overexposed, 1 always underexposed (eq. 4 and 5
// fix this assignment; the prose of section 4.2 swaps c2 and c3).
//
// Encoding: every field is a 16-bit logarithmic code (LogCode16): 0 means 0, codes 1..65535 cover
// [2^-32, 2^32] in equal steps of log, so the relative quantisation error is at most 0.034% over a range of
// 1.8e19:1 (radiance in map scale, exposures in ms, confidences alike).
#pragma once

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

namespace hdrslam {

struct LogCode16 {
  static constexpr double kMinLog2 = -32.0;
  static constexpr double kMaxLog2 = 32.0;
  static constexpr int kMaxCode = 65535;
  static constexpr double kStep = (kMaxLog2 - kMinLog2) / (kMaxCode - 1);  // log2 units per code
  // v <= 0 (or NaN) -> 0; positive values are clamped into [2^kMinLog2, 2^kMaxLog2] and rounded in log.
  // Inline, as fusion encodes and decodes four fields per merged pixel.
  static std::uint16_t Encode(double value) {
    if (!(value > 0.0)) return 0;
    constexpr double kInvStep = 1.0 / kStep;
    // (log2 v - min) / step rounded half up, clamped by comparisons and a truncating conversion (no libm round).
    const double position = (std::log2(value) - kMinLog2) * kInvStep + 0.5;  // code - 1 + 0.5
    if (!(position >= 1.0)) return 1;
    if (!(position < kMaxCode - 1)) return kMaxCode;
    return static_cast<std::uint16_t>(static_cast<int>(position) + 1);
  }
  static double Decode(std::uint16_t code) { return DecodeTable()[code]; }  // 0 -> 0
  // Single-precision forms for the per-pixel kernels: Encode of a float through log2f (the code can differ from
  // Encode's only for values within ~1e-6 of a code's rounding boundary, by one code, which keeps the error
  // within MaxRelativeError() + 1e-6), and Decode as float.
  static std::uint16_t EncodeFloat(float value) {
    if (!(value > 0.0f)) return 0;
    constexpr double kInvStep = 1.0 / kStep;
    const double position = (static_cast<double>(std::log2(value)) - kMinLog2) * kInvStep + 0.5;
    if (!(position >= 1.0)) return 1;
    if (!(position < kMaxCode - 1)) return kMaxCode;
    return static_cast<std::uint16_t>(static_cast<int>(position) + 1);
  }
  static float DecodeFloat(std::uint16_t code) { return DecodeTableFloat()[code]; }
  static const float* DecodeTableFloat() {  // DecodeFloat of every code, for per-pixel decoding
    static const float* const table = BuildDecodeTableFloat();
    return table;
  }
  // The largest relative error of Decode(Encode(v)) for v inside the range: 2^(kStep / 2) - 1.
  static double MaxRelativeError();

 private:
  // 2^(kMinLog2 + (code - 1) kStep) for every code (0 for code 0), computed once.
  static const double* DecodeTable() {
    static const double* const table = BuildDecodeTable();
    return table;
  }
  static const double* BuildDecodeTable();
  static const float* BuildDecodeTableFloat();
};

// How a pixel's colour was observed (section 4.1): valid iff all three channels lie in the CRF's valid range,
// otherwise over if any channel is above it, else under.
enum class ColourState : std::uint8_t { kValid = 0, kUnder = 1, kOver = 2 };

struct HdrColour {
  std::uint16_t c1 = 0, c2 = 0, c3 = 0, c4 = 0;

  bool valid() const { return c1 != 0; }
  double confidence() const { return LogCode16::Decode(c1); }  // 0 when invalid
  Eigen::Vector3f radiance() const {       // valid colours; zero otherwise
    if (!valid()) return Eigen::Vector3f::Zero();
    return {static_cast<float>(LogCode16::Decode(c2)), static_cast<float>(LogCode16::Decode(c3)),
            static_cast<float>(LogCode16::Decode(c4))};
  }
  double shortest_exposure_ms() const;     // invalid colours; 0 otherwise
  double longest_exposure_ms() const;      // invalid colours; 0 otherwise
  bool overexposed() const { return !valid() && c4 == 0 && c2 != 0; }
  bool underexposed() const { return !valid() && c4 == 1; }
  // Never observed: invalid with no exposure recorded.
  bool unobserved() const { return c1 == 0 && c2 == 0 && c3 == 0; }

  static HdrColour Valid(const Eigen::Vector3f& radiance, double confidence) {
    HdrColour colour;
    const std::uint16_t c1 = LogCode16::Encode(confidence);
    colour.c1 = c1 > 0 ? c1 : 1;  // a valid colour keeps c1 > 0
    colour.c2 = LogCode16::Encode(radiance.x());
    colour.c3 = LogCode16::Encode(radiance.y());
    colour.c4 = LogCode16::Encode(radiance.z());
    return colour;
  }
  static HdrColour Saturated(ColourState state, double exposure_ms) {  // state kUnder or kOver
    HdrColour colour;
    const std::uint16_t t = LogCode16::Encode(exposure_ms);
    colour.c2 = colour.c3 = t > 0 ? t : 1;
    colour.c4 = state == ColourState::kUnder ? 1 : 0;
    return colour;
  }
};
static_assert(sizeof(HdrColour) == 8, "the HDR colour is 64 bits, as in the paper");

struct ColourObservation {
  ColourState state = ColourState::kValid;
  Eigen::Vector3f radiance{0.0f, 0.0f, 0.0f};  // linear, map scale (valid observations)
  double weight = 1.0;                         // > 0: radiometric confidence x geometric weight
  double exposure_ms = 0.0;                    // the frame's exposure (invalid observations)
};

// The four cases of section 4.4. Both invalid: eq. (4), c2 <- min(c2, t), c3 <- max(c3, t); an observation with
// the other flag than c4 restarts the bounds at t with the new flag. Surfel invalid, input valid: overwrite.
// Surfel valid, input invalid: keep. Both valid: per-channel average weighted by the confidences, c1 += weight.
// Inline: fusion calls it for every merged pixel.
inline void FuseColour(const ColourObservation& observation, HdrColour* colour) {
  const bool input_valid = observation.state == ColourState::kValid;
  if (!input_valid) {
    if (colour->valid()) return;  // surfel valid, input invalid: keep
    const std::uint16_t flag = observation.state == ColourState::kUnder ? 1 : 0;
    if (colour->unobserved() || colour->c4 != flag) {  // first observation, or the other kind: restart at t
      *colour = HdrColour::Saturated(observation.state, observation.exposure_ms);
      return;
    }
    const std::uint16_t encoded = LogCode16::Encode(observation.exposure_ms);
    const std::uint16_t t = encoded > 0 ? encoded : 1;
    colour->c2 = colour->c2 < t ? colour->c2 : t;  // eq. (4); codes are monotone in the value
    colour->c3 = colour->c3 > t ? colour->c3 : t;
    return;
  }
  if (!colour->valid()) {  // surfel invalid, input valid: overwrite
    *colour = HdrColour::Valid(observation.radiance, observation.weight);
    return;
  }
  // Both valid: per-channel weighted average, in single precision (the codes keep 0.034%; float keeps 1e-7).
  const float w_surfel = LogCode16::DecodeFloat(colour->c1), w_input = static_cast<float>(observation.weight);
  const float total = w_surfel + w_input;
  const float a = w_surfel / total, b = w_input / total;
  const std::uint16_t c1 = LogCode16::EncodeFloat(total);
  colour->c1 = c1 > 0 ? c1 : 1;  // a valid colour keeps c1 > 0
  colour->c2 = LogCode16::EncodeFloat(a * LogCode16::DecodeFloat(colour->c2) + b * observation.radiance.x());
  colour->c3 = LogCode16::EncodeFloat(a * LogCode16::DecodeFloat(colour->c3) + b * observation.radiance.y());
  colour->c4 = LogCode16::EncodeFloat(a * LogCode16::DecodeFloat(colour->c4) + b * observation.radiance.z());
}

// Eq. (5): 0 for a valid colour, +shortest exposure (ms) if always overexposed, -longest if always
// underexposed; 0 for a colour never observed.
double Saturation(const HdrColour& colour);

}  // namespace hdrslam
