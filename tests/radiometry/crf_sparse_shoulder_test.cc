// Sparse shoulders and unobserved top levels of the CRF fit (issue 21, item 2): observations masked only because
// another channel is overexposed are admitted at a channel's sparse levels, levels above a channel's highest
// observation are continued by a polynomial chosen on the channel's own top levels, and the prior's bound at sparse
// levels is chosen on held-out pixels (all three opt-in). Simulated stacks of known truth, fixed seeds.
#include <cmath>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/crf_internal.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/calibration_stack.h"
#include "support/calibration_stacks.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::SmallCrfStack;
using testing::SparseShoulderModel;

// Gammas 1.8/2.2/2.6 with knees at 0.8/0.75/0.7 and an asymptotic shoulder above (crf_bench's gamma-channels):
// under the all-channel saturation mask blue never gets above level ~236.
CameraResponseModel GammaChannelsModel() {
  CameraResponseModel model;
  const double b[3] = {1.8, 2.2, 2.6}, c[3] = {2.0, 3.0, 4.0}, knee[3] = {0.8, 0.75, 0.7};
  for (int ch = 0; ch < 3; ++ch) model.channels[ch] = {ResponseShape::kGammaKnee, 4.0, b[ch], c[ch], knee[ch]};
  return model;
}

// Cross-saturated observations admitted (the default) and masked (the fit before issue 21).
CrfCalibrationOptions Admitting() {
  CrfCalibrationOptions options;
  options.admit_cross_saturated = true;
  return options;
}

// The fit before issue 21's sparse-level work.
CrfCalibrationOptions Before() {
  CrfCalibrationOptions options;
  options.admit_cross_saturated = false;
  options.extend_unobserved_levels = false;
  options.prior_cross_validation_folds = 0;
  return options;
}

CrfError TruthError(const CrfCalibrationResult& result, const CameraResponseModel& model) {
  return CompareInverseResponse(result.response.table(), model.ToInverseResponse().table(), 5, 250);
}

void ExpectNonDecreasing(const InverseResponse& response) {
  for (int c = 0; c < 3; ++c)
    for (int i = 1; i < 256; ++i) ASSERT_GE(response(c, i), response(c, i - 1)) << "channel " << c << " level " << i;
}

// 64x64, three images: on the right half red and green at 100 and blue spread over levels 1..200 (about 30
// observations each); on the left half red overexposed (255), green 100, and blue 240 (a level no unmasked
// pixel has) in the top rows, 100 (a dense level) in the bottom rows; blue itself overexposed at (5, 5).
std::vector<cv::Mat> CrossSaturatedImages() {
  std::vector<cv::Mat> images;
  for (int k = 0; k < 3; ++k) {
    cv::Mat image(64, 64, CV_8UC3);
    for (int y = 0; y < 64; ++y) {
      for (int x = 0; x < 64; ++x) {
        auto& rgb = image.at<cv::Vec3b>(y, x);
        if (x >= 32) rgb = cv::Vec3b(100, 100, static_cast<std::uint8_t>(1 + (y * 64 + x + 7 * k) % 200));
        else rgb = cv::Vec3b(255, 100, y < 32 ? 240 : 100);
      }
    }
    image.at<cv::Vec3b>(5, 5) = cv::Vec3b(255, 100, 255);
    images.push_back(image);
  }
  return images;
}

bool Masked(const std::vector<cv::Mat>& masks, int k, int y, int x, int c) {
  return masks[k].at<std::uint8_t>(y, x) >> c & 1;
}

// Blue has candidates (masked only by red's overexposure) on level 240, which no unmasked blue pixel has: it
// takes them back at every level, 100 included; green's candidates all lie on its one dense level (100), so green
// keeps the strict mask.
TEST(CrossSaturated, AdmittedAtEveryLevelOfAChannelWithCandidatesOnASparseLevel) {
  const std::vector<cv::Mat> images = CrossSaturatedImages();
  CrfCalibrationOptions options;
  std::vector<cv::Mat> masks = crf_internal::SaturationMasks(images, 254, 0);
  const std::array<int, 3> admitted = crf_internal::AdmitCrossSaturated(images, masks, 1, 254, 0, options);
  for (int k = 0; k < 3; ++k) {
    EXPECT_FALSE(Masked(masks, k, 10, 10, 2)) << "blue at 240, a sparse level: admitted";
    EXPECT_FALSE(Masked(masks, k, 40, 10, 2)) << "blue at 100, a dense level of a channel admitted: admitted";
    EXPECT_TRUE(Masked(masks, k, 10, 10, 1)) << "green has no candidate on a sparse level: stays masked";
    EXPECT_TRUE(Masked(masks, k, 10, 10, 0)) << "red is itself overexposed";
    EXPECT_TRUE(Masked(masks, k, 5, 5, 2)) << "blue is itself overexposed";
    EXPECT_FALSE(Masked(masks, k, 10, 40, 2)) << "never masked";
  }
  EXPECT_EQ(admitted[0], 0);
  EXPECT_EQ(admitted[1], 0);
  EXPECT_EQ(admitted[2], 3 * (64 * 32 - 1));  // the left half less (5, 5), where blue is overexposed
}

