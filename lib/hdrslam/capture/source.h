// Camera sources behind one interface: the synthetic camera (a rendered scene), a bracketed directory (a
// virtual camera that returns the recorded bracket nearest to the requested exposure), a real RGB-D camera
// through OpenNI2, and a colour-only camera through OpenCV VideoCapture. Everything above this interface
// (controllers, recording, calibration captures) is tested through the virtual sources.
#pragma once

#include <filesystem>
#include <vector>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>
#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"

namespace hdrslam {

// What the source can do. Exposure in milliseconds, gain a linear factor (exposure.txt's conventions).
struct SourceInfo {
  std::string description;   // for logs: "synthetic office 640x480", "openni2 <uri>", ...
  CameraInfo camera;         // intrinsics, depth_scale, CRF / vignetting paths when known
  bool has_depth = false;
  bool has_poses = false;    // ground truth poses (synthetic, bracketed with groundtruth.txt)
  bool synthetic = false;    // the simulator: its own response and vignetting are known (SyntheticSourceOptions)
  bool exposure_control = true;  // false: the source ignores requests (it still reports what it used)
  double min_exposure_ms = 0.05, max_exposure_ms = 100.0;
  double min_gain = 1.0, max_gain = 1.0;
  double frame_rate_hz = 30.0;
  std::optional<int> num_frames;  // finite sources (bracketed, synthetic over a trajectory)
};

struct ExposureRequest {
  double exposure_ms = 10.0;
  double gain = 1.0;
};

struct CapturedFrame {
  double timestamp = 0.0;      // seconds
  cv::Mat rgb;                 // CV_8UC3, RGB
  cv::Mat depth;               // CV_16U in camera.depth_scale units (0 = none); empty without depth
  double exposure_ms = 0.0;    // what the camera actually used
  double gain = 1.0;           // what the camera actually used
  ExposureRequest requested;   // what the controller asked for
  std::optional<Eigen::Isometry3d> world_from_camera;  // ground truth, when the source has poses
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const SourceInfo& info() const = 0;
  // The next frame at (the nearest the camera can do to) `request`; false at the end of a finite source.
  // Throws hdrslam::Error on device or file failures.
  virtual bool Grab(const ExposureRequest& request, CapturedFrame* frame) = 0;
  // Ground truth a source knows (the synthetic one: scene, true CRF and vignetting), written into a new
  // recording's `directory` before its camera.yaml; returns the camera to record, its calibration paths pointing
  // at the files written. Sources without ground truth return nullopt and write nothing.
  virtual std::optional<CameraInfo> WriteGroundTruth(const std::filesystem::path& directory) const {
    (void)directory;
    return std::nullopt;
  }
  // The files and directories the source reads (a bracketed directory and its images): a recording must not be
  // written over them (util/output_paths.h). Devices and the simulator read none.
  virtual std::vector<std::filesystem::path> files() const { return {}; }
};

// A request clamped to the source's limits; `clamped` (optional) tells whether it changed.
ExposureRequest ClampRequest(const ExposureRequest& request, const SourceInfo& info, bool* clamped = nullptr);

}  // namespace hdrslam
