#include "hdrslam/io/yaml_file.h"

#include <fstream>
#include <sstream>
#include <string>

#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;

cv::FileStorage OpenYamlFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) ThrowFileError(path, "file not found");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  std::string text = buffer.str();
  // OpenCV's parser insists on the %YAML directive; plain YAML without it is accepted too.
  if (text.rfind("%YAML", 0) != 0) text = "%YAML:1.0\n" + text;
  cv::FileStorage storage;
  try {
    if (!storage.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML))
      ThrowFileError(path, "cannot open as OpenCV FileStorage YAML");
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // cv::Exception for most malformed input; OpenCV 4.6's parser also lets std::length_error out of some
    // (found by fuzzing, tests/fuzz/regression/scene/).
    ThrowFileError(path, std::string("not valid OpenCV FileStorage YAML: ") + e.what());
  }
  // A document that is a scalar or a list has no keys; FileNode::operator[] would assert (cv::Exception).
  if (!storage.root().isMap()) ThrowFileError(path, "the YAML document must be a map of keys");
  return storage;
}

}  // namespace hdrslam
