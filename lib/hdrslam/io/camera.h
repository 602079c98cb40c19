// camera.yaml: pinhole intrinsics, depth scale, optional OpenCV distortion and calibration file paths.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>

namespace hdrslam {

struct CameraInfo {
  int width = 640;
  int height = 480;
  double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;  // pixels
  double depth_scale = 5000.0;  // depth PNG value per metre (TUM 5000, many sensors 1000)
  std::optional<std::array<double, 5>> distortion;  // OpenCV k1 k2 p1 p2 k3
  std::optional<std::filesystem::path> crf;         // resolved against the yaml's directory
  std::optional<std::filesystem::path> vignetting;  // resolved against the yaml's directory
  bool Check() const;  // throws hdrslam::Error naming the violated field
};

// Reads camera.yaml (OpenCV FileStorage YAML, parsed with yaml-cpp: io/yaml_file.h); throws hdrslam::Error
// naming the file, the line and the missing/invalid key.
CameraInfo ReadCameraYaml(const std::filesystem::path& path);
// Writes atomically; crf/vignetting paths are written relative to the yaml's directory.
void WriteCameraYaml(const std::filesystem::path& path, const CameraInfo& camera);
// The published TUM RGB-D intrinsics: "fr1", "fr2", "fr3" (depth_scale 5000).
CameraInfo TumCameraPreset(const std::string& name);

}  // namespace hdrslam
