// hdrslam-evaluate's subcommands on files: read, evaluate, and refuse an evaluation that measured nothing.
#include "hdrslam/eval/evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/core.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

// "builtin:NAME" or a built-in name, else a scene YAML file.
SceneDescription TruthScene(const std::string& truth) {
  return truth.rfind("builtin:", 0) == 0 ? BuiltinScene(truth.substr(8)) : LoadScene(truth);
}

}  // namespace

std::string RpeDelta::ToString() const { return fmt::format("{:g}{}", value, seconds ? "s" : "f"); }

RpeDelta ParseRpeDelta(const std::string& text) {
  RpeDelta delta;
  const char unit = text.empty() ? '\0' : text.back();
  delta.seconds = unit == 's';
  char* end = nullptr;
  const std::string number = text.substr(0, text.empty() ? 0 : text.size() - 1);
  delta.value = std::strtod(number.c_str(), &end);
  const bool parsed = !number.empty() && end == number.c_str() + number.size();
  HDRSLAM_CHECK(parsed && (unit == 's' || unit == 'f') && std::isfinite(delta.value) && delta.value > 0.0 &&
                    (delta.seconds || delta.value == std::floor(delta.value)),
                "--delta '{}': expected a number and a unit, frames ('5f', a whole number) or seconds ('1s', "
                "'0.5s')", Excerpt(text));
  // The frame count becomes an int (TrajectoryMetricsOptions.rpe_delta_frames): no silent wrap-around.
  HDRSLAM_CHECK(delta.seconds || delta.value <= std::numeric_limits<int>::max(),
                "--delta '{}': at most {} frames", Excerpt(text), std::numeric_limits<int>::max());
  return delta;
}

TrajectoryEvaluation EvaluateTrajectoryFiles(const fs::path& truth_file, const fs::path& estimate_file,
                                             const TrajectoryMetricsOptions& options) {
  TrajectoryEvaluation evaluation;
  evaluation.truth = ReadTumTrajectory(truth_file);
  evaluation.estimate = ReadTumTrajectory(estimate_file);
  evaluation.metrics = EvaluateTrajectory(evaluation.estimate, evaluation.truth, options);
  const TrajectoryMetrics& m = evaluation.metrics;
  if (!m.ok())
    ThrowFileError(estimate_file, fmt::format("only {} poses associated with {} within {:g} s (at least 3 needed)",
                                              m.num_associated, truth_file.string(), options.max_time_difference_s));
  return evaluation;
}

RpeEvaluation EvaluateRpeFiles(const fs::path& truth_file, const fs::path& estimate_file,
                               const std::vector<RpeDelta>& deltas, const TrajectoryMetricsOptions& options) {
  RpeEvaluation rpe;
  rpe.trajectory = EvaluateTrajectoryFiles(truth_file, estimate_file, options);
  for (const RpeDelta& delta : deltas) {
    TrajectoryMetricsOptions delta_options = options;
    if (delta.seconds) delta_options.rpe_delta_s = delta.value;
    else delta_options.rpe_delta_frames = static_cast<int>(delta.value);
    rpe.deltas.emplace_back(delta, EvaluateTrajectory(rpe.trajectory.estimate, rpe.trajectory.truth, delta_options));
  }
  if (std::all_of(rpe.deltas.begin(), rpe.deltas.end(), [](const auto& run) { return run.second.rpe_m.count == 0; })) {
    std::string list;
    for (const auto& run : rpe.deltas) list += (list.empty() ? "" : ", ") + run.first.ToString();
    const TrajectoryMetrics& m = rpe.trajectory.metrics;
    const std::vector<StampedPose>& estimate = rpe.trajectory.estimate;
    const double span = m.num_associated ? estimate[m.matches.back().first].timestamp -
                                               estimate[m.matches.front().first].timestamp
                                         : 0.0;
    ThrowFileError(estimate_file, fmt::format("no RPE pair for --delta {}: its {} associated poses span {:g} s",
                                              list, m.num_associated, span));
  }
  return rpe;
}

bool RadianceMeasured(const RadianceErrorResult& r) {
  const std::size_t looked_up = r.evaluated + r.no_surface + r.black;
  return r.evaluated > 0 && 2 * r.no_surface <= looked_up;
}

