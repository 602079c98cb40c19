// YAML files through cv::FileStorage (camera.yaml, scene files): one place that reads the text, accepts it
// with or without OpenCV's %YAML directive, and turns every parser failure into hdrslam::Error.
#pragma once

#include <filesystem>

#include <opencv2/core/persistence.hpp>

namespace hdrslam {

// Opens `path` for reading; throws hdrslam::Error naming the file when it is missing, is not YAML that OpenCV
// parses, or its document is not a map of keys.
cv::FileStorage OpenYamlFile(const std::filesystem::path& path);

}  // namespace hdrslam
