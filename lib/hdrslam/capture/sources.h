// Opening a source from its command-line spec: synthetic[:SCENE.yaml|NAME], bracketed:DIR, openni2[:URI],
// opencv:INDEX.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "hdrslam/capture/source.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {

struct SyntheticSourceOptions {
  std::string scene = "office";                   // built-in name or YAML file
  VirtualCameraOptions camera;                    // intrinsics, limits, noise, blur, seed
  std::string response = "gamma-knee";            // built-in response model name, or a CRF file
  std::string vignetting = "builtin";             // "builtin" (sim/flat_field.h's shape), "none", or an EXR file
  std::optional<std::filesystem::path> trajectory;  // TUM file; else a built-in path
  PathOptions path;                               // the built-in path
  double frame_rate_hz = 30.0;
  SceneOptions scene_options;
  bool Check() const;
};

struct BracketedSourceOptions {
  std::filesystem::path directory;
  std::optional<std::string> camera_preset;  // when the directory has no camera.yaml
};

struct OpenNI2SourceOptions {
  std::string uri;              // empty = the first device
  int width = 640, height = 480;
  double fps = 30.0;
  // OpenNI2's CameraSettings::setExposure/setGain take integers in driver units that OpenNI2 does not define
  // (docs/capture.md). The PS1080 driver (Asus Xtion Pro Live) hands them to the firmware unchanged; its
  // default gain is 100, read here as a factor 1. The exposure scale is an assumption: calibrate it if
  // absolute times matter (a CRF or vignetting fit needs only ratios).
  double exposure_units_per_ms = 1.0;
  double gain_units_per_unity = 100.0;
  double min_exposure_ms = 1.0, max_exposure_ms = 150.0;  // radical's (the paper's) range for the Xtion: 1..150
  double max_gain = 15.87;                                 // ... and gain 100..1587
  int timeout_ms = 2000;                                   // waiting for a frame longer than this is an error
  bool Check() const;
};

struct OpenCVSourceOptions {
  int index = 0;
  int width = 640, height = 480;
  // OpenCV's CAP_PROP_EXPOSURE units depend on the backend; V4L2 takes 100 us units in manual mode.
  double exposure_units_per_ms = 10.0;
  double min_exposure_ms = 0.1, max_exposure_ms = 100.0;  // the limits reported to controllers
  // CAP_PROP_GAIN per linear gain 1; 0 = gain is not controlled (left as the camera has it, reported as 1).
  double gain_units_per_unity = 0.0;
  double max_gain = 1.0;
  bool Check() const;
};

std::unique_ptr<FrameSource> MakeSyntheticSource(const SyntheticSourceOptions& options);
// The synthetic source's camera alone (for the simulator's bracketed directories and tests).
std::unique_ptr<VirtualCamera> MakeVirtualCamera(const SyntheticSourceOptions& options);
// A built-in response model name ("gamma-knee", ...) or a CRF file; a built-in ("builtin" = sim/flat_field.h's
// shape), "none", or an EXR file of the camera's size.
SensorResponse LoadSensorResponse(const std::string& name_or_file);
VignettingMap LoadSensorVignetting(const std::string& spec, int width, int height);
std::unique_ptr<FrameSource> MakeBracketedSource(const BracketedSourceOptions& options);
// Throws hdrslam::Error when hdrslam was built without OpenNI2, or the device cannot be opened/configured.
std::unique_ptr<FrameSource> MakeOpenNI2Source(const OpenNI2SourceOptions& options);
std::unique_ptr<FrameSource> MakeOpenCVSource(const OpenCVSourceOptions& options);
bool HaveOpenNI2();

// Parses "synthetic[:SCENE]", "bracketed:DIR", "openni2[:URI]", "opencv:INDEX"; `synthetic` fills the scene of
// a copy of `synthetic_defaults`. Throws hdrslam::Error for an unknown kind or a malformed spec.
std::unique_ptr<FrameSource> OpenSource(const std::string& spec, const SyntheticSourceOptions& synthetic_defaults);

}  // namespace hdrslam
