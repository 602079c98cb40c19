#include "hdrslam/eval/calibration_metrics.h"

#include <gtest/gtest.h>

#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

TEST(CompareInverseResponse, PerChannelScaleIsFittedAway) {
  const InverseResponse truth = BuiltinResponseModel("s-curve").ToInverseResponse();
  InverseResponse::Table scaled = truth.table();
  const double scales[3] = {0.5, 2.0, 7.0};
  for (int c = 0; c < 3; ++c)
    for (double& v : scaled[c]) v *= scales[c];
  const CrfError error = CompareInverseResponse(scaled, truth.table());
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(error.scale[c], 1.0 / scales[c], 1e-12);
    EXPECT_NEAR(error.max_relative[c], 0.0, 1e-12);
  }
}

TEST(CompareInverseResponse, MaxErrorIsRelativeToTheTrueRange) {
  // Truth U(I) = I on [5, 250] (range 245); the candidate is off by +2.45 at one level, i.e. 1% of the range.
  // The scale fit moves the rest by a tiny amount, so the max stays within 1e-4 of 1%.
  InverseResponse::Table truth{}, candidate{};
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < 256; ++i) truth[c][i] = candidate[c][i] = i;
  candidate[1][100] += 2.45;
  const CrfError error = CompareInverseResponse(candidate, truth);
  EXPECT_NEAR(error.max_relative[0], 0.0, 1e-12);
  EXPECT_NEAR(error.max_relative[1], 0.01, 1e-4);
  EXPECT_DOUBLE_EQ(error.worst(), error.max_relative[1]);
  EXPECT_GT(error.rms_relative[1], 0.0);
  EXPECT_LT(error.rms_relative[1], error.max_relative[1]);
  // Levels outside [lo, hi] do not count.
  candidate[2][3] += 100.0;
  EXPECT_NEAR(CompareInverseResponse(candidate, truth).max_relative[2], 0.0, 1e-12);
  EXPECT_THROW(CompareInverseResponse(candidate, truth, 10, 5), Error);
}

}  // namespace
}  // namespace hdrslam
