// The 64-bit HDR colour: code precision over its range, the four fusion cases of section 4.4 with eq. (4), the
// flag switch, and eq. (5).
#include "hdrslam/slam/hdr_colour.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace hdrslam {
namespace {

TEST(LogCode16, RelativeErrorBelowAThousandthOverAMillionToOne) {
  EXPECT_LT(LogCode16::MaxRelativeError(), 0.001);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> log10(-6.0, 6.0);  // 1e12:1, more than the 1e6:1 asked for
  double worst = 0.0;
  for (int i = 0; i < 100000; ++i) {
    const double v = std::pow(10.0, log10(rng));
    worst = std::max(worst, std::abs(LogCode16::Decode(LogCode16::Encode(v)) / v - 1.0));
  }
  EXPECT_LE(worst, LogCode16::MaxRelativeError() * (1 + 1e-9));
  EXPECT_GT(worst, 0.5 * LogCode16::MaxRelativeError());  // the bound is tight, the codes are really 16-bit
  EXPECT_EQ(LogCode16::Encode(0.0), 0);
  EXPECT_EQ(LogCode16::Encode(-1.0), 0);
  EXPECT_EQ(LogCode16::Encode(std::nan("")), 0);
  EXPECT_EQ(LogCode16::Decode(0), 0.0);
  EXPECT_EQ(LogCode16::Encode(1e30), LogCode16::kMaxCode);  // clamped, not wrapped
  EXPECT_EQ(LogCode16::Encode(1e-30), 1);
  // Monotone, so min/max on codes are min/max on values (eq. 4 works on codes).
  EXPECT_LT(LogCode16::Encode(10.0), LogCode16::Encode(10.01));
}

// The single-precision encoding that fusion uses agrees with the double one except within float rounding of a
// code's rounding boundary, where it may pick the neighbouring code; its error stays within the bound.
TEST(LogCode16, FloatEncodingAgreesWithTheDoubleOne) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> log10(-9.0, 9.0);
  int differ = 0;
  double worst = 0.0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const float v = static_cast<float>(std::pow(10.0, log10(rng)));
    const int exact = LogCode16::Encode(v), fast = LogCode16::EncodeFloat(v);
    ASSERT_LE(std::abs(exact - fast), 1) << v;
    differ += exact != fast;
    worst = std::max(worst, std::abs(static_cast<double>(LogCode16::DecodeFloat(LogCode16::EncodeFloat(v))) / v - 1.0));
    EXPECT_EQ(LogCode16::DecodeFloat(static_cast<std::uint16_t>(exact)), static_cast<float>(LogCode16::Decode(exact)));
  }
  // log2f is good to about an ulp of log2 v (<= 2^-18 for |log2 v| < 32), 2e-3 of a code step: the codes may
  // differ for a few tenths of a percent of the values.
  EXPECT_LT(differ, n / 100);
  EXPECT_LE(worst, LogCode16::MaxRelativeError() + 2e-6);
  EXPECT_EQ(LogCode16::EncodeFloat(0.0f), 0);
  EXPECT_EQ(LogCode16::EncodeFloat(-1.0f), 0);
  EXPECT_EQ(LogCode16::EncodeFloat(std::nanf("")), 0);
  EXPECT_EQ(LogCode16::EncodeFloat(1e38f), LogCode16::kMaxCode);
  EXPECT_EQ(LogCode16::EncodeFloat(1e-38f), 1);
}

ColourObservation Valid(float r, float g, float b, double weight) {
  ColourObservation o;
  o.radiance = {r, g, b};
  o.weight = weight;
  return o;
}
ColourObservation Invalid(ColourState state, double exposure_ms) {
  ColourObservation o;
  o.state = state;
  o.exposure_ms = exposure_ms;
  return o;
}

