// hdrslam-evaluate: trajectories (ATE, RPE), surfel models against the simulator's truth, and calibrations
// against truth files or (exposure stacks) against themselves; a table, --json and --plot (docs/evaluate.md).
#include <algorithm>
#include <fstream>

#include <nlohmann/json.hpp>

#include "evaluate_cli.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/util/input_file.h"
#include "tool_common.h"

namespace {
using namespace hdrslam;
namespace fs = std::filesystem;

// "builtin:NAME" or a built-in name, else a scene YAML file.
SceneDescription TruthScene(const std::string& truth) {
  return truth.rfind("builtin:", 0) == 0 ? BuiltinScene(truth.substr(8)) : LoadScene(truth);
}

// The lighting cache spacing the recording was rendered with (truth/truth.json), so RadianceAt equals what
// its frames saw; 0.01 m (the simulator's default) without one.
double RecordingTexel(const fs::path& sequence) {
  const fs::path path = sequence / "truth" / "truth.json";
  if (sequence.empty() || !fs::exists(path)) return SceneOptions{}.cache_texel_m;
  CheckInputFile(path);  // not a FIFO, which would block the read
  std::ifstream in(path);
  const nlohmann::json json = nlohmann::json::parse(in, nullptr, false);
  if (json.is_discarded() || !json.contains("cache_texel_m") || !json["cache_texel_m"].is_number())
    ThrowFileError(path, "expected a JSON object with a number 'cache_texel_m'");
  return json["cache_texel_m"].get<double>();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluate hdrslam's outputs against ground truth (docs/evaluate.md). Every subcommand prints a table "
               "(stdout), writes --json FILE ('-': stdout, the table then goes to stderr) and --plot DIR (PNG)."};
  ToolContext context;
  AddCommonOptions(app, context);
  app.require_subcommand(1);
  fs::path json, plots, first, second;
  bool overwrite = false;
  auto outputs = [&](CLI::App* sub, bool with_plots) {
    sub->add_option("--json", json, "Write the numbers as JSON to FILE ('-': stdout); refused if it exists, unless "
                                    "--overwrite");
    if (with_plots)
      sub->add_option("--plot", plots, "Write PNG plots into DIR (created if missing; existing plot files are refused "
                                       "unless --overwrite)");
    sub->add_flag("--overwrite", overwrite, "Replace existing --json and plot files (never one of the inputs)");
  };