TEST(CrossSaturated, ObservationsNextToTheChannelsOwnOverexposureStayMasked) {
  const std::vector<cv::Mat> images = CrossSaturatedImages();
  std::vector<cv::Mat> masks = crf_internal::SaturationMasks(images, 254, 2);
  crf_internal::AdmitCrossSaturated(images, masks, 1, 254, 2, CrfCalibrationOptions{});
  EXPECT_TRUE(Masked(masks, 0, 5, 7, 2)) << "within 2 px of blue's own overexposure (blooming)";
  EXPECT_FALSE(Masked(masks, 0, 5, 9, 2));
  EXPECT_FALSE(Masked(masks, 0, 12, 20, 2));
}

// g = log U of U = x^2.2 (x = level / 255) up to level 230, counts 0 above, where g is garbage.
struct UnobservedTop {
  std::vector<double> g, counts, truth;
};
UnobservedTop PowerCurveObservedTo(int top, double noise_sigma, std::uint64_t seed) {
  UnobservedTop curve{std::vector<double>(256, 0.0), std::vector<double>(256, 0.0), std::vector<double>(256, 0.0)};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma);
  for (int level = 1; level <= 254; ++level) {
    curve.truth[level] = 2.2 * std::log(level / 255.0);
    curve.g[level] = level <= top ? curve.truth[level] + noise(rng) : -5.0;
    curve.counts[level] = level <= top ? 1000.0 : 0.0;
  }
  return curve;
}

// Max |U - U_true| over levels (top, 254], as a share of U_true's range over [5, 250], U matched at `top`.
double ContinuationError(const UnobservedTop& curve, int top) {
  const double range = std::exp(curve.truth[250]) - std::exp(curve.truth[5]);
  double worst = 0.0;
  for (int level = top + 1; level <= 254; ++level) {
    const double u = std::exp(curve.g[level] - curve.g[top] + curve.truth[top]);
    worst = std::max(worst, std::abs(u - std::exp(curve.truth[level])) / range);
  }
  return worst;
}

TEST(ExtendBeyondObserved, ContinuesASmoothCurveFromTheLevelsBelow) {
  UnobservedTop curve = PowerCurveObservedTo(230, 0.0, 1);
  SparseLevelModel model;
  crf_internal::ExtendBeyondObserved(curve.counts, 1, 254, curve.g, model);
  EXPECT_EQ(model.observed_max, 230);
  EXPECT_GE(model.extrapolation_order, 1);
  EXPECT_LE(model.extrapolation_order, 3);
  // A polynomial of order <= 3 over 24 levels of x^2.2, carried 24 levels on: exact to ~1e-4 of the range.
  EXPECT_LT(ContinuationError(curve, 230), 0.001);
  for (int level = 231; level <= 254; ++level) EXPECT_GE(curve.g[level], curve.g[level - 1]) << level;
}

TEST(ExtendBeyondObserved, WithNoiseStaysIncreasing) {
  // Per-level noise of 0.002 log units: the continuation amplifies it (up to 6% of range 24 levels on, at seeds
  // 1-4: the reason it is opt-in), but it stays a non-decreasing continuation of the observed curve.
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    UnobservedTop curve = PowerCurveObservedTo(230, 0.002, seed);
    SparseLevelModel model;
    crf_internal::ExtendBeyondObserved(curve.counts, 1, 254, curve.g, model);
    EXPECT_GE(model.extrapolation_order, 1) << seed;
    EXPECT_GT(model.extrapolation_held_out_error, 0.0) << seed;
    for (int level = 232; level <= 254; ++level) EXPECT_GE(curve.g[level], curve.g[level - 1]) << level;
    EXPECT_NEAR(curve.g[231], curve.g[230], 0.05) << "joins the observed curve";
  }
}

TEST(ExtendBeyondObserved, NoOpWhenTheChannelIsObservedToTheTop) {
  UnobservedTop curve = PowerCurveObservedTo(254, 0.0, 1);
  const std::vector<double> before = curve.g;
  SparseLevelModel model;
  crf_internal::ExtendBeyondObserved(curve.counts, 1, 254, curve.g, model);
  EXPECT_EQ(model.observed_max, 254);
  EXPECT_EQ(model.extrapolation_order, 0);
  EXPECT_EQ(curve.g, before);
}