std::string ColourEmptyReason(const ModelEvaluation& e, double tolerance_m) {
  if (RadianceMeasured(e.radiance)) return {};
  if (e.surfels == 0) return "the model has no surfels: nothing to evaluate";
  const std::size_t looked_up = e.radiance.evaluated + e.radiance.no_surface + e.radiance.black;
  if (looked_up == 0)
    return fmt::format("none of its {} surfels has a valid colour (all always under- or overexposed): nothing to "
                       "evaluate",
                       e.surfels);
  return fmt::format("{} of its {} valid surfels have no true surface within {:g} m ({} evaluated, {} black): the "
                     "model is not in the truth's world frame; was it reconstructed with --world groundtruth?",
                     e.radiance.no_surface, looked_up, tolerance_m, e.radiance.evaluated, e.radiance.black);
}

SeenSurfaceOptions SensorSeenSurfaceOptions() {
  const DepthNoiseOptions depth;
  SeenSurfaceOptions options;
  options.min_depth_m = depth.min_range_m, options.max_depth_m = depth.max_range_m;
  options.max_incidence_deg = depth.max_incidence_deg;
  return options;
}

ColourInputs ColourInputsFromSequence(ColourInputs inputs) {
  if (inputs.texel_m <= 0.0)
    inputs.texel_m = inputs.sequence.empty() ? SceneOptions{}.cache_texel_m
                                             : RecordedTexel(inputs.sequence / "truth", SceneOptions{}.cache_texel_m);
  if (inputs.sequence.empty()) return inputs;
  if (inputs.truth.empty()) inputs.scene_yaml = inputs.sequence / "truth" / "scene.yaml";
  if (inputs.poses.empty()) inputs.poses = inputs.sequence / "groundtruth.txt";
  if (inputs.camera_yaml.empty()) inputs.camera_yaml = inputs.sequence / "camera.yaml";
  return inputs;
}

Scene ReadTruthScene(const ColourInputs& inputs) {
  SceneOptions scene_options;
  scene_options.cache_texel_m = inputs.texel_m > 0.0 ? inputs.texel_m : SceneOptions{}.cache_texel_m;
  return Scene(inputs.truth.empty() ? ReadSceneYaml(inputs.scene_yaml) : TruthScene(inputs.truth), scene_options);
}

std::optional<SeenSurface> ReadSeenSurface(const Scene& scene, const ColourInputs& inputs,
                                           const SeenSurfaceOptions& seen_options) {
  if (inputs.poses.empty()) return std::nullopt;
  std::vector<Eigen::Isometry3d> world_from_camera;
  for (const StampedPose& p : ReadTumTrajectory(inputs.poses)) world_from_camera.push_back(p.world_from_camera);
  return SampleSeenSurface(scene, ReadCameraYaml(inputs.camera_yaml), world_from_camera, seen_options);
}

ModelEvaluation EvaluateColourFiles(const ColourInputs& inputs, const ModelEvaluationOptions& options,
                                    const SeenSurfaceOptions& seen_options) {
  const Scene scene = ReadTruthScene(inputs);
  const std::optional<SeenSurface> seen = ReadSeenSurface(scene, inputs, seen_options);
  const SurfelPlyData model = ReadSurfelPly(inputs.model);
  ModelEvaluation evaluation = EvaluateModel(scene, model, seen ? &*seen : nullptr, options);
  const std::string empty = ColourEmptyReason(evaluation, options.radiance.surface_tolerance_m);
  if (!empty.empty()) ThrowFileError(inputs.model, empty);
  return evaluation;
}

CrfEvaluation EvaluateCrfFiles(const fs::path& candidate_file, const fs::path& truth_file) {
  CrfEvaluation crf;
  crf.candidate = ReadInverseResponse(candidate_file);
  crf.truth = ReadInverseResponse(truth_file);
  crf.error = RethrowNamingFile(candidate_file, [&] { return CompareInverseResponse(crf.candidate, crf.truth); });
  return crf;
}

VignettingError EvaluateVignettingFiles(const fs::path& candidate_file, const fs::path& truth_file) {
  const VignettingMap truth = ReadVignetting(truth_file);
  const VignettingMap candidate = ReadVignetting(candidate_file, cv::Size(truth.width(), truth.height()));
  return RethrowNamingFile(candidate_file, [&] { return CompareVignetting(candidate, truth); });
}

}  // namespace hdrslam
