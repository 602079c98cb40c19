#include "evaluate_cli.h"

#include <cstdio>
#include <iostream>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/text_table.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "tool_common.h"

namespace hdrslam {

void AddReportOutputs(CLI::App* sub, EvaluateCli& cli) {
  sub->add_option("--json", cli.json, "Write the numbers as JSON to FILE ('-': stdout); refused if it exists, unless "
                                      "--overwrite");
  sub->add_option("--plot", cli.plots, "Write PNG plots into DIR (created if missing; existing plot files are refused "
                                       "unless --overwrite)");
  sub->add_flag("--overwrite", cli.overwrite, "Replace existing --json and plot files (never one of the inputs)");
}

namespace {

void AddTrajectoryCommands(CLI::App& app, EvaluateCli& cli) {
  cli.ate = app.add_subcommand("ate", "Absolute trajectory error (TUM): timestamps associated, positions "
                                      "aligned by the best rigid transform (Horn), residual lengths in metres");
  cli.rpe = app.add_subcommand("rpe", "Relative pose error (TUM): translation (m) and rotation (deg) of "
                                      "(Q_i^-1 Q_j)^-1 (P_i^-1 P_j) over each --delta");
  for (CLI::App* sub : {cli.ate, cli.rpe}) {
    sub->add_option("GROUNDTRUTH", cli.first, "True trajectory, TUM format ('timestamp tx ty tz qx qy qz qw')")
        ->required();
    sub->add_option("TRAJECTORY", cli.second, "Estimated trajectory, TUM format")->required();
    sub->add_option("--max-difference", cli.trajectory.max_time_difference_s,
                    "Associate poses whose timestamps differ by at most this, seconds")
        ->capture_default_str()->check(CLI::NonNegativeNumber);
    sub->add_option("--offset", cli.trajectory.time_offset_s, "Added to TRAJECTORY's timestamps first, seconds")
        ->capture_default_str();
    AddReportOutputs(sub, cli);
  }
  auto delta_check = [](std::string& text) {
    try {
      ParseRpeDelta(text);
      return std::string();
    } catch (const Error& e) {
      return std::string(e.what());
    }
  };
  cli.rpe->add_option("--delta", cli.deltas, "RPE intervals, each a number and a unit: frames ('1f', '10f') or "
                                             "seconds ('1s', '0.5s'); repeatable")
      ->capture_default_str()->check(CLI::Validator(delta_check, "DELTA"));
}

void AddColourCommand(CLI::App& app, EvaluateCli& cli) {
  CLI::App* colour = cli.colour_command = app.add_subcommand(
      "colour", "A surfel model (hdrslam-reconstruct --world groundtruth) against the simulator's scene: radiance "
                "error, completeness, geometry");
  ColourInputs& in = cli.colour;
  SeenSurfaceOptions& seen = cli.seen_options;
  colour->add_option("MODEL", cli.first, "Surfel PLY of hdrslam-reconstruct, in the truth's world frame")->required();
  colour->add_option("--truth", in.truth, "The true scene: SCENE.yaml or builtin:NAME (e.g. builtin:office) "
                                          "[default: SEQDIR/truth/scene.yaml]");
  colour->add_option("--sequence", in.sequence, "The simulated recording: SEQDIR/camera.yaml and groundtruth.txt "
                                                "give the seen surface (completeness), truth/ the scene and its texel");
  colour->add_option("--poses", in.poses, "True camera poses (TUM) for the seen surface [default: SEQDIR/groundtruth.txt]");
  colour->add_option("--camera", in.camera_yaml, "camera.yaml of those poses [default: SEQDIR/camera.yaml]");
  colour->add_option("--texel", in.texel_m, "Lighting cache spacing of the truth, metres [default: the recording's "
                                            "truth.json, else 0.01]")->check(CLI::Range(1e-4, 10.0));
  colour->add_option("--tolerance", cli.model_options.radiance.surface_tolerance_m,
                     "A valid surfel's truth is the nearest surface point within this, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--radius", cli.model_options.completeness_radius_m,
                     "A seen voxel is covered by a surfel within this, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--max-distance", cli.model_options.max_surface_distance_m,
                     "Surfels farther than this from every true surface are outliers, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--voxel", seen.voxel_m, "Voxel edge of the seen surface, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--stride", seen.pixel_stride, "Seen surface: render every N-th pixel")
      ->capture_default_str()->check(CLI::Range(1, 64));
  colour->add_option("--min-frames", seen.min_frames, "Seen surface: voxels seen in at least N frames")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  colour->add_option("--min-depth", seen.min_depth_m, "Seen surface: the depth sensor's range, near end, metres")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  colour->add_option("--max-depth", seen.max_depth_m, "Seen surface: the depth sensor's range, far end, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--max-incidence", seen.max_incidence_deg,
                     "Seen surface: the depth sensor's largest angle between ray and normal, degrees")
      ->capture_default_str()->check(CLI::Range(0.0, 90.0));
  AddReportOutputs(colour, cli);
}

void AddCalibrationCommands(CLI::App& app, EvaluateCli& cli) {
  cli.crf = app.add_subcommand("crf", "A CRF file against the truth: max and RMS error over the levels valid "
                                      "in both, per-channel scale fitted, relative to the true range");
  cli.vignetting = app.add_subcommand("vignetting", "A vignetting map against the truth: per-pixel RMS of "
                                                    "candidate / truth - 1 per channel");
  for (CLI::App* sub : {cli.crf, cli.vignetting}) {
    sub->add_option("CANDIDATE", cli.first, "The calibrated file")->required();
    sub->add_option("TRUTH", cli.second, "The true file (e.g. SEQDIR/truth/crf_true.txt, vignetting_true.exr)")
        ->required();
    AddReportOutputs(sub, cli);
  }
  cli.stack = app.add_subcommand("stack", "Consistency of a static exposure stack without truth: eq. (2) "
                                          "radiance from neighbouring exposures must agree");
  cli.stack->add_option("LIST", cli.first, "Exposure stack: list file ('path exposure_ms' lines) or sequence "
                                           "directory")->required();
  cli.stack->add_option("--crf", cli.stack_crf, "Inverse response (CRF) file")->required();
  cli.stack->add_option("--vignetting", cli.stack_vignetting,
                        "Vignetting map: EXR, radical .vgn or TUM vignette.png [default: none]");
  AddReportOutputs(cli.stack, cli);
}

}  // namespace

void AddEvaluateCommands(CLI::App& app, EvaluateCli& cli) {
  AddTrajectoryCommands(app, cli);
  AddColourCommand(app, cli);
  AddCalibrationCommands(app, cli);
}

void WriteEvaluationReport(const EvaluationReport& report, const std::filesystem::path& json_path,
                           const std::filesystem::path& plot_dir, bool overwrite,
                           const std::vector<std::filesystem::path>& inputs) {
  const bool json_to_stdout = json_path == "-";
  const bool plot_dir_existed = plot_dir.empty() || std::filesystem::exists(plot_dir);
  try {  // the outputs live in this block: their temporaries are gone when the handler runs
    AtomicOutputs outputs(overwrite, inputs);
    const std::filesystem::path json_temp = json_to_stdout ? std::filesystem::path() : outputs.Add(json_path);
    if (!plot_dir.empty()) PrepareOutputDirectory(plot_dir);
    std::vector<std::filesystem::path> plot_temps;
    for (const auto& [name, image] : report.plots)
      plot_temps.push_back(plot_dir.empty() ? "" : outputs.Add(plot_dir / name));
    if (!json_temp.empty()) WriteTextFileAtomic(json_temp, report.json.dump(2) + "\n");
    if (!plot_dir.empty())
      for (std::size_t i = 0; i < report.plots.size(); ++i) WriteImage(plot_temps[i], report.plots[i].second);
    outputs.CommitAll();
  } catch (...) {
    std::error_code ec;
    if (!plot_dir_existed) std::filesystem::remove(plot_dir, ec);  // ours and empty: no trace of the failed run
    throw;
  }
  // With the JSON on stdout the table goes to stderr, so that stdout parses as JSON.
  std::FILE* table_stream = json_to_stdout ? stderr : stdout;
  std::fputs(report.table.c_str(), table_stream);
  std::fflush(table_stream);
  if (json_to_stdout) std::cout << report.json.dump(2) << std::endl;
}

EvaluationReport StackReport(const StackConsistencyResult& result) {
  EvaluationReport report;
  report.table = "radiance from neighbouring exposures: |L_next - L| / mean, max over channels, pixels valid in both\n";
  std::vector<std::vector<std::string>> rows;
  for (const ExposurePairConsistency& p : result.pairs) {
    const std::string pair = fmt::format("{:g} -> {:g}", p.exposure_ms, p.next_exposure_ms);
    if (p.pixels == 0)  // no pixel valid in both: nothing measured
      rows.push_back({pair, "0", kNotAvailableCell, kNotAvailableCell, kNotAvailableCell});
    else
      rows.push_back({pair, std::to_string(p.pixels),
                      fmt::format("{:.4f} {:.4f} {:.4f}", p.median_ratio[0], p.median_ratio[1], p.median_ratio[2]),
                      PercentCell(p.median), PercentCell(p.p90)});
  }
  rows.push_back({"all", std::to_string(result.pixels), fmt::format("max |ratio - 1| {}", PercentCell(result.worst_ratio_deviation)),
                  PercentCell(result.median), PercentCell(result.p90)});
  report.table += FormatTextTable({"exposures [ms]", "pixels", "median ratio R G B", "median", "p90"}, rows);
  report.json = result.ToJson();
  for (std::size_t k = 0; k < result.pairs.size(); ++k)
    if (result.pairs[k].pixels == 0)
      for (const char* key : {"median_ratio", "median", "p90"}) report.json["pairs"][k][key] = nullptr;
  std::vector<double> percent(result.differences.begin(), result.differences.end());
  for (double& v : percent) v *= 100.0;
  report.plots.emplace_back("stack_histogram.png",
                            ReportHistogram("neighbouring exposures: relative difference", "difference [%]", percent));
  return report;
}

}  // namespace hdrslam
