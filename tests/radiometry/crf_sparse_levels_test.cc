// The sparse-level model of the CRF fit (issue 21, item 2; opt-in, cross_validation_folds > 0): chosen by
// cross-validation on held-out pixels, the same for any thread count, reported, and on a sparse-shoulder stack of
// known truth (simulated, fixed seed) not worse than the smoothness prior alone.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/radiometry/crf_calibration.h"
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

double WorstError(const CrfCalibrationResult& result, const CameraResponseModel& model) {
  return CompareInverseResponse(result.response.table(), model.ToInverseResponse().table(), 5, 250).worst();
}

// Blue's shoulder stays sparse only with the cross-saturated observations masked (crf_sparse_shoulder_test.cc
// tests what admitting them does).
CrfCalibrationOptions PriorOnly() {  // no sparse-level model
  CrfCalibrationOptions options;
  options.admit_cross_saturated = false;
  return options;
}

CrfCalibrationOptions WithModel() {
  CrfCalibrationOptions options = PriorOnly();
  options.cross_validation_folds = 3;
  return options;
}

double TopLevelsShare(const CrfCalibrationResult& result, int c) {
  double total = 0.0, top = 0.0;
  for (int level = 0; level < 256; ++level) {
    total += result.samples_per_level[c][level];
    if (level > result.response.valid_max() - 30) top += result.samples_per_level[c][level];
  }
  return top / total;
}

TEST(SparseLevelModel, SparseShoulderIsCrossValidatedAndNotWorseThanThePriorAlone) {
  const CameraResponseModel model = SparseShoulderModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(3));
  const CrfCalibrationResult ours = CalibrateCrf(stack.images, stack.exposures_ms, WithModel());
  const CrfCalibrationResult prior = CalibrateCrf(stack.images, stack.exposures_ms, PriorOnly());
  ASSERT_TRUE(ours.ok) << ours.message;
  ASSERT_TRUE(prior.ok) << prior.message;
  // The stack is what it claims: blue's top 30 levels hold under 2.5% of its observations, fewer than any other
  // channel's.
  EXPECT_LT(TopLevelsShare(ours, 2), 0.025);
  EXPECT_LT(TopLevelsShare(ours, 2), std::min(TopLevelsShare(ours, 0), TopLevelsShare(ours, 1)));
  // Blue has sparse levels, so the cross-validation ran on held-out pixels and says what it chose.
  const SparseLevelModel& blue = ours.sparse_model[2];
  EXPECT_GT(blue.held_out_observations, 100);
  EXPECT_GT(blue.held_out_error, 0.0);
  EXPECT_LE(blue.held_out_error, blue.held_out_error_prior_only);
  // The chosen candidate only replaces the prior-alone fit when it wins on held-out pixels, so the curve is not
  // worse than that fit's beyond the noise of one seed (the two share sample and pass 2; 0.05% of range).
  EXPECT_LE(WorstError(ours, model), WorstError(prior, model) + 0.0005)
      << "ours " << WorstError(ours, model) << " prior alone " << WorstError(prior, model);
}

TEST(SparseLevelModel, ChoiceIsDeterministicForAnyThreadCount) {
  const CameraResponseModel model = SparseShoulderModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(3));
  CrfCalibrationOptions one_thread = WithModel();
  one_thread.num_threads = 1;
  const CrfCalibrationResult a = CalibrateCrf(stack.images, stack.exposures_ms, one_thread);
  const CrfCalibrationResult b = CalibrateCrf(stack.images, stack.exposures_ms, WithModel());
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(a.sparse_model[c].order, b.sparse_model[c].order);
    EXPECT_EQ(a.sparse_model[c].blend_count, b.sparse_model[c].blend_count);
    EXPECT_EQ(a.sparse_model[c].prior_ratio, b.sparse_model[c].prior_ratio);
    EXPECT_EQ(a.sparse_model[c].carried_levels, b.sparse_model[c].carried_levels);
    EXPECT_EQ(a.sparse_model[c].held_out_error, b.sparse_model[c].held_out_error);
    for (int level = 0; level < 256; ++level) ASSERT_EQ(a.response(c, level), b.response(c, level)) << level;
  }
  EXPECT_EQ(a.BriefReport(false), b.BriefReport(false));
}

TEST(SparseLevelModel, ReportedInTheBriefReportAndTheJson) {
  const CameraResponseModel model = SparseShoulderModel();
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(3));
  const CrfCalibrationResult result = CalibrateCrf(stack.images, stack.exposures_ms, WithModel());
  // Only the channels with something to say are named; blue has the sparse shoulder.
  EXPECT_THAT(result.BriefReport(), HasSubstr("sparse levels "));
  EXPECT_THAT(result.BriefReport(), HasSubstr("B: "));
  EXPECT_THAT(result.BriefReport(), HasSubstr("held-out"));
  const nlohmann::json json = result.ToJson()["channels"]["B"]["sparse_level_model"];
  EXPECT_EQ(json["polynomial_order"], result.sparse_model[2].order);
  EXPECT_EQ(json["carried_levels"].size(), result.sparse_model[2].carried_levels.size());
  EXPECT_EQ(json["held_out_observations"], result.sparse_model[2].held_out_observations);
  EXPECT_DOUBLE_EQ(json["held_out_error_log"].get<double>(), result.sparse_model[2].held_out_error);
  EXPECT_TRUE(json.contains("sparse_prior_ratio"));
  // With the cross-validation off nothing is modelled and nothing is claimed.
  const CrfCalibrationResult off = CalibrateCrf(stack.images, stack.exposures_ms, PriorOnly());
  for (const SparseLevelModel& m : off.sparse_model) {
    EXPECT_EQ(m.order, 0);
    EXPECT_EQ(m.held_out_observations, 0);
    EXPECT_TRUE(m.carried_levels.empty());
  }
}

TEST(SparseLevelModel, OptionsCheckNamesTheNewFields) {
  CrfCalibrationOptions options;
  options.polynomial_min_order = 0;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("polynomial_min_order"));
  options = {};
  options.polynomial_max_order = 2;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("polynomial_max_order"));
  options = {};
  options.blend_counts = {10, -1};
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("blend_counts"));
  options = {};
  options.cross_validation_folds = 1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("cross_validation_folds"));
  options = {};
  options.sparse_prior_ratios = {0.0};
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("sparse_prior_ratios"));
}

}  // namespace
}  // namespace hdrslam
