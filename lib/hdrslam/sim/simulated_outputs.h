// What the simulator writes besides recorded sequences: the ground truth of a virtual camera (scene file,
// true CRF and vignetting, radiometric scale) and bracketed directories (every pose at a list of exposures).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {

// Writes `directory`/truth/: scene.yaml (meshes copied beside it), crf_true.txt, vignetting_true.exr and
// truth.json (docs/formats.md "Simulator ground truth"). Returns the camera with crf / vignetting set to the
// written files. `response_label` names the response in the files' provenance comments.
CameraInfo WriteSyntheticTruth(const VirtualCamera& camera, const std::string& response_label,
                               const std::filesystem::path& directory);

// The lighting-cache spacing (SceneOptions::cache_texel_m) a recording's truth was rendered with, read from
// `truth_directory`/truth.json (WriteSyntheticTruth), so that a scene loaded again bakes the lighting its frames
// saw; `fallback` when there is no truth.json. Anything else there (not a regular file, no number
// 'cache_texel_m') is an error naming the file.
double RecordedTexel(const std::filesystem::path& truth_directory, double fallback);

// The per-channel factor s_c that turns radiance from the true CRF file by eq. (2), U(I) / (t gain V), into the
// scene's radiance units: L_scene = s_c * L_eq2 (CRF files are normalised to 1 at their top valid level).
std::array<double, 3> RadianceScale(const SensorResponse& response);

struct BracketedSimulationOptions {
  std::vector<double> exposures_ms = {1.0, 4.0, 16.0, 64.0};  // every pose at each of these
  double frame_rate_hz = 5.0;   // poses sampled along the camera's path at this rate
  int max_frames = 0;           // 0 = the whole path
  bool Check() const;
};

// Writes a bracketed directory (docs/formats.md): brackets.txt, shots/, depth.txt, depth/, groundtruth.txt,
// camera.yaml and the ground truth of WriteSyntheticTruth. Returns the number of poses written.
int WriteSimulatedBracketed(const VirtualCamera& camera, const std::string& response_label,
                            const BracketedSimulationOptions& options, const std::filesystem::path& directory);

}  // namespace hdrslam