TEST(FuseColour, BothInvalidTracksTheExposureBoundsOfEq4) {
  HdrColour c;
  EXPECT_TRUE(c.unobserved());
  EXPECT_EQ(Saturation(c), 0.0);
  FuseColour(Invalid(ColourState::kOver, 10.0), &c);
  FuseColour(Invalid(ColourState::kOver, 2.5), &c);
  FuseColour(Invalid(ColourState::kOver, 40.0), &c);
  EXPECT_FALSE(c.valid());
  EXPECT_TRUE(c.overexposed());
  EXPECT_NEAR(c.shortest_exposure_ms(), 2.5, 2.5 * 1e-3);
  EXPECT_NEAR(c.longest_exposure_ms(), 40.0, 40.0 * 1e-3);
  EXPECT_NEAR(Saturation(c), 2.5, 2.5 * 1e-3);  // eq. (5): +shortest for always overexposed
  EXPECT_EQ(c.c4, 0);
}

TEST(FuseColour, TheOtherFlagRestartsTheBounds) {
  HdrColour c;
  FuseColour(Invalid(ColourState::kOver, 5.0), &c);
  FuseColour(Invalid(ColourState::kOver, 1.0), &c);
  FuseColour(Invalid(ColourState::kUnder, 20.0), &c);  // under after over: c4 = 1, c2 = c3 = t
  EXPECT_TRUE(c.underexposed());
  EXPECT_EQ(c.c4, 1);
  EXPECT_EQ(c.c2, c.c3);
  EXPECT_NEAR(c.longest_exposure_ms(), 20.0, 20.0 * 1e-3);
  FuseColour(Invalid(ColourState::kUnder, 80.0), &c);
  EXPECT_NEAR(Saturation(c), -80.0, 80.0 * 1e-3);  // eq. (5): -longest for always underexposed
  EXPECT_NEAR(c.shortest_exposure_ms(), 20.0, 20.0 * 1e-3);
}

TEST(FuseColour, ValidOverwritesInvalidAndInvalidNeverTouchesValid) {
  HdrColour c;
  FuseColour(Invalid(ColourState::kUnder, 33.0), &c);
  FuseColour(Valid(0.5f, 0.25f, 0.125f, 2.0), &c);
  ASSERT_TRUE(c.valid());
  EXPECT_NEAR(c.confidence(), 2.0, 2e-3);
  EXPECT_NEAR(c.radiance().x(), 0.5, 0.5e-3);
  EXPECT_NEAR(c.radiance().z(), 0.125, 0.125e-3);
  EXPECT_EQ(Saturation(c), 0.0);
  const HdrColour before = c;
  FuseColour(Invalid(ColourState::kOver, 0.1), &c);
  FuseColour(Invalid(ColourState::kUnder, 100.0), &c);
  EXPECT_EQ(c.c1, before.c1);
  EXPECT_EQ(c.c2, before.c2);
  EXPECT_EQ(c.c3, before.c3);
  EXPECT_EQ(c.c4, before.c4);
}

TEST(FuseColour, BothValidIsTheConfidenceWeightedMeanPerChannel) {
  HdrColour c;
  FuseColour(Valid(1.0f, 10.0f, 100.0f, 1.0), &c);
  FuseColour(Valid(3.0f, 20.0f, 400.0f, 3.0), &c);
  EXPECT_NEAR(c.confidence(), 4.0, 4e-3);
  EXPECT_NEAR(c.radiance().x(), (1.0 + 9.0) / 4, 2.5e-3);
  EXPECT_NEAR(c.radiance().y(), (10.0 + 60.0) / 4, 17.5e-3);
  EXPECT_NEAR(c.radiance().z(), (100.0 + 1200.0) / 4, 325e-3);
  // Many equal-weight noisy observations: the running mean stays within the code's precision of the true mean
  // (no drift from re-encoding after every update beyond a few codes).
  HdrColour m;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.05);
  double sum = 0.0;
  const int n = 500;
  for (int i = 0; i < n; ++i) {
    const double v = 2.0 * (1.0 + noise(rng));
    sum += v;
    FuseColour(Valid(static_cast<float>(v), 1.0f, 1.0f, 1.0), &m);
  }
  EXPECT_NEAR(m.radiance().x() / (sum / n), 1.0, 0.005);
  EXPECT_NEAR(m.confidence(), n, n * 0.01);
}

}  // namespace
}  // namespace hdrslam
