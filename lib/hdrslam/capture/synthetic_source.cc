// The synthetic source: a virtual camera (sim/virtual_camera.h) moving along a trajectory through a scene,
// rendered at whatever exposure the controller asks for, with ground truth poses, CRF and vignetting.
#include <cmath>
#include <fstream>

#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/capture/sources.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;

bool SyntheticSourceOptions::Check() const {
  camera.Check();
  path.Check();
  scene_options.Check();
  HDRSLAM_CHECK(!scene.empty(), "SyntheticSourceOptions.scene is empty");
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(SyntheticSourceOptions, frame_rate_hz, 0, 1000);
  return true;
}

SensorResponse LoadSensorResponse(const std::string& name_or_file) {
  if (!fs::exists(name_or_file)) {
    try {
      return SensorResponse::FromModel(BuiltinResponseModel(name_or_file));
    } catch (const Error& e) {
      throw Error(fmt::format("response '{}' is neither a file nor a built-in model: {}", name_or_file, e.what()));
    }
  }
  return SensorResponse::FromInverse(ReadInverseResponse(name_or_file));
}

VignettingMap LoadSensorVignetting(const std::string& spec, int width, int height) {
  if (spec == "none") return VignettingMap::Uniform(width, height);
  if (spec == "builtin") return VignettingMap(MakeVignettingMap(width, height, VignettingShape{}));
  VignettingMap map = ReadVignetting(spec);
  if (map.width() != width || map.height() != height)
    ThrowFileError(spec, fmt::format("vignetting map is {}x{} but the camera is {}x{}", map.width(), map.height(),
                                     width, height));
  return map;
}

namespace {

class SyntheticSource final : public FrameSource {
 public:
  SyntheticSource(const SyntheticSourceOptions& options, std::unique_ptr<VirtualCamera> camera)
      : options_(options), camera_ptr_(std::move(camera)), camera_(*camera_ptr_) {
    const CameraInfo& intrinsics = options.camera.camera;
    const ExposureLimits& limits = options.camera.limits;
    info_.description = fmt::format("synthetic '{}' {}x{}", camera_.scene().description().name, intrinsics.width,
                                    intrinsics.height);
    info_.camera = intrinsics;
    info_.has_depth = true;
    info_.has_poses = true;
    info_.synthetic = true;
    info_.min_exposure_ms = limits.min_exposure_ms;
    info_.max_exposure_ms = limits.max_exposure_ms;
    info_.min_gain = limits.min_gain;
    info_.max_gain = limits.max_gain;
    info_.frame_rate_hz = options.frame_rate_hz;
    const Trajectory& trajectory = camera_.path();
    info_.num_frames = FramesAlong(trajectory, options.frame_rate_hz);
  }

  const SourceInfo& info() const override { return info_; }

  bool Grab(const ExposureRequest& request, CapturedFrame* frame) override {
    if (next_ >= *info_.num_frames) return false;
    const double t = camera_.path().start_time() + next_ / options_.frame_rate_hz;
    ++next_;
    const VirtualShot shot = camera_.Capture(t, request.exposure_ms, request.gain);
    frame->timestamp = t;
    frame->rgb = shot.rgb;
    frame->depth = shot.depth;
    frame->exposure_ms = shot.exposure_ms;
    frame->gain = shot.gain;
    frame->requested = request;
    frame->world_from_camera = shot.world_from_camera;
    return true;
  }

  std::optional<CameraInfo> WriteGroundTruth(const fs::path& directory) const override {
    return WriteSyntheticTruth(camera_, options_.response, directory);
  }

 private:
  SyntheticSourceOptions options_;
  std::unique_ptr<VirtualCamera> camera_ptr_;
  const VirtualCamera& camera_;
  SourceInfo info_;
  int next_ = 0;
};

}  // namespace

namespace {
Trajectory MakeSyntheticTrajectory(const SyntheticSourceOptions& options, const SceneDescription& scene) {
  if (!options.trajectory) return MakeCameraPath(scene.path, options.path);
  return Trajectory(ReadTumTrajectory(*options.trajectory));
}
}  // namespace

std::unique_ptr<VirtualCamera> MakeVirtualCamera(const SyntheticSourceOptions& options) {
  options.Check();
  const SceneDescription description = LoadScene(options.scene);
  auto scene = std::make_shared<const Scene>(description, options.scene_options);
  return std::make_unique<VirtualCamera>(
      scene, MakeSyntheticTrajectory(options, description), LoadSensorResponse(options.response),
      LoadSensorVignetting(options.vignetting, options.camera.camera.width, options.camera.camera.height),
      options.camera);
}

std::unique_ptr<FrameSource> MakeSyntheticSource(const SyntheticSourceOptions& options) {
  return std::make_unique<SyntheticSource>(options, MakeVirtualCamera(options));
}

}  // namespace hdrslam
