// hdrslam-evaluate's command line: its subcommands and flags bound to the library's options (eval/evaluation.h),
// and the one place that writes a report (all outputs atomic, together, only after every number was computed).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "hdrslam/eval/evaluation.h"
#include "hdrslam/eval/evaluation_report.h"
#include "hdrslam/eval/mesh_evaluation.h"
#include "hdrslam/export/hdr_merge.h"

namespace hdrslam {

struct EvaluateCli {
  std::filesystem::path json, plots;   // --json, --plot
  std::filesystem::path first, second;  // the positional files: GROUNDTRUTH TRAJECTORY, MODEL, CANDIDATE TRUTH, LIST
  bool overwrite = false;
  TrajectoryMetricsOptions trajectory;
  std::vector<std::string> deltas = {"1f", "1s"};
  ColourInputs colour;                  // all but the model (`first`)
  ModelEvaluationOptions model_options;
  SeenSurfaceOptions seen_options = SensorSeenSurfaceOptions();
  std::filesystem::path stack_crf, stack_vignetting;
  CLI::App *ate = nullptr, *rpe = nullptr, *colour_command = nullptr, *crf = nullptr, *vignetting = nullptr,
           *stack = nullptr, *mesh = nullptr;
  MeshEvaluationOptions mesh_options;  // the mesh subcommand (tools/evaluate_mesh_cli.h)
};

// Adds the subcommands ate, rpe, colour, crf, vignetting and stack with their flags, bound to `cli`.
void AddEvaluateCommands(CLI::App& app, EvaluateCli& cli);

// --json, --plot and --overwrite on a subcommand.
void AddReportOutputs(CLI::App* sub, EvaluateCli& cli);

// Writes `json_path` ("-": stdout; empty: none) and the plots into `plot_dir` (created; empty: none), all
// through temporaries renamed at the end, then prints the table. No output may be one of `inputs`; an existing
// output file is refused unless `overwrite` (util/output_paths.h).
void WriteEvaluationReport(const EvaluationReport& report, const std::filesystem::path& json_path,
                           const std::filesystem::path& plot_dir, bool overwrite,
                           const std::vector<std::filesystem::path>& inputs);

// The stack subcommand's report (export's StackConsistencyResult, which eval/ cannot include).
EvaluationReport StackReport(const StackConsistencyResult& result);

}  // namespace hdrslam
