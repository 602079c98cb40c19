// camera.yaml: written through cv::FileStorage, so that OpenCV tools read it, and read through yaml_file.h
// (yaml-cpp, with FileStorage's typing), which reads both back unchanged.
#include "hdrslam/io/camera.h"

#include <spdlog/fmt/fmt.h>

#include <cmath>
#include <string_view>
#include <opencv2/core.hpp>

#include "hdrslam/io/yaml_file.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

// The largest image a camera may declare: 16384 pixels a side and 64 Mpx (2^26) in all. A camera.yaml of
// 1e6x1e6 made capture and export allocate gigabytes and fail in OpenCV without naming the file.
constexpr int kMaxImageSide = 16384;
constexpr long long kMaxImagePixels = 64LL << 20;

constexpr const char* kDistortionKeys[5] = {"k1", "k2", "p1", "p2", "k3"};

std::optional<fs::path> ReadOptionalPath(const YamlMap& yaml, const char* key) {
  const std::optional<std::string> value = yaml.OptionalString(key);
  if (!value) return std::nullopt;
  if (value->empty()) yaml.FailKey(key, "is an empty path");
  return (fs::absolute(yaml.file().path()).parent_path() / *value).lexically_normal();
}

// Relative to the yaml's directory when absolute; a relative path is taken to be relative to it already.
std::string RelativeTo(const fs::path& yaml, const fs::path& file) {
  if (file.is_relative()) return file.generic_string();
  return file.lexically_relative(fs::absolute(yaml).parent_path()).generic_string();
}

}  // namespace

bool CameraInfo::Check() const {
  HDRSLAM_CHECK_OPTION_GT(CameraInfo, width, 0);
  HDRSLAM_CHECK_OPTION_GT(CameraInfo, height, 0);
  HDRSLAM_CHECK(
      width <= kMaxImageSide && height <= kMaxImageSide && static_cast<long long>(width) * height <= kMaxImagePixels,
      "CameraInfo.width = {}, height = {}: the image is beyond {} pixels a side or {} pixels (64 Mpx) in all", width,
      height, kMaxImageSide, kMaxImagePixels);
  HDRSLAM_CHECK_OPTION_FINITE_GT(CameraInfo, fx, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(CameraInfo, fy, 0);
  HDRSLAM_CHECK_OPTION_FINITE(CameraInfo, cx);
  HDRSLAM_CHECK_OPTION_FINITE(CameraInfo, cy);
  HDRSLAM_CHECK_OPTION_FINITE_GT(CameraInfo, depth_scale, 0);
  if (distortion) {
    for (int i = 0; i < 5; ++i)
      HDRSLAM_CHECK(std::isfinite((*distortion)[i]), "CameraInfo.distortion.{} = {} must be finite", kDistortionKeys[i],
                    (*distortion)[i]);
  }
  return true;
}

CameraInfo ReadCameraYaml(const fs::path& path) {
  const YamlFile file(path);
  const YamlMap yaml(file, file.root(), "");  // unknown keys are ignored (docs/formats.md)
  CameraInfo camera;
  camera.width = yaml.Int("width");
  camera.height = yaml.Int("height");
  // Bounded here, with the key's line, before any image of this size is allocated.
  for (const char* key : {"width", "height"}) {
    const int side = std::string_view(key) == "width" ? camera.width : camera.height;
    if (side > kMaxImageSide)
      yaml.FailKey(key, fmt::format("= {} is beyond the largest image side hdrslam reads, {} pixels", side,
                                    kMaxImageSide));
  }
  if (static_cast<long long>(camera.width) * camera.height > kMaxImagePixels)
    yaml.FailKey("height", fmt::format("= {}: the image {}x{} has {} pixels, more than {} (64 Mpx)", camera.height,
                                       camera.width, camera.height,
                                       static_cast<long long>(camera.width) * camera.height, kMaxImagePixels));
  camera.fx = yaml.Number("fx");
  camera.fy = yaml.Number("fy");
  camera.cx = yaml.Number("cx");
  camera.cy = yaml.Number("cy");
  camera.depth_scale = yaml.Number("depth_scale");

  // Distortion: all five keys or none.
  int present = 0;
  for (const char* key : kDistortionKeys) present += yaml.Has(key) ? 1 : 0;
  if (present == 5) {
    std::array<double, 5> distortion{};
    for (int i = 0; i < 5; ++i) distortion[i] = yaml.Number(kDistortionKeys[i]);
    camera.distortion = distortion;
  } else if (present != 0) {
    yaml.Fail("distortion needs all of k1 k2 p1 p2 k3 (or none)");
  }
  camera.crf = ReadOptionalPath(yaml, "crf");
  camera.vignetting = ReadOptionalPath(yaml, "vignetting");

  RethrowNamingFile(path, [&] { camera.Check(); }, FileNaming::kEveryError);
  return camera;
}

void WriteCameraYaml(const fs::path& path, const CameraInfo& camera) {
  RethrowNamingFile(path, [&] { camera.Check(); }, FileNaming::kEveryError, "refusing to write: ");
  cv::FileStorage storage(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  storage.write("width", camera.width);
  storage.write("height", camera.height);
  storage.write("fx", camera.fx);
  storage.write("fy", camera.fy);
  storage.write("cx", camera.cx);
  storage.write("cy", camera.cy);
  storage.write("depth_scale", camera.depth_scale);
  if (camera.distortion) {
    for (int i = 0; i < 5; ++i) storage.write(kDistortionKeys[i], (*camera.distortion)[i]);
  }
  if (camera.crf) WriteYamlString(storage, "crf", RelativeTo(path, *camera.crf));
  if (camera.vignetting) WriteYamlString(storage, "vignetting", RelativeTo(path, *camera.vignetting));
  WriteTextFileAtomic(path, storage.releaseAndGetString());
}

CameraInfo TumCameraPreset(const std::string& name) {
  // Published TUM RGB-D intrinsics (https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats).
  CameraInfo camera;
  camera.width = 640;
  camera.height = 480;
  camera.depth_scale = 5000.0;
  if (name == "fr1") {
    camera.fx = 517.3, camera.fy = 516.5, camera.cx = 318.6, camera.cy = 255.3;
    camera.distortion = std::array<double, 5>{0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
  } else if (name == "fr2") {
    camera.fx = 520.9, camera.fy = 521.0, camera.cx = 325.1, camera.cy = 249.7;
    camera.distortion = std::array<double, 5>{0.2312, -0.7849, -0.0033, -0.0001, 0.9172};
  } else if (name == "fr3") {
    camera.fx = 535.4, camera.fy = 539.2, camera.cx = 320.1, camera.cy = 247.6;
  } else {
    throw Error(fmt::format("unknown TUM camera preset '{}' (expected fr1, fr2 or fr3)", name));
  }
  return camera;
}

}  // namespace hdrslam
