// Eq. (6) on hand-made saturation maps: the vote's sign, the centre and closeness weighting, the keep band and
// the hard limits.
#include "hdrslam/slam/exposure_control.h"

#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"

namespace hdrslam {
namespace {

cv::Mat Empty() { return cv::Mat::zeros(48, 64, CV_32F); }

TEST(MapExposure, OverexposedShortensUnderexposedLengthens) {
  cv::Mat over = Empty(), under = Empty();
  over(cv::Rect(20, 14, 24, 20)).setTo(5.0f);     // always overexposed, shortest seen 5 ms
  under(cv::Rect(20, 14, 24, 20)).setTo(-20.0f);  // always underexposed, longest seen 20 ms
  const MapExposureResult shorter = ChooseNextExposure(over, 10.0);
  EXPECT_EQ(shorter.decision, ExposureDecision::kDecrease);
  EXPECT_DOUBLE_EQ(shorter.next_exposure_ms, 10.0 / 1.25);
  EXPECT_EQ(shorter.saturated_pixels, 24 * 20);
  const MapExposureResult longer = ChooseNextExposure(under, 10.0);
  EXPECT_EQ(longer.decision, ExposureDecision::kIncrease);
  EXPECT_DOUBLE_EQ(longer.next_exposure_ms, 12.5);
  const MapExposureResult none = ChooseNextExposure(Empty(), 10.0);
  EXPECT_EQ(none.decision, ExposureDecision::kKeep);
  EXPECT_DOUBLE_EQ(none.next_exposure_ms, 10.0);
}

TEST(MapExposure, WeightsFollowEq6) {
  // exp(1/d) with d = 1 + stops: a pixel at the current exposure weighs e, one 3 stops away e^(1/4).
  EXPECT_NEAR(MapExposureWeight(10.0, 10.0, 0.0, 0.5), std::exp(1.0), 1e-12);
  EXPECT_NEAR(MapExposureWeight(-80.0, 10.0, 0.0, 0.5), std::exp(0.25), 1e-12);
  EXPECT_NEAR(MapExposureWeight(1.25, 10.0, 0.0, 0.5), std::exp(0.25), 1e-12);
  // Centre weighting: at gamma = sigma the weight drops by exp(-1/2).
  EXPECT_NEAR(MapExposureWeight(10.0, 10.0, 0.5, 0.5), std::exp(1.0) * std::exp(-0.5), 1e-12);
}

TEST(MapExposure, CentreAndSmallChangesWin) {
  // One overexposed pixel at the centre against one underexposed in a corner: the centre wins.
  cv::Mat s = Empty();
  s.at<float>(23, 31) = 10.0f;
  s.at<float>(0, 0) = -10.0f;
  EXPECT_EQ(ChooseNextExposure(s, 10.0).decision, ExposureDecision::kDecrease);
  // Side by side: an overexposed pixel needing 4 stops against an underexposed one needing none.
  cv::Mat t = Empty();
  t.at<float>(23, 31) = 10.0f / 16;
  t.at<float>(23, 32) = -10.0f;
  EXPECT_EQ(ChooseNextExposure(t, 10.0).decision, ExposureDecision::kIncrease);
}

TEST(MapExposure, KeepsWhenTheVoteIsBalancedAndHonoursTheLimits) {
  cv::Mat s = Empty();
  s(cv::Rect(0, 0, 32, 48)).setTo(10.0f);
  s(cv::Rect(32, 0, 32, 48)).setTo(-10.0f);  // mirror image: the votes cancel
  const MapExposureResult balanced = ChooseNextExposure(s, 10.0);
  EXPECT_EQ(balanced.decision, ExposureDecision::kKeep);
  EXPECT_LT(std::abs(balanced.signed_sum), 1e-9 * balanced.weight_sum);
  // Mirrored pairs (equal gamma) cancel; a surplus of 1 overexposed pixel in 101 stays inside the 5% keep band,
  // 20 in 100 do not.
  auto vote = [](int pairs, int extra_over) {
    cv::Mat m = Empty();
    for (int i = 0; i < pairs + extra_over; ++i) {
      const int y = 8 + i % 30, x = 6 + 2 * (i / 30);
      m.at<float>(y, x) = 10.0f;
      if (i < pairs) m.at<float>(y, m.cols - 1 - x) = -10.0f;
    }
    return ChooseNextExposure(m, 10.0).decision;
  };
  EXPECT_EQ(vote(50, 1), ExposureDecision::kKeep);
  EXPECT_EQ(vote(40, 20), ExposureDecision::kDecrease);
  cv::Mat under = Empty();
  under.setTo(-30.0f);
  MapExposureOptions options;
  options.max_exposure_ms = 33.0;
  EXPECT_DOUBLE_EQ(ChooseNextExposure(under, 30.0, options).next_exposure_ms, 33.0);  // 37.5 clamped
  // A surfel overexposed even at the shortest allowed exposure (a lamp bulb) cannot be helped: it does not vote,
  // so the rest of the view decides; likewise underexposed at the longest.
  cv::Mat bulb = Empty();
  bulb(cv::Rect(20, 14, 24, 20)).setTo(options.min_exposure_ms);
  bulb(cv::Rect(0, 0, 4, 4)).setTo(-5.0f);  // a little underexposed corner
  const MapExposureResult pinned = ChooseNextExposure(bulb, 1.0, options);
  EXPECT_EQ(pinned.decision, ExposureDecision::kIncrease);
  EXPECT_EQ(pinned.saturated_pixels, 16);
  cv::Mat dark = Empty();
  dark.setTo(-options.max_exposure_ms);
  EXPECT_EQ(ChooseNextExposure(dark, 20.0, options).decision, ExposureDecision::kKeep);
  options.step = 1.0;
  EXPECT_NE(testing::ErrorOf([&] { ChooseNextExposure(under, 30.0, options); }).find("step"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