  TrajectoryMetricsOptions trajectory;
  std::vector<std::string> deltas = {"1f", "1s"};
  CLI::App* ate = app.add_subcommand("ate", "Absolute trajectory error (TUM): timestamps associated, positions "
                                            "aligned by the best rigid transform (Horn), residual lengths in metres");
  CLI::App* rpe = app.add_subcommand("rpe", "Relative pose error (TUM): translation (m) and rotation (deg) of "
                                            "(Q_i^-1 Q_j)^-1 (P_i^-1 P_j) over each --delta");
  for (CLI::App* sub : {ate, rpe}) {
    sub->add_option("GROUNDTRUTH", first, "True trajectory, TUM format ('timestamp tx ty tz qx qy qz qw')")->required();
    sub->add_option("TRAJECTORY", second, "Estimated trajectory, TUM format")->required();
    sub->add_option("--max-difference", trajectory.max_time_difference_s,
                    "Associate poses whose timestamps differ by at most this, seconds")
        ->capture_default_str()->check(CLI::NonNegativeNumber);
    sub->add_option("--offset", trajectory.time_offset_s, "Added to TRAJECTORY's timestamps first, seconds")
        ->capture_default_str();
    outputs(sub, true);
  }
  rpe->add_option("--delta", deltas, "RPE intervals, each a number and a unit: frames ('1f', '10f') or seconds "
                                     "('1s', '0.5s'); repeatable")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& text) {
            try {
              ParseRpeDelta(text);
              return std::string();
            } catch (const Error& e) {
              return std::string(e.what());
            }
          },
          "DELTA"));

  std::string truth;
  fs::path sequence, poses, camera_yaml;
  double texel_m = 0.0;
  ModelEvaluationOptions model_options;
  SeenSurfaceOptions seen_options;
  const DepthNoiseOptions depth;
  seen_options.min_depth_m = depth.min_range_m, seen_options.max_depth_m = depth.max_range_m;
  seen_options.max_incidence_deg = depth.max_incidence_deg;
  CLI::App* colour = app.add_subcommand("colour", "A surfel model (hdrslam-reconstruct --world groundtruth) against "
                                                  "the simulator's scene: radiance error, completeness, geometry");
  colour->add_option("MODEL", first, "Surfel PLY of hdrslam-reconstruct, in the truth's world frame")->required();
  colour->add_option("--truth", truth, "The true scene: SCENE.yaml or builtin:NAME (e.g. builtin:office) "
                                       "[default: SEQDIR/truth/scene.yaml]");
  colour->add_option("--sequence", sequence, "The simulated recording: SEQDIR/camera.yaml and groundtruth.txt give "
                                             "the seen surface (completeness), truth/ the scene and its texel");
  colour->add_option("--poses", poses, "True camera poses (TUM) for the seen surface [default: SEQDIR/groundtruth.txt]");
  colour->add_option("--camera", camera_yaml, "camera.yaml of those poses [default: SEQDIR/camera.yaml]");
  colour->add_option("--texel", texel_m, "Lighting cache spacing of the truth, metres [default: the recording's "
                                         "truth.json, else 0.01]")->check(CLI::Range(1e-4, 10.0));
  colour->add_option("--tolerance", model_options.radiance.surface_tolerance_m,
                     "A valid surfel's truth is the nearest surface point within this, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--radius", model_options.completeness_radius_m,
                     "A seen voxel is covered by a surfel within this, metres")->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--max-distance", model_options.max_surface_distance_m,
                     "Surfels farther than this from every true surface are outliers, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--voxel", seen_options.voxel_m, "Voxel edge of the seen surface, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--stride", seen_options.pixel_stride, "Seen surface: render every N-th pixel")
      ->capture_default_str()->check(CLI::Range(1, 64));
  colour->add_option("--min-frames", seen_options.min_frames, "Seen surface: voxels seen in at least N frames")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  colour->add_option("--min-depth", seen_options.min_depth_m, "Seen surface: the depth sensor's range, near end, metres")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  colour->add_option("--max-depth", seen_options.max_depth_m, "Seen surface: the depth sensor's range, far end, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  colour->add_option("--max-incidence", seen_options.max_incidence_deg,
                     "Seen surface: the depth sensor's largest angle between ray and normal, degrees")
      ->capture_default_str()->check(CLI::Range(0.0, 90.0));
  outputs(colour, true);

  CLI::App* crf = app.add_subcommand("crf", "A CRF file against the truth: max and RMS error over the levels valid "
                                            "in both, per-channel scale fitted, relative to the true range");
  CLI::App* vignetting = app.add_subcommand("vignetting", "A vignetting map against the truth: per-pixel RMS of "
                                                          "candidate / truth - 1 per channel");
  for (CLI::App* sub : {crf, vignetting}) {
    sub->add_option("CANDIDATE", first, "The calibrated file")->required();
    sub->add_option("TRUTH", second, "The true file (e.g. SEQDIR/truth/crf_true.txt, vignetting_true.exr)")->required();
    outputs(sub, true);
  }
  fs::path stack_crf, stack_vignetting;
  CLI::App* stack = app.add_subcommand("stack", "Consistency of a static exposure stack without truth: eq. (2) "
                                                "radiance from neighbouring exposures must agree");
  stack->add_option("LIST", first, "Exposure stack: list file ('path exposure_ms' lines) or sequence directory")->required();
  stack->add_option("--crf", stack_crf, "Inverse response (CRF) file")->required();
  stack->add_option("--vignetting", stack_vignetting,
                    "Vignetting map: EXR, radical .vgn or TUM vignette.png [default: none]");
  outputs(stack, true);

  auto check_options = [&] {
    trajectory.Check();
    model_options.Check();
    seen_options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    // The outputs are checked before any work: none may be an input; an existing one needs --overwrite.
    std::vector<fs::path> inputs = {first, second, fs::path(truth), sequence, poses, camera_yaml, stack_crf,
                                    stack_vignetting};
    if (stack->parsed())
      for (const StackImage& image : ReadExposureStack(first).images) inputs.push_back(image.path);
    if (!json.empty() && json != "-") {
      CheckOutputPath(json);  // first: a device or FIFO is named as such, with or without --overwrite
      CheckNotAnInput(json, inputs, OutputKind::kFile);
      CheckOverwrite(json, overwrite);
    }
    EvaluationReport report;
    if (ate->parsed() || rpe->parsed()) {
      const std::vector<StampedPose> truth_poses = ReadTumTrajectory(first), estimate = ReadTumTrajectory(second);
      const TrajectoryMetrics m = EvaluateTrajectory(estimate, truth_poses, trajectory);
      if (!m.ok())
        ThrowFileError(second, fmt::format("only {} poses associated with {} within {:g} s (at least 3 needed)",
                                           m.num_associated, first.string(), trajectory.max_time_difference_s));
      if (ate->parsed()) {
        report = AteReport(m, estimate, truth_poses, trajectory);
      } else {
        std::vector<std::pair<RpeDelta, TrajectoryMetrics>> runs;
        for (const std::string& text : deltas) {
          const RpeDelta delta = ParseRpeDelta(text);
          TrajectoryMetricsOptions options = trajectory;
          if (delta.seconds) options.rpe_delta_s = delta.value;
          else options.rpe_delta_frames = static_cast<int>(delta.value);
          runs.emplace_back(delta, EvaluateTrajectory(estimate, truth_poses, options));
        }
        if (std::all_of(runs.begin(), runs.end(), [](const auto& run) { return run.second.rpe_m.count == 0; })) {
          std::string list;
          for (const auto& run : runs) list += (list.empty() ? "" : ", ") + run.first.ToString();
          const double span = m.num_associated ? estimate[m.matches.back().first].timestamp -
                                                     estimate[m.matches.front().first].timestamp
                                               : 0.0;
          ThrowFileError(second, fmt::format("no RPE pair for --delta {}: its {} associated poses span {:g} s",
                                             list, m.num_associated, span));
        }
        report = RpeReport(runs, trajectory);
      }
    } else if (colour->parsed()) {
      if (truth.empty() && sequence.empty()) throw CLI::RequiredError("--truth (or --sequence with a truth/)");
      const fs::path scene_file = truth.empty() ? sequence / "truth" / "scene.yaml" : fs::path();
      SceneOptions scene_options;
      scene_options.cache_texel_m = texel_m > 0.0 ? texel_m : RecordingTexel(sequence);
      const Scene scene(truth.empty() ? ReadSceneYaml(scene_file) : TruthScene(truth), scene_options);
      if (poses.empty() && !sequence.empty()) poses = sequence / "groundtruth.txt";
      if (camera_yaml.empty() && !sequence.empty()) camera_yaml = sequence / "camera.yaml";
      if (!poses.empty() && camera_yaml.empty()) throw CLI::RequiredError("--camera (with --poses)");
      std::optional<SeenSurface> seen;
      if (!poses.empty()) {
        std::vector<Eigen::Isometry3d> world_from_camera;
        for (const StampedPose& p : ReadTumTrajectory(poses)) world_from_camera.push_back(p.world_from_camera);
        seen = SampleSeenSurface(scene, ReadCameraYaml(camera_yaml), world_from_camera, seen_options);
      }
      const SurfelPlyData model = ReadSurfelPly(first);
      const ModelEvaluation evaluation = EvaluateModel(scene, model, seen ? &*seen : nullptr, model_options);
      const std::string empty = ColourEmptyReason(evaluation, model_options.radiance.surface_tolerance_m);
      if (!empty.empty()) ThrowFileError(first, empty);
      report = ColourReport(evaluation);
      report.json["model"] = first.string();
    } else if (crf->parsed()) {
      const InverseResponse candidate = ReadInverseResponse(first), true_response = ReadInverseResponse(second);
      const CrfError error = NamingInput(first, [&] { return CompareInverseResponse(candidate, true_response); });
      report = CrfReport(error, candidate, true_response, second.filename().string());
    } else if (vignetting->parsed()) {
      const VignettingMap true_map = ReadVignetting(second);
      const VignettingMap candidate = ReadVignetting(first, cv::Size(true_map.width(), true_map.height()));
      report = VignettingReport(NamingInput(first, [&] { return CompareVignetting(candidate, true_map); }));
    } else {
      const StackConsistencyResult result = ExposureStackConsistencyFiles(first, stack_crf, stack_vignetting);
      if (result.pixels == 0)
        ThrowFileError(first, fmt::format("no pixel is valid in both images of any of the {} neighbouring exposure "
                                          "pairs: nothing to compare",
                                          result.pairs.size()));
      report = StackReport(result);
    }
    report.json["inputs"] = nlohmann::json::array();
    for (const fs::path& input : {first, second})
      if (!input.empty()) report.json["inputs"].push_back(input.string());
    WriteEvaluationReport(report, json, plots, overwrite, inputs);
    return 0;
  });
}
