// Ground truth and bracketed directories from a virtual camera, in the formats of docs/formats.md, so that
// every later tool (calibration, reconstruction, evaluation) reads simulated data like recorded data.
#include "hdrslam/sim/simulated_outputs.h"

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {
namespace fs = std::filesystem;

std::array<double, 3> RadianceScale(const SensorResponse& response) {
  const InverseResponse truth = response.ToInverseResponse();
  std::array<double, 3> scale{};
  for (int c = 0; c < 3; ++c) scale[c] = response.ExposureForLevel(c, truth.valid_max());
  return scale;
}

double RecordedTexel(const fs::path& truth_directory, double fallback) {
  const fs::path path = truth_directory / "truth.json";
  if (!fs::exists(path)) return fallback;
  CheckInputFile(path);  // not a FIFO, which would block the read
  std::ifstream in(path);
  const nlohmann::json json = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!json.is_object() || !json.contains("cache_texel_m") || !json["cache_texel_m"].is_number())
    ThrowFileError(path, "expected a JSON object with a number 'cache_texel_m'");
  return json["cache_texel_m"].get<double>();
}

CameraInfo WriteSyntheticTruth(const VirtualCamera& camera, const std::string& response_label,
                               const fs::path& directory) {
  const fs::path truth = directory / "truth";
  fs::create_directories(truth);
  SceneDescription scene = camera.scene().description();
  // Meshes travel with the scene file, so that the truth directory is self-contained.
  for (Shape& shape : scene.shapes) {
    if (shape.kind != ShapeKind::kMesh) continue;
    const fs::path copy = fs::path("meshes") / (shape.name + shape.mesh.extension().string());
    fs::create_directories(truth / "meshes");
    WriteFileAtomic(truth / copy, [&](const fs::path& temporary) {
      fs::copy_file(shape.mesh, temporary, fs::copy_options::overwrite_existing);
    });
    shape.mesh = copy;
  }
  WriteSceneYaml(truth / "scene.yaml", scene);
  WriteInverseResponse(truth / "crf_true.txt", camera.response().ToInverseResponse(),
                       {"ground truth: the simulator's camera response (" + response_label + ")"});
  WriteVignetting(truth / "vignetting_true.exr", camera.vignetting());

  const std::array<double, 3> scale = RadianceScale(camera.response());
  nlohmann::json report;
  report["scene"] = scene.name;
  report["scene_file"] = "scene.yaml";
  report["response"] = response_label;
  report["crf"] = "crf_true.txt";
  report["vignetting"] = "vignetting_true.exr";
  report["radiance_units"] = "map scale per ms: x = gain * t_ms * V * L enters the response";
  report["radiance_scale"] = scale;
  report["radiance_scale_meaning"] = "L_scene = radiance_scale[c] * U_c(I) / (t_ms * gain * V_c) with crf_true.txt";
  report["seed"] = camera.options().seed;
  report["cache_texel_m"] = camera.scene().options().cache_texel_m;
  WriteTextFileAtomic(truth / "truth.json", report.dump(2) + "\n");

  CameraInfo info = camera.options().camera;
  info.crf = fs::absolute(truth / "crf_true.txt");
  info.vignetting = fs::absolute(truth / "vignetting_true.exr");
  return info;
}

bool BracketedSimulationOptions::Check() const {
  HDRSLAM_CHECK(!exposures_ms.empty(), "BracketedSimulationOptions.exposures_ms is empty");
  for (double e : exposures_ms)
    HDRSLAM_CHECK(std::isfinite(e) && e > 0.0, "BracketedSimulationOptions.exposures_ms: {} must be > 0", e);
  HDRSLAM_CHECK_OPTION_FINITE_GT(BracketedSimulationOptions, frame_rate_hz, 0);
  HDRSLAM_CHECK_OPTION_GE(BracketedSimulationOptions, max_frames, 0);
  return true;
}

int WriteSimulatedBracketed(const VirtualCamera& camera, const std::string& response_label,
                            const BracketedSimulationOptions& options, const fs::path& directory) {
  options.Check();
  std::vector<double> exposures = options.exposures_ms;
  std::sort(exposures.begin(), exposures.end());
  HDRSLAM_CHECK(std::adjacent_find(exposures.begin(), exposures.end()) == exposures.end(),
                "BracketedSimulationOptions.exposures_ms lists an exposure twice");
  const ExposureLimits& limits = camera.options().limits;
  for (double e : exposures)
    HDRSLAM_CHECK(e >= limits.min_exposure_ms && e <= limits.max_exposure_ms,
                  "bracketed exposure {} ms lies outside the camera's limits [{}, {}] ms", e, limits.min_exposure_ms,
                  limits.max_exposure_ms);
  std::error_code ec;
  if (fs::exists(directory, ec) && !fs::is_directory(directory, ec))
    ThrowFileError(directory, "exists and is not a directory");
  if (fs::exists(directory / "brackets.txt"))
    ThrowFileError(directory / "brackets.txt", "a bracketed directory already exists here; refusing to overwrite it");
  const Trajectory& path = camera.path();
  int frames = FramesAlong(path, options.frame_rate_hz);
  if (options.max_frames > 0) frames = std::min(frames, options.max_frames);

  for (const char* sub : {"shots", "depth"}) {
    fs::create_directories(directory / sub, ec);
    if (ec) ThrowFileError(directory / sub, "cannot create directory: " + ec.message());
  }
  const CameraInfo info = WriteSyntheticTruth(camera, response_label, directory);
  std::string brackets = "# timestamp exposure_ms path\n";
  std::vector<TimedPath> depth_index;
  std::vector<StampedPose> poses;
  Progress progress("bracketed", static_cast<std::size_t>(frames));
  for (int i = 0; i < frames; ++i) {
    const double t = path.start_time() + i / options.frame_rate_hz;
    const std::string stamp = fmt::format("{:.6f}", t);
    VirtualShot shot;
    for (double exposure : exposures) {
      shot = camera.Capture(t, exposure);
      const fs::path file = fs::path("shots") / fmt::format("{}_{:.6g}ms.png", stamp, exposure);
      WriteImage(directory / file, shot.rgb);
      brackets += fmt::format("{} {:.9g} {}\n", stamp, shot.exposure_ms, file.string());
    }
    const fs::path depth_file = fs::path("depth") / (stamp + ".png");
    WriteImage(directory / depth_file, shot.depth);
    depth_index.push_back({t, directory / depth_file, 0});
    poses.push_back({t, shot.world_from_camera});
    progress.Step();
  }
  progress.Done();
  WriteTimedPathIndex(directory / "depth.txt", depth_index, "depth images (simulated)");
  WriteTumTrajectory(directory / "groundtruth.txt", poses);
  WriteCameraYaml(directory / "camera.yaml", info);
  WriteTextFileAtomic(directory / "brackets.txt", brackets);  // last: the directory is complete once it exists
  return frames;
}

}  // namespace hdrslam
