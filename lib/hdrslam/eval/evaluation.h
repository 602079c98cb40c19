// The work of each hdrslam-evaluate subcommand as one call on file paths, with the rules that decide whether
// an evaluation measured anything: trajectories (ATE, RPE over a list of deltas), a surfel model against the
// simulator's truth (with the defaults a simulated recording's directory gives), and calibrations against
// truth files. Bad or unusable inputs are hdrslam::Error naming the file.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/eval/model_evaluation.h"
#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

// ------------------------------------------------------------------------------------------- trajectories
// An RPE interval: "5f" (frames) or "1s" / "0.5s" (seconds). Throws hdrslam::Error otherwise.
struct RpeDelta {
  double value = 1.0;
  bool seconds = false;
  std::string ToString() const;  // "5f", "0.5s"
};
RpeDelta ParseRpeDelta(const std::string& text);

struct TrajectoryEvaluation {
  std::vector<StampedPose> truth, estimate;  // as read
  TrajectoryMetrics metrics;                 // ATE, and RPE over the options' delta
};
// Reads both TUM files and evaluates them; fewer than 3 associated poses is an error naming `estimate_file`.
TrajectoryEvaluation EvaluateTrajectoryFiles(const std::filesystem::path& truth_file,
                                             const std::filesystem::path& estimate_file,
                                             const TrajectoryMetricsOptions& options);

struct RpeEvaluation {
  TrajectoryEvaluation trajectory;                               // the association (options' delta)
  std::vector<std::pair<RpeDelta, TrajectoryMetrics>> deltas;  // one evaluation per delta, in order
};
// EvaluateTrajectoryFiles, then the RPE over each delta; no pair for any delta is an error naming
// `estimate_file` with the span of its associated poses.
RpeEvaluation EvaluateRpeFiles(const std::filesystem::path& truth_file, const std::filesystem::path& estimate_file,
                               const std::vector<RpeDelta>& deltas, const TrajectoryMetricsOptions& options);

// ------------------------------------------------------------------------------------------ surfel models
// Whether a radiance error measured anything: some surfel evaluated, and most valid surfels had a true surface
// within the tolerance (else the model is not in the truth's world frame).
bool RadianceMeasured(const RadianceErrorResult& radiance);
// Why the evaluation as a whole is empty (no surfel evaluated, the model far from the truth), or "" if it is not.
std::string ColourEmptyReason(const ModelEvaluation& evaluation, double tolerance_m);

// The seen surface as the simulator's depth sensor sees it: its range and largest incidence angle
// (DepthNoiseOptions), the other fields at their defaults.
SeenSurfaceOptions SensorSeenSurfaceOptions();

// What a colour evaluation reads. ColourInputsFromSequence fills what is left empty from `sequence`.
struct ColourInputs {
  std::filesystem::path model;        // surfel PLY, in the truth's world frame
  std::string truth;                  // SCENE.yaml, builtin:NAME or a built-in name; empty: scene_yaml
  std::filesystem::path scene_yaml;   // the recording's truth scene, read when `truth` is empty
  std::filesystem::path sequence;     // the simulated recording, or empty
  std::filesystem::path poses;        // TUM poses of the seen surface; empty: no completeness
  std::filesystem::path camera_yaml;  // the camera of those poses
  double texel_m = 0.0;               // lighting cache spacing of the truth; 0: the recording's, else the default
};
// With a sequence: scene_yaml = SEQDIR/truth/scene.yaml (when truth is empty), poses = SEQDIR/groundtruth.txt
// and camera_yaml = SEQDIR/camera.yaml (when empty), texel_m from SEQDIR/truth/truth.json (when 0; the
// simulator's default without one). Reads only truth.json.
ColourInputs ColourInputsFromSequence(ColourInputs inputs);

// The truth scene of `inputs` (truth or scene_yaml, at texel_m), and the surface the poses saw (none without poses).
Scene ReadTruthScene(const ColourInputs& inputs);
std::optional<SeenSurface> ReadSeenSurface(const Scene& scene, const ColourInputs& inputs,
                                           const SeenSurfaceOptions& seen_options);

// The model against the truth scene, with completeness on the surface the poses saw when there are poses.
// An evaluation that measured nothing (ColourEmptyReason) is an error naming the model.
ModelEvaluation EvaluateColourFiles(const ColourInputs& inputs, const ModelEvaluationOptions& options,
                                    const SeenSurfaceOptions& seen_options);

// ------------------------------------------------------------------------------------------- calibrations
struct CrfEvaluation {
  InverseResponse candidate, truth;
  CrfError error;
};
// A comparison that fails names the candidate.
CrfEvaluation EvaluateCrfFiles(const std::filesystem::path& candidate_file, const std::filesystem::path& truth_file);
// The candidate is read at the truth's size; a comparison that fails names the candidate.
VignettingError EvaluateVignettingFiles(const std::filesystem::path& candidate_file,
                                        const std::filesystem::path& truth_file);

}  // namespace hdrslam
