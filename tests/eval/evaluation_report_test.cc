// The reports of hdrslam-evaluate: what was not measured prints "n/a" and is null in the JSON, one RPE row
// per delta, and the plots each report names.
#include "hdrslam/eval/evaluation_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using ::testing::Not;

TEST(EvaluationReportTest, PercentCells) {
  EXPECT_EQ(PercentCell(0.12345), "12.35%");
  EXPECT_EQ(PercentCell(0.5, 0), "50%");
  EXPECT_STREQ(kNotAvailableCell, "n/a");
}

TEST(EvaluationReportTest, UnmeasuredRadianceIsNotAvailableAndNull) {
  ModelEvaluation e;
  e.surfels = 3, e.underexposed = 3, e.class_basis = "evaluated surfels";
  const EvaluationReport report = ColourReport(e);
  EXPECT_THAT(report.table, HasSubstr("n/a"));
  EXPECT_THAT(report.table, HasSubstr("by true luminance (terciles of the evaluated surfels)"));
  EXPECT_TRUE(report.json["radiance_error"]["median"].is_null());
  EXPECT_TRUE(report.json["radiance_error_global_scale"]["channel_scale"].is_null());
  ASSERT_EQ(report.plots.size(), 2u);
  EXPECT_EQ(report.plots[0].first, "colour_error_histogram.png");
  EXPECT_EQ(report.plots[1].first, "surface_distance_histogram.png");
}

TEST(EvaluationReportTest, OneRpeRowPerDeltaAndNullForNoPairs) {
  TrajectoryMetrics with_pairs, without;
  with_pairs.num_associated = without.num_associated = 10;
  with_pairs.rpe_m = ErrorStatistics::Of({0.001, 0.002});
  with_pairs.rpe_deg = ErrorStatistics::Of({0.1, 0.2});
  with_pairs.rpe_errors_m = {0.001, 0.002};
  with_pairs.rpe_errors_deg = {0.1, 0.2};
  const EvaluationReport report =
      RpeReport({{ParseRpeDelta("1f"), with_pairs}, {ParseRpeDelta("2s"), without}}, TrajectoryMetricsOptions{});
  EXPECT_THAT(report.table, HasSubstr("10 of 0 estimated poses associated"));
  EXPECT_THAT(report.table, HasSubstr("1f"));
  EXPECT_THAT(report.table, HasSubstr("2s"));
  ASSERT_EQ(report.json["deltas"].size(), 2u);
  EXPECT_EQ(report.json["deltas"][0]["pairs"], 2);
  EXPECT_EQ(report.json["deltas"][1]["unit"], "s");
  EXPECT_TRUE(report.json["deltas"][1]["translation_m"].is_null());
  EXPECT_THAT(report.json["deltas"][0]["translation_m"].dump(), Not(HasSubstr("null")));
  ASSERT_EQ(report.plots.size(), 1u);
  EXPECT_EQ(report.plots[0].first, "rpe_histogram.png");
}

TEST(EvaluationReportTest, HistogramOfNoValuesIsStillAPlot) {
  const cv::Mat plot = ReportHistogram("empty", "x", {});
  EXPECT_FALSE(plot.empty());
  EXPECT_EQ(plot.type(), CV_8UC3);
}

}  // namespace
}  // namespace hdrslam
