// hdrslam-evaluate's reports: each evaluation (eval/evaluation.h) as a human table, a JSON document and PNG
// plots, computed here and written by the tool.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/eval/evaluation.h"

namespace hdrslam {

struct EvaluationReport {
  std::string table;                                     // printed to stdout (stderr with --json -)
  nlohmann::json json;
  std::vector<std::pair<std::string, cv::Mat>> plots;    // file name in --plot DIR, RGB image
};

// Table cells: a fraction as "12.34%"; kNotAvailableCell where nothing was measured.
std::string PercentCell(double fraction, int decimals = 2);
inline constexpr const char* kNotAvailableCell = "n/a";
// A histogram of the finite values whose x range ends at their 99th percentile (the rest in the last bin).
cv::Mat ReportHistogram(const std::string& title, const std::string& x_label, const std::vector<double>& values);

EvaluationReport AteReport(const TrajectoryMetrics& metrics, const std::vector<StampedPose>& estimate,
                           const std::vector<StampedPose>& truth, const TrajectoryMetricsOptions& options);
// One evaluation per delta, in order.
EvaluationReport RpeReport(const std::vector<std::pair<RpeDelta, TrajectoryMetrics>>& metrics,
                           const TrajectoryMetricsOptions& options);
// Rows with nothing to measure print "n/a" and are null in the JSON.
EvaluationReport ColourReport(const ModelEvaluation& evaluation);
EvaluationReport CrfReport(const CrfError& error, const InverseResponse& candidate, const InverseResponse& truth,
                           const std::string& truth_label);
EvaluationReport VignettingReport(const VignettingError& error);

}  // namespace hdrslam