// Measured on SmallCrfStack seeds 1-4 (160x120, 14 exposures, the default noise), blue's max error over levels
// 5..250: the sparse shoulder 1.5-3.5% (before: 3.9-7.5%, ours / before 0.28-0.62), gamma-channels 0.06-0.21%
// (before: 22-25%, its top levels unobserved). Bounds: 2x the worst seed, and for the shoulder also half the
// fit before on the seed tested (measured 0.38 there), so that a return to the old masking fails.
TEST(SparseShoulder, CrossSaturatedObservationsCarryTheBlueShoulder) {
  const CameraResponseModel model = SparseShoulderModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(3));
  const CrfCalibrationResult ours = CalibrateCrf(stack.images, stack.exposures_ms, Admitting());
  const CrfCalibrationResult before = CalibrateCrf(stack.images, stack.exposures_ms, Before());
  ASSERT_TRUE(ours.ok) << ours.message;
  ASSERT_TRUE(before.ok) << before.message;
  EXPECT_GT(ours.cross_saturated_admitted[2], 0);
  EXPECT_EQ(before.cross_saturated_admitted[2], 0);
  EXPECT_EQ(ours.cross_saturated_admitted[0], 0) << "red is the most sensitive channel: no sparse shoulder";
  const double ours_blue = TruthError(ours, model).max_relative[2], before_blue = TruthError(before, model).max_relative[2];
  EXPECT_LT(ours_blue, 0.07) << "before " << before_blue;
  EXPECT_LT(ours_blue, 0.5 * before_blue);
  ExpectNonDecreasing(ours.response);
  EXPECT_EQ(ours.ToJson()["cross_saturated_admitted"][2], ours.cross_saturated_admitted[2]);
}

TEST(SparseShoulder, BlueTopLevelsAreObservedInsteadOfExtrapolated) {
  const CameraResponseModel model = GammaChannelsModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(1));
  const CrfCalibrationResult ours = CalibrateCrf(stack.images, stack.exposures_ms, Admitting());
  const CrfCalibrationResult before = CalibrateCrf(stack.images, stack.exposures_ms, Before());
  ASSERT_TRUE(ours.ok) << ours.message;
  // The stack is what it claims: under the all-channel mask blue never gets near the top of the valid range.
  EXPECT_LT(before.sparse_model[2].observed_max, before.response.valid_max() - 10);
  EXPECT_GT(TruthError(before, model).max_relative[2], 0.1);
  EXPECT_EQ(ours.sparse_model[2].observed_max, ours.response.valid_max());
  EXPECT_LT(TruthError(ours, model).max_relative[2], 0.005) << TruthError(ours, model).BriefReport();
}

TEST(SparseShoulder, OptInPriorBoundIsChosenOnHeldOutPixelsAndNotWorse) {
  // Without the cross-saturated observations blue keeps a sparse shoulder in pass 2; on seed 2 the
  // cross-validation bounds the prior (0.1x the data there) and blue's error falls from 5.6% to 3.8% of range.
  const CameraResponseModel model = SparseShoulderModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(2));
  CrfCalibrationOptions bounded = Before();
  bounded.prior_cross_validation_folds = 3;
  const CrfCalibrationResult ours = CalibrateCrf(stack.images, stack.exposures_ms, bounded);
  const CrfCalibrationResult before = CalibrateCrf(stack.images, stack.exposures_ms, Before());
  ASSERT_TRUE(ours.ok) << ours.message;
  const SparseLevelModel& blue = ours.sparse_model[2];
  EXPECT_GT(blue.prior_held_out_pixels, static_cast<int>(stack.images[0].total()) / 2)
      << "each pixel with two valid observations is held out once";
  EXPECT_LE(blue.prior_held_out_error, blue.prior_held_out_error_usual);
  EXPECT_GT(blue.prior_ratio, 0.0);
  EXPECT_THAT(ours.BriefReport(), HasSubstr("prior bound"));
  // Not worse than the usual prior beyond one seed's noise (0.05% of range), and here better.
  EXPECT_LT(TruthError(ours, model).max_relative[2], TruthError(before, model).max_relative[2]);
  // Cross-validation off: nothing chosen, nothing claimed.
  for (const SparseLevelModel& m : before.sparse_model) {
    EXPECT_EQ(m.prior_ratio, 0.0);
    EXPECT_EQ(m.prior_held_out_pixels, 0);
  }
}

TEST(SparseShoulder, OptInContinuationCarriesUnobservedTopLevels) {
  const CameraResponseModel model = GammaChannelsModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(1));
  CrfCalibrationOptions extend = Before();
  extend.extend_unobserved_levels = true;
  const CrfCalibrationResult result = CalibrateCrf(stack.images, stack.exposures_ms, extend);
  ASSERT_TRUE(result.ok) << result.message;
  const SparseLevelModel& blue = result.sparse_model[2];
  EXPECT_LT(blue.observed_max, result.response.valid_max());
  EXPECT_GE(blue.extrapolation_order, 1);
  EXPECT_THAT(result.BriefReport(), HasSubstr(fmt::format("levels {}+ continued", blue.observed_max + 1)));
  EXPECT_EQ(result.ToJson()["channels"]["B"]["sparse_level_model"]["extrapolation_order"], blue.extrapolation_order);
  ExpectNonDecreasing(result.response);
}

TEST(SparseShoulder, OptionsCheckNamesTheNewFields) {
  CrfCalibrationOptions options;
  options.prior_cross_validation_folds = 1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("prior_cross_validation_folds"));
}

}  // namespace
}  // namespace hdrslam
