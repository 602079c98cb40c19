// hdrslam-evaluate's reports: each subcommand's results as a human table, a JSON document and PNG plots, and
// the one place that writes them (all outputs atomic, together, only after every number was computed).
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/eval/model_evaluation.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/export/hdr_merge.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

struct EvaluationReport {
  std::string table;                                     // printed to stdout (stderr with --json -)
  nlohmann::json json;
  std::vector<std::pair<std::string, cv::Mat>> plots;    // file name in --plot DIR, RGB image
};

// Writes `json_path` ("-": stdout; empty: none) and the plots into `plot_dir` (created; empty: none), all
// through temporaries renamed at the end, then prints the table. No output may be one of `inputs`; an existing
// output file is refused unless `overwrite` (util/output_paths.h).
void WriteEvaluationReport(const EvaluationReport& report, const std::filesystem::path& json_path,
                           const std::filesystem::path& plot_dir, bool overwrite,
                           const std::vector<std::filesystem::path>& inputs);

// An RPE interval: "5f" (frames) or "1s" / "0.5s" (seconds). Throws CLI-independent hdrslam::Error otherwise.
struct RpeDelta {
  double value = 1.0;
  bool seconds = false;
  std::string ToString() const;
};
RpeDelta ParseRpeDelta(const std::string& text);

EvaluationReport AteReport(const TrajectoryMetrics& metrics, const std::vector<StampedPose>& estimate,
                           const std::vector<StampedPose>& truth, const TrajectoryMetricsOptions& options);
// One evaluation per delta, in order.
EvaluationReport RpeReport(const std::vector<std::pair<RpeDelta, TrajectoryMetrics>>& metrics,
                           const TrajectoryMetricsOptions& options);
// Whether a radiance error measured anything: some surfel evaluated, and most valid surfels had a true surface
// within the tolerance (else the model is not in the truth's world frame).
bool RadianceMeasured(const RadianceErrorResult& radiance);
// Why the evaluation as a whole is empty (no surfel evaluated, the model far from the truth), or "" if it is not.
std::string ColourEmptyReason(const ModelEvaluation& evaluation, double tolerance_m);
// Rows with nothing to measure print "n/a" and are null in the JSON.
EvaluationReport ColourReport(const ModelEvaluation& evaluation);
EvaluationReport CrfReport(const CrfError& error, const InverseResponse& candidate, const InverseResponse& truth,
                           const std::string& truth_label);
EvaluationReport VignettingReport(const VignettingError& error);
EvaluationReport StackReport(const StackConsistencyResult& result);

}  // namespace hdrslam
